"""The cues added to IVT's: the person's own skin range, the skin-region cue, the depth window."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import distance_transform_edt

from bimimic.calibration.rig import default_rig, project
from bimimic.tracking.blobs import match_stereo_blobs
from bimimic.tracking.contour import ViewGeometry
from bimimic.tracking.options import SkinOptions
from bimimic.tracking.region import region_term, skin_closeness
from bimimic.tracking.skin import find_blobs, person_skin, skin_mask

SKIN_BGR = (86, 104, 145)  # a skin tone of the synthetic people (saturation ~104)
SLEEVE_BGR = (118, 112, 140)  # a greyish-pink garment: inside IVT's range (saturation ~51)


def _scene() -> np.ndarray:
    img = np.full((240, 320, 3), (60, 70, 50), np.uint8)
    cv2.circle(img, (160, 60), 30, SKIN_BGR, -1)  # face
    cv2.rectangle(img, (40, 100), (120, 130), SLEEVE_BGR, -1)  # forearm in a sleeve
    cv2.circle(img, (130, 115), 15, SKIN_BGR, -1)  # hand at its end
    return img


def test_person_skin_drops_skin_coloured_sleeves_and_keeps_the_hand() -> None:
    img = _scene()
    base = SkinOptions()
    mask = skin_mask(img, base)
    assert mask[115, 80] > 0  # IVT's range takes the sleeve ...
    assert len(find_blobs(mask, base)) == 2  # ... and the hand merges with it
    opts = person_skin(img, mask, np.array([160.0, 60.0]), 24.0, base)
    narrowed = skin_mask(img, opts)
    assert narrowed[115, 80] == 0
    blobs = find_blobs(narrowed, opts)
    assert len(blobs) == 2  # face and hand, apart
    hand = int(np.argmin(blobs.areas))
    np.testing.assert_allclose(blobs.centroids[hand], (130, 115), atol=1.0)
    # the narrowed range stays inside IVT's
    assert opts.sat_min >= base.sat_min and opts.sat_max <= base.sat_max
    assert opts.hue_tolerance <= base.hue_tolerance


def test_person_skin_without_a_face_keeps_the_options() -> None:
    img = _scene()
    mask = skin_mask(img)
    base = SkinOptions()
    assert person_skin(img, mask, np.array([300.0, 220.0]), 10.0, base) == base


def test_skin_closeness_is_the_euclidean_distance_to_skin() -> None:
    """Against scipy's exact Euclidean distance transform, capped."""
    mask = np.zeros((120, 160), np.uint8)
    cv2.circle(mask, (50, 60), 12, 255, -1)
    cv2.rectangle(mask, (110, 20), (130, 90), 255, -1)
    cap = 18.0
    ref = np.minimum(distance_transform_edt(mask == 0), cap)
    ours = cap * (1.0 - skin_closeness(mask, cap).astype(np.float64) / 255.0)
    assert np.abs(ours - ref).max() < 0.1  # uint8 quantisation: cap / 255
    assert not skin_closeness(np.zeros((10, 10), np.uint8), cap).any()
    # in a box: the whole transform of the box's own pixels, bit for bit, 0 outside it
    # (the transform runs only round the box's skin)
    for box in ((30, 40, 150, 110), (0, 0, 160, 120), (-20, -5, 70, 200), (60, 0, 100, 30)):
        x0, y0, x1, y1 = max(box[0], 0), max(box[1], 0), min(box[2], 160), min(box[3], 120)
        want = np.zeros_like(mask)
        sub = mask[y0:y1, x0:x1]
        if sub.any():
            d = cv2.distanceTransform(cv2.bitwise_not(sub), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            want[y0:y1, x0:x1] = cv2.convertScaleAbs(
                np.minimum(d, cap), alpha=-255.0 / cap, beta=255.0
            )
        np.testing.assert_array_equal(skin_closeness(mask, cap, box), want)


def test_region_term_is_zero_on_skin_and_capped_far_away() -> None:
    rig = default_rig()
    cam = rig.in_left_frame().left
    view = ViewGeometry.of(cam, np.eye(3), np.zeros(3))
    X = np.array([[0.0, 0.0, 2.0]])
    uv = project(cam, X)[0]
    mask = np.zeros((cam.size[1], cam.size[0]), np.uint8)
    cv2.circle(mask, (int(round(uv[0])), int(round(uv[1]))), 10, 255, -1)
    c = [skin_closeness(mask, 18.0)]
    # points (P, M=1, 3): on skin, 8 px off the disc's edge, far away
    px = 2.0 / cam.K[0, 0]  # metres per pixel at 2 m
    P = np.array([[[0.0, 0.0, 2.0]], [[18 * px, 0.0, 2.0]], [[0.5, 0.0, 2.0]]])
    r = region_term([view], c, P, cap_px=18.0, sigma_px=6.0)
    assert abs(r[0]) < 1e-9
    np.testing.assert_allclose(r[1], -0.5 * (8.0 / 6.0) ** 2, atol=0.1)
    np.testing.assert_allclose(r[2], -0.5 * (18.0 / 6.0) ** 2, atol=1e-6)


def test_depth_window_stops_crosswise_pairs_of_hands_at_one_row() -> None:
    """Two hands at one image row: the left hand's left blob with the right hand's right
    blob is a valid epipolar pair a metre in front of the person; the window drops it."""
    rig = default_rig()
    tr = rig.in_left_frame()
    hands = [np.array([0.22, 0.3, 2.0]), np.array([-0.22, 0.3, 2.0])]
    blobs = []
    for cam in (tr.left, tr.right):
        m = np.zeros((cam.size[1], cam.size[0]), np.uint8)
        # the two hands' blobs differ in size between the views (a merge, a shadow):
        # by size alone the crosswise pairing looks best
        for X, r in zip(hands, (18, 12) if cam is tr.left else (12, 18), strict=True):
            uv = project(cam, X[None])[0]
            cv2.circle(m, (int(round(uv[0])), int(round(uv[1]))), r, 255, -1)
        blobs.append(find_blobs(m, SkinOptions()))
    loose = match_stereo_blobs(tr, *blobs)
    window = match_stereo_blobs(tr, *blobs, depth_window=(2.0 - 1.0, 2.5))
    assert (loose.points[:, 2] < 1.5).any()  # the crosswise pair
    assert len(window) == 2
    for X in hands:
        assert np.linalg.norm(window.points - X, axis=1).min() < 0.15


def test_fused_sampling_equals_projection_and_bilinear_lookup() -> None:
    """The numba kernel = project_points (distortion and all) + bilinear_lookup."""
    from bimimic.calibration.rig import armar_wide_rig
    from bimimic.tracking.contour import bilinear_lookup, project_points, sample_image

    rig = armar_wide_rig()  # strong distortion
    tr = rig.in_left_frame()
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (tr.right.size[1], tr.right.size[0]), dtype=np.uint8)
    view = ViewGeometry.of(tr.right, np.eye(3), np.zeros(3))
    X = rng.uniform([-1.5, -1.0, -0.5], [1.5, 1.0, 3.0], (20, 7, 3))  # some behind, some out
    ref = bilinear_lookup(img, project_points(view, X))
    ours = sample_image(view, img, X)
    assert ours.shape == X.shape[:-1]
    assert (ref > 0).mean() > 0.3 and (ref == 0).any()  # inside and outside both occur
    np.testing.assert_allclose(ours, ref, atol=1e-5)


def test_hand_in_front_of_the_face_is_paired_with_the_head_cut_out() -> None:
    """A hand beside the face merges with it into one blob, which gives no point near
    the hand; with the model's head and neck cut out of the masks, the hand pairs."""
    from bimimic.tracking.tracker import BodyTracker

    rig = default_rig()
    tracker = BodyTracker(rig, 1.75, seed=0)
    state = np.zeros(12)
    state[:3] = (0.0, 0.1, 2.0)  # torso origin in the left camera frame
    pred = tracker.model_points(state[None])
    head = pred["head"][0]
    hand = head + np.array([0.13, 0.06, -0.06])  # beside the chin, a little nearer
    pred["left_hand"] = hand[None]
    tr = rig.in_left_frame()
    images, masks = [], []
    for cam in (tr.left, tr.right):
        img = np.full((cam.size[1], cam.size[0], 3), (70, 90, 60), np.uint8)
        for X, r_m in ((head, 0.1015), (hand, 0.045)):
            uv = project(cam, X[None])[0]
            r = int(round(cam.K[0, 0] * r_m / X[2]))
            cv2.circle(img, (int(round(uv[0])), int(round(uv[1]))), r, SKIN_BGR, -1)
        images.append(img)
        masks.append(skin_mask(img))
    full = match_stereo_blobs(tr, *(find_blobs(m) for m in masks))
    assert len(full) == 1  # one merged blob
    assert np.linalg.norm(full.points - hand, axis=1).min() > 0.07
    greys = tuple(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) for img in images)
    split = tracker._hand_pairs_off_head(tuple(masks), greys, pred, None)
    assert split is not None and len(split) >= 1
    assert np.linalg.norm(split.points - hand, axis=1).min() < 0.05
    # no hand near the head: nothing is cut
    far = dict(pred, left_hand=(head + np.array([0.4, 0.5, 0.0]))[None])
    assert tracker._hand_pairs_off_head(tuple(masks), greys, far, None) is None


def test_arm_from_hand_places_another_point_of_the_forearm_axis() -> None:
    """With tcp_distance = 1.25 x the TCP's, that point (not the TCP) reaches the target."""
    from bimimic.tracking.body.fk import forward_kinematics_arm
    from bimimic.tracking.body.model import build_body_model
    from bimimic.tracking.fusion import arm_from_hand

    body = build_body_model(1.75)
    rng = np.random.default_rng(4)
    target = np.array([0.3, -0.25, -0.2]) + rng.uniform(-0.08, 0.08, (50, 3))
    swivel = rng.uniform(-0.5, 0.5, 50)
    for arm, sign in (("left", -1.0), ("right", 1.0)):
        tgt = target * np.array([1.0, sign, 1.0])
        q4, ok = arm_from_hand(body, arm, tgt, swivel, 1.25 * body.tcp_distance)
        assert ok.mean() > 0.9
        q9 = np.zeros((50, 9))
        q9[:, 2:6] = q4
        pts = forward_kinematics_arm(body, arm, q9).points
        wrist, tcp = pts[f"{arm}_wrist"], pts[f"{arm}_hand"]
        point = wrist + 1.25 * (tcp - wrist)
        np.testing.assert_allclose(point[ok], tgt[ok], atol=1e-6)
        assert np.linalg.norm(tcp[ok] - tgt[ok], axis=1).min() > 0.01  # the TCP itself does not


def test_a_view_where_the_hand_is_hidden_gives_no_region_term() -> None:
    """With skin by the predicted hand in one view only (the other view's hand is behind a
    bottle), that view alone counts: a particle that strays onto other skin in the hidden
    view (the neck) gains nothing there."""
    from bimimic.tracking.region import hand_on_skin

    rig = default_rig().in_left_frame()
    views = [ViewGeometry.of(c, np.eye(3), np.zeros(3)) for c in (rig.left, rig.right)]
    hand = np.array([[0.0, 0.0, 2.0]])
    neck = np.array([[0.3, 0.0, 2.0]])
    masks = []
    for cam, on in ((rig.left, neck), (rig.right, hand)):
        m = np.zeros((cam.size[1], cam.size[0]), np.uint8)
        u, v = project(cam, on)[0]
        cv2.circle(m, (int(round(u)), int(round(v))), 10, 255, -1)
        masks.append(m)
    c = [skin_closeness(m, 18.0) for m in masks]
    assert hand_on_skin(views, c, hand) == [False, True]
    P = np.stack([hand, neck])  # (2 particles, M=1, 3)
    both = region_term(views, c, P, 18.0, 6.0)
    used = region_term(views, c, P, 18.0, 6.0, [False, True])
    right_only = region_term(views[1:], c[1:], P, 18.0, 6.0)
    np.testing.assert_allclose(used, right_only)
    assert used[0] > used[1]  # only the view that sees the hand: the hand wins
    # with both views the neck particle is on skin in the hidden view and gains there
    assert both[1] - used[1] > 0.5 * (18.0 / 6.0) ** 2 * 0.4
    assert not any(hand_on_skin(views, c, np.array([[-0.5, 0.0, 2.0]])))
    np.testing.assert_allclose(region_term(views, c, P, 18.0, 6.0, [False, False]), 0.0)


def test_person_mask_is_ivts_range_and_the_persons_wherever_they_lie() -> None:
    """IVT's range is asked only in the face box where the person's range lies inside it;
    the mask is the same as IVT's AND the person's (grown in the box) either way, also for
    a person's range that rounding put one hue step outside IVT's (12 +- 6: up to 18)."""
    from dataclasses import replace

    from bimimic.tracking import skin

    rng = np.random.default_rng(3)
    hsv = np.stack(
        [
            rng.integers(0, 180, (120, 160)),
            rng.integers(0, 256, (120, 160)),
            rng.integers(0, 256, (120, 160)),
        ],
        axis=2,
    ).astype(np.uint8)
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    base = SkinOptions(open_kernel=1, close_kernel=1)
    box = (40, 20, 110, 90)
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    for centre, tol, inside in ((8, 6, True), (12, 6, False), (-10, 5, True)):
        person = replace(base, hue_centre=centre, hue_tolerance=tol, sat_min=40, sat_max=110)
        assert skin._within(person, base) is inside
        core = skin._in_ranges(hsv, person)
        g = 2 * base.person_grow_px + 1
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (g, g))
        core[20:90, 40:110] = cv2.dilate(core[20:90, 40:110], k)
        ref = cv2.bitwise_and(skin._in_ranges(hsv, base), core)
        got = skin_mask(bgr, base, person, box)
        assert ref.any() and np.array_equal(got, ref)
