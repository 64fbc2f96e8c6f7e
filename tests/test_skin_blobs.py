"""Skin segmentation, blob stereo matching and hand identities (Sec. 4's c_i)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from _tracker_data import make_recording, truth

from bimimic.calibration.rig import default_rig, project
from bimimic.tracking.blobs import (
    IdentityTracker,
    initial_assignment,
    match_stereo_blobs,
    ncc_peak,
    refine_stereo_depth,
)
from bimimic.tracking.options import SkinOptions
from bimimic.tracking.skin import find_blobs, skin_blobs, skin_mask


@pytest.fixture(scope="module")
def plain_recording(tmp_path_factory: pytest.TempPathFactory):
    """A short pouring demonstration without held objects (hands unoccluded)."""
    return make_recording(tmp_path_factory.mktemp("skin") / "rec", objects=False, frames=20)


def test_mask_equals_independent_ivt_rule() -> None:
    """The OpenCV inRange mask (hue wrapping at 180) equals a direct per-pixel HSV test."""
    from bimimic.datasets.scene import skin_mask as reference_mask

    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    opts = SkinOptions(open_kernel=0, close_kernel=0)
    ours = skin_mask(img, opts) > 0
    ref = reference_mask(img, (1, 16, 20, 128, 25, 255))
    assert ours.sum() > 100  # the random image does hold skin-coloured pixels
    np.testing.assert_array_equal(ours, ref)


def test_hue_wraps_around_zero() -> None:
    def bgr(h: int, s: int = 80, v: int = 180) -> np.ndarray:
        return cv2.cvtColor(np.full((5, 5, 3), (h, s, v), np.uint8), cv2.COLOR_HSV2BGR)

    opts = SkinOptions(open_kernel=0, close_kernel=0)
    assert skin_mask(bgr(170), opts).all()  # 1 - 16 + 180 = 165 ... 179
    assert skin_mask(bgr(10), opts).all()
    assert not skin_mask(bgr(30), opts).any()
    assert not skin_mask(bgr(10, s=200), opts).any()  # too saturated for skin


def test_components_size_limits() -> None:
    mask = np.zeros((200, 200), np.uint8)
    cv2.circle(mask, (50, 50), 20, 255, -1)  # ~1250 px
    cv2.circle(mask, (150, 150), 3, 255, -1)  # ~30 px: noise
    cv2.rectangle(mask, (100, 0), (199, 90), 255, -1)  # 9100 px: too big here
    blobs = find_blobs(mask, SkinOptions(min_area=60, max_area=5000))
    assert len(blobs) == 1
    np.testing.assert_allclose(blobs.centroids[0], (50, 50), atol=0.5)


def test_blobs_at_projected_hands_and_triangulation(plain_recording) -> None:
    """Where a hand shows as its own blob in both views, the blob centres lie at the
    projected hand, the matcher pairs them, and their triangulation is the hand."""
    from bimimic.capture.recording import open_recording

    rec = open_recording(plain_recording)
    gt, _ = truth(plain_recording)
    rig = rec.rig
    track_rig = rig.in_left_frame()
    px_err, lat_err, depth_err, paired, cases = [], [], [], 0, 0
    for i, _, left, right in rec.frames():
        bl, _ = skin_blobs(left)
        br, _ = skin_blobs(right)
        obs = match_stereo_blobs(track_rig, bl, br)
        for arm in ("left", "right"):
            X = gt.points[f"{arm}_hand"][i]
            near, area = [], []
            for cam, b in ((rig.left, bl), (rig.right, br)):
                d = np.linalg.norm(b.centroids - project(cam, X[None])[0], axis=1)
                near.append(d.min() if len(d) else np.inf)
                area.append(b.areas[d.argmin()] if len(d) else 0.0)
            cases += 1
            if max(near) > 8.0 or max(area) > 1.3 * min(area):
                continue  # merged with the face or a skin-coloured box, or occluded
            px_err += near
            Xl = rig.left.R @ X + rig.left.t
            if not len(obs):
                continue
            k = np.linalg.norm(obs.points - Xl, axis=1).argmin()
            ray = Xl / np.linalg.norm(Xl)
            diff = obs.points[k] - Xl
            depth = abs(diff @ ray)
            lateral = np.linalg.norm(diff - (diff @ ray) * ray)
            paired += int(lateral < 0.04 and depth < 0.3)
            lat_err.append(lateral)
            depth_err.append(depth)
    assert len(lat_err) >= 0.25 * cases  # the scene shows the hands on their own often enough
    # the blob centre is the visible hand's centre, the TCP lies 40 % along the hand
    assert np.median(px_err) < 6.0
    assert paired >= 0.9 * len(lat_err)
    # across the view a few px are a few mm; in depth the ARMAR-III's 11 cm baseline at
    # ~2.2 m turns 1 px of disparity into ~5 cm (blob shapes differ between the views)
    assert np.median(lat_err) < 0.02
    assert np.median(depth_err) < 0.2


def test_ncc_peak_recovers_subpixel_translation() -> None:
    """A textured patch shifted by a known sub-pixel amount (cv2.warpAffine) is found to 0.1 px."""
    rng = np.random.default_rng(3)
    left = cv2.GaussianBlur(rng.integers(0, 256, (120, 200), dtype=np.uint8), (7, 7), 2.0)
    for shift in ((-7.3, 0.4), (4.6, -1.25), (0.0, 0.0)):
        M = np.float32([[1, 0, shift[0]], [0, 1, shift[1]]])
        right = cv2.warpAffine(left, M, (200, 120), flags=cv2.INTER_CUBIC)
        box = np.array([80, 40, 40, 35])
        got, score = ncc_peak(left, right, box, np.array([0.0, 0.0]), search_px=10, rows_px=3)
        np.testing.assert_allclose(got, shift, atol=0.1)
        assert score > 0.95  # a copy, shifted: the NCC at the peak is near 1
    flat = np.full((120, 200), 128, np.uint8)
    assert ncc_peak(flat, flat, box, np.zeros(2)) is None  # nothing to correlate


def test_refined_depth_beats_centroids(plain_recording) -> None:
    """The median of the centroid, skin-mask NCC and grey NCC disparities triangulates the
    hands closer in depth than the centroids alone (same blob pairs, same frames)."""
    from bimimic.capture.recording import open_recording

    rec = open_recording(plain_recording)
    gt, _ = truth(plain_recording)
    rig = rec.rig
    tr = rig.in_left_frame()
    depth: dict[str, list[float]] = {"centroid": [], "refined": []}
    for i, _, left, right in rec.frames():
        (bl, ml), (br, mr) = skin_blobs(left), skin_blobs(right)
        obs = match_stereo_blobs(tr, bl, br)
        grey = tuple(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY) for im in (left, right))
        ref = refine_stereo_depth(tr, obs, bl, br, grey, (ml, mr))
        np.testing.assert_array_equal(ref.left_index, obs.left_index)
        for arm in ("left", "right"):
            X = rig.left.R @ gt.points[f"{arm}_hand"][i] + rig.left.t
            ray = X / np.linalg.norm(X)
            if not len(obs):
                continue
            diff = obs.points - X
            lateral = np.linalg.norm(diff - (diff @ ray)[:, None] * ray, axis=1)
            k = lateral.argmin()
            if lateral[k] > 0.04:
                continue  # no blob pair at this hand
            depth["centroid"].append(abs(diff[k] @ ray))
            depth["refined"].append(abs((ref.points[k] - X) @ ray))
    c, r = np.array(depth["centroid"]), np.array(depth["refined"])
    assert len(c) >= 20
    # measured on this render: centroids 15 cm median, refined 7 cm (the skin blob's
    # surface is in front of the TCP on the hand's axis: a few cm remain)
    assert np.median(r) < 0.10
    assert np.median(r) < 0.7 * np.median(c)
    assert np.percentile(r, 90) < 0.12


def test_initial_assignment_finds_head_and_sides(plain_recording) -> None:
    from bimimic.capture.recording import open_recording

    rec = open_recording(plain_recording)
    gt, _ = truth(plain_recording)
    left, right = rec.frame(0)
    rig = rec.rig
    obs = match_stereo_blobs(rig.in_left_frame(), skin_blobs(left)[0], skin_blobs(right)[0])
    a = initial_assignment(obs, float(rec.meta["body_height_m"]))
    for name, key in (("head", "head"), ("left", "left_hand"), ("right", "right_hand")):
        assert name in a
        X = rig.left.R @ gt.points[key][0] + rig.left.t
        err = obs.points[a[name]] - X
        # across the view it is close; in depth a few px of centroid shift cost decimetres
        assert np.linalg.norm(err[:2]) < 0.12, name
        assert abs(err[2]) < 0.3, name


def _disc_images(rig, points, radii):
    """Two BGR images with skin-coloured discs at 3D points (left camera frame)."""
    imgs = []
    tr = rig.in_left_frame()
    for cam in (tr.left, tr.right):
        img = np.full((cam.size[1], cam.size[0], 3), (70, 90, 60), np.uint8)
        for X, radius_m in zip(points, radii, strict=True):
            uv = project(cam, X[None])[0]
            z = (cam.R @ X + cam.t)[2]
            r = int(round(cam.K[0, 0] * radius_m / z))
            cv2.circle(img, (int(round(uv[0])), int(round(uv[1]))), r, (130, 150, 200), -1)
        imgs.append(img)
    return imgs


@pytest.mark.parametrize("shared_blob", ["centroid", "drop"])
def test_crossing_hands_keep_identities(shared_blob: str) -> None:
    """Two hands that cross in front of the body (and touch) never swap.

    Touching, they form one blob: with "centroid" it is both hands' point, with
    "drop" (the default) neither's, and both tracks coast through it.
    """
    from bimimic.tracking.options import IdentityOptions

    rig = default_rig()
    tr = rig.in_left_frame()
    # raw points (not Kalman-filtered): a shared blob is then the very same point
    opts = IdentityOptions(shared_blob=shared_blob, filtered_points=False)
    ids = IdentityTracker(dt=1 / 30, opts=opts)
    T = 40
    s = np.linspace(0, 1, T)
    # left hand (person's left = +x) moves to -x, right hand the other way, at different depths
    left = np.column_stack([0.25 - 0.5 * s, 0.25 + 0.0 * s, 1.9 + 0.0 * s])
    right = np.column_stack([-0.25 + 0.5 * s, 0.30 + 0.0 * s, 1.95 + 0.0 * s])
    head = np.array([0.0, -0.3, 2.0])
    swaps = missing = shared = 0
    for i in range(T):
        l_img, r_img = _disc_images(rig, [head, left[i], right[i]], [0.1, 0.04, 0.04])
        obs = match_stereo_blobs(tr, skin_blobs(l_img)[0], skin_blobs(r_img)[0])
        if i == 0:
            ids.start(obs, initial_assignment(obs, 1.75))
            continue
        ids.predict()
        out = ids.update(obs)
        if out["left"] is not None and out["right"] is not None:
            if np.allclose(out["left"], out["right"]):
                shared += 1  # touching hands: one blob serves both
                continue
        if out["left"] is None and out["right"] is None and len(obs) == 2:
            assert {"left", "right"} <= set(ids.tracks)  # coasting, not lost
            shared += 1  # touching hands: head + one merged blob, neither hand's point
            continue
        for name, X, other in (("left", left[i], right[i]), ("right", right[i], left[i])):
            if out[name] is None:
                missing += 1
            elif np.linalg.norm(out[name] - other) + 0.02 < np.linalg.norm(out[name] - X):
                swaps += 1
    assert swaps == 0
    assert shared >= 3  # the discs did merge for a while
    assert missing == 0


def test_filtered_hand_points_average_out_depth_noise() -> None:
    """A hand at rest whose triangulated depth jitters by 2 cm: the Kalman-filtered
    c_i (the default) jitters less than the raw points, across the view nothing moves."""
    from bimimic.tracking.blobs import StereoBlobs
    from bimimic.tracking.options import IdentityOptions

    rng = np.random.default_rng(5)
    true = np.array([0.2, 0.3, 2.0])
    out = {}
    for filtered in (False, True):
        ids = IdentityTracker(dt=1 / 30, opts=IdentityOptions(filtered_points=filtered))
        pts = []
        for i in range(60):
            p = true + np.array([0.0, 0.0, 0.02]) * rng.standard_normal()
            z = np.zeros(1, dtype=np.intp)
            obs = StereoBlobs(
                p[None], z, z.copy(), np.full(1, 900.0), np.zeros(1), np.full(1, 0.035), np.ones(1)
            )
            if i == 0:
                ids.start(obs, {"left": 0})
                continue
            ids.predict()
            pts.append(ids.update(obs)["left"])
        out[filtered] = np.array(pts[10:])
    raw, filt = out[False], out[True]
    assert np.std(filt[:, 2]) < 0.7 * np.std(raw[:, 2])
    assert abs(np.mean(filt[:, 2]) - true[2]) < 0.01
    np.testing.assert_allclose(filt[:, :2], np.broadcast_to(true[:2], filt[:, :2].shape), atol=1e-6)


def test_a_point_with_poor_depth_moves_the_track_across_the_view_not_in_depth():
    """A piece left of the cut-out face pairs with a disparity off by pixels: with
    its depth noise at 1 m the track follows it across the view but keeps its depth."""
    from bimimic.tracking.blobs import StereoBlobs
    from bimimic.tracking.options import IdentityOptions

    def obs_at(p):
        z = np.zeros(1, dtype=np.intp)
        return StereoBlobs(
            p[None], z, z.copy(), np.full(1, 900.0), np.zeros(1), np.full(1, 0.035), np.ones(1)
        )

    out = {}
    for noise in (None, 1.0):
        ids = IdentityTracker(dt=1 / 30, opts=IdentityOptions())
        ids.start(obs_at(np.array([0.2, 0.3, 2.0])), {"left": 0})
        for _ in range(10):  # at rest
            ids.predict()
            ids.update(obs_at(np.array([0.2, 0.3, 2.0])))
        # then the pieces: 3 cm to the side, and 12 cm too far
        for _ in range(5):
            ids.predict()
            dn = None if noise is None else np.array([noise])
            c = ids.update(obs_at(np.array([0.23, 0.3, 2.12])), depth_noise=dn)["left"]
        out[noise] = c
    assert abs(out[None][2] - 2.12) < 0.03  # the default noise: the depth follows
    assert abs(out[1.0][2] - 2.0) < 0.01  # poor depth: kept
    assert abs(out[1.0][0] - 0.23) < 0.005  # across the view it follows all the same


def _points(*pts) -> object:
    """StereoBlobs of hand-sized pairs at the given 3D points (one blob per view each)."""
    from bimimic.tracking.blobs import StereoBlobs

    P = np.array(pts, float)
    k = np.arange(len(P), dtype=np.intp)
    n = len(P)
    return StereoBlobs(
        P, k, k.copy(), np.full(n, 900.0), np.zeros(n), np.full(n, 0.035), np.ones(n)
    )


def test_a_hand_left_unmatched_rather_than_given_the_other_hands_point():
    """One hand unseen this frame: a complete matching would give it the other hand's
    point (within its gate) and push the other onto clutter; with the unmatched
    option the seen hand keeps its own point and the unseen one coasts."""
    from bimimic.tracking.options import IdentityOptions

    left, right = np.array([0.0, 0.0, 2.0]), np.array([0.18, 0.0, 2.0])
    out = {}
    for option in (False, True):
        ids = IdentityTracker(dt=1 / 30, opts=IdentityOptions(unmatched_option=option))
        ids.start(_points(left, right), {"left": 0, "right": 1})
        ids.predict()
        # the left hand's own point, and clutter 22 cm beyond it (inside its gate only)
        out[option] = ids.update(_points(left + [0.01, 0, 0], left - [0.22, 0, 0]))
    swapped, kept = out[False], out[True]
    # (c_i are Kalman-filtered: they move toward the point they were given)
    assert swapped["right"][0] < 0.09  # the right hand took the left one's point
    assert swapped["left"][0] < -0.05  # and the left one the clutter
    assert np.linalg.norm(kept["left"] - left) < 0.02
    assert kept["right"] is None


def test_a_restarted_hand_never_takes_a_point_beside_the_tracked_hand():
    """The left hand is not tracked yet and its acquisition ball holds the right hand.
    Two points lie at the right hand, 5.5 cm apart (its blob and a piece of it, or of
    its forearm): the right track takes one, and the acquiring left hand took the
    other (on seed 12 pouring_01 a swap for the whole recording) unless points this
    near a taken one are barred."""
    from bimimic.tracking.options import IdentityOptions

    right = np.array([0.15, 0.0, 2.0])
    model_left = np.array([-0.2, 0.0, 2.0])  # 35 cm from the right hand, inside 0.4 m
    out = {}
    for apart in (0.0, 0.12):
        ids = IdentityTracker(dt=1 / 30, opts=IdentityOptions(acquire_apart_m=apart))
        ids.start(_points(right), {"right": 0})
        ids.predict()
        obs = _points(right + [0.005, 0.0, 0.0], right + [-0.05, 0.0, 0.0])
        out[apart] = ids.update(obs, acquire={"left": (model_left, 0.4, None)})
    assert out[0.0]["left"] is not None  # the old rule: the left hand took the right's blob
    assert np.linalg.norm(out[0.0]["left"] - (right - [0.05, 0.0, 0.0])) < 1e-9
    assert out[0.12]["left"] is None  # barred: no left hand rather than a swap
    for o in out.values():
        assert np.linalg.norm(o["right"] - right) < 0.01


def test_components_equal_opencvs_default_labelling(plain_recording) -> None:
    """Grana's labelling (the fast one) gives the default's labels, stats and centroids.

    On skin masks of rendered frames, and on a random mask of many small
    blobs that touch diagonally (8-connectivity's hard case).
    """
    from bimimic.capture.recording import open_recording
    from bimimic.tracking.skin import components

    rec = open_recording(plain_recording)
    masks = [skin_mask(rec.frame(i)[k]) for i in (0, 9, 19) for k in (0, 1)]
    rng = np.random.default_rng(5)
    masks.append(np.where(rng.random((120, 160)) < 0.45, 255, 0).astype(np.uint8))
    for mask in masks:
        n, labels, stats, cents = components(mask)
        ref = cv2.connectedComponentsWithStats(mask, connectivity=8)
        assert n == ref[0] and n > 2
        np.testing.assert_array_equal(labels, ref[1])
        np.testing.assert_array_equal(stats, ref[2])
        np.testing.assert_array_equal(cents, ref[3])


def test_blobs_of_the_pixels_box_are_the_whole_masks_bit_for_bit(plain_recording) -> None:
    """``find_blobs`` labels only the bounding box of the mask's pixels: the same blobs,
    centroids to the last bit, on rendered masks, a sparse random one off the image's
    corner, one whose skin touches the box's every edge, a full and an empty mask."""
    from bimimic.capture.recording import open_recording
    from bimimic.tracking.skin import blobs_of_components, components

    rec = open_recording(plain_recording)
    masks = [skin_mask(rec.frame(i)[k]) for i in (0, 19) for k in (0, 1)]
    rng = np.random.default_rng(7)
    sparse = np.zeros((240, 320), np.uint8)
    sparse[37:201, 53:290] = np.where(rng.random((164, 237)) < 0.3, 255, 0)
    frame = np.zeros((100, 100), np.uint8)
    frame[10:90, 10] = frame[10:90, 89] = frame[10, 10:90] = frame[89, 10:90] = 255
    masks += [sparse, frame, np.full((60, 80), 255, np.uint8), np.zeros((60, 80), np.uint8)]
    opts = SkinOptions(min_area=1)
    for mask in masks:
        got = find_blobs(mask, opts)
        if mask.any():
            _, _, stats, cents = components(mask)
            want = blobs_of_components(stats, cents, opts)
        else:
            want = got
            assert len(got) == 0
        for a, b in ((got.centroids, want.centroids), (got.areas, want.areas)):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        np.testing.assert_array_equal(got.boxes, want.boxes)
    assert len(find_blobs(masks[0])) >= 3  # the head and both hands


@pytest.mark.parametrize("speck_radius_m", [0.0, 0.025])
def test_a_hand_merged_with_the_other_does_not_jump_to_a_speck(speck_radius_m: float) -> None:
    """Touching hands share one blob; a skin speck 20 cm away is no hand's.

    Seed 13 unscrewing_05's failure: with its own blob merged, a tracked hand
    took a 170 px speck beside the neck and drifted off with it.  With the
    speck rule (``speck_radius_m``) it stays unmatched and coasts; without
    it (the control) it takes the speck.
    """
    from bimimic.tracking.options import IdentityOptions

    rig = default_rig()
    tr = rig.in_left_frame()
    ids = IdentityTracker(dt=1 / 30, opts=IdentityOptions(filtered_points=False))
    head = np.array([0.0, -0.3, 2.0])
    left, right = np.array([0.1, 0.2, 1.9]), np.array([-0.1, 0.2, 1.9])
    speck = np.array([0.08, 0.0, 1.9])  # ~20 cm from both hands, inside the gate
    l_img, r_img = _disc_images(rig, [head, left, right], [0.1, 0.045, 0.045])
    obs = match_stereo_blobs(tr, skin_blobs(l_img)[0], skin_blobs(r_img)[0])
    ids.start(obs, initial_assignment(obs, 1.75))
    assert {"left", "right"} <= set(ids.tracks)
    took_speck = 0
    for i in range(1, 6):
        # the hands meet: one blob, and the speck appears
        s = min(i / 3, 1.0)
        a, b = left - [0.06 * s, 0, 0], right + [0.06 * s, 0, 0]
        images = _disc_images(rig, [head, a, b, speck], [0.1, 0.045, 0.045, 0.015])
        obs = match_stereo_blobs(tr, skin_blobs(images[0])[0], skin_blobs(images[1])[0])
        small = obs.radius_m < 0.025
        assert small.sum() == 1  # the speck is a blob pair of its own
        ids.predict()
        out = ids.update(obs, speck_radius_m=speck_radius_m)
        for name in ("left", "right"):
            if out[name] is not None:
                took_speck += np.linalg.norm(out[name] - obs.points[small][0]) < 0.03
    if speck_radius_m > 0:
        assert took_speck == 0
        assert {"left", "right"} <= set(ids.tracks)  # coasting, not lost
    else:
        assert took_speck > 0  # the control: the rule is what keeps the hands off it
