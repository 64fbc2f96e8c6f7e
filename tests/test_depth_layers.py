"""A hand in front of the face found by its disparity (tracking.depth_layers)."""

import numpy as np
import pytest

from bimimic.calibration.rig import Camera, StereoRig, default_rig, project, triangulate
from bimimic.tracking.depth_layers import local_ncc, nearer_layer, sweep_ncc, sweep_ncc_direct

F, B = 530.0, 0.11  # focal length (px) and baseline (m), the ARMAR-III head's
W, H = 320, 240


def _parallel_rig() -> StereoRig:
    K = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1.0]])
    left = Camera(K, np.zeros(5), np.eye(3), np.zeros(3), (W, H))
    right = Camera(K, np.zeros(5), np.eye(3), np.array([-B, 0.0, 0.0]), (W, H))
    return StereoRig(left, right)


def _scene(z_face: float, z_hand: float | None, rng: np.random.Generator):
    """Left/right grey images of a textured face plane and a textured hand square in front."""
    # a smoothed random texture: every window has structure, as skin edges and shading do
    import cv2

    def texture(h, w):
        t = rng.uniform(0, 255, (h, w)).astype(np.float32)
        return cv2.GaussianBlur(t, (0, 0), 1.2)

    face = texture(H, W + 80)
    hand = texture(H, W + 80)
    box = (140, 90, 190, 140)  # the hand's square in the left image
    d_face = F * B / z_face
    xs = np.arange(W)
    left = face[:, xs + 40].copy()
    right = face[:, np.round(xs + 40 + d_face).astype(int)].copy()
    if z_hand is not None:
        d_hand = F * B / z_hand
        x0, y0, x1, y1 = box
        left[y0:y1, x0:x1] = hand[y0:y1, x0 + 40 : x1 + 40]
        # the square seen from the right camera, d_hand px to the left
        r0, r1 = int(round(x0 - d_hand)), int(round(x1 - d_hand))
        right[y0:y1, r0:r1] = hand[y0:y1, x0 + 40 : x1 + 40]
    mask = np.full((H, W), 255, np.uint8)  # face and hand are both skin
    return left.clip(0, 255).astype(np.uint8), right.clip(0, 255).astype(np.uint8), mask, box


def test_local_ncc_is_one_for_a_copy_and_low_for_noise():
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 255, (40, 40)).astype(np.float32)
    same, std = local_ncc(a, a, 7)
    assert np.all(same[5:-5, 5:-5] > 0.999)
    assert np.all(std[5:-5, 5:-5] > 20)
    other, _ = local_ncc(a, rng.uniform(0, 255, (40, 40)).astype(np.float32), 7)
    assert np.abs(other[5:-5, 5:-5]).mean() < 0.25


def test_a_hand_30_cm_in_front_of_the_face_is_found_at_its_place_and_depth():
    rng = np.random.default_rng(1)
    rig = _parallel_rig()
    z_face, z_hand = 2.1, 1.8
    L, R, mask, (x0, y0, x1, y1) = _scene(z_face, z_hand, rng)
    look = (x0 - 30, y0 - 30, x1 + 30, y1 + 30)  # larger than the hand, face all round
    found = nearer_layer(rig, (L, R), mask, look, (1.5, 2.0), z_face)
    assert found is not None
    X, count = found
    centre = np.array([(x0 + x1 - 1) / 2, (y0 + y1 - 1) / 2])
    truth = triangulate(rig, centre[None], (centre - [F * B / z_hand, 0])[None])[0]
    assert abs(X[2] - z_hand) < 0.03  # one pixel of disparity is ~6 cm here
    assert np.linalg.norm(project(rig.left, X[None])[0] - centre) < 4.0
    assert np.linalg.norm(X[:2] - truth[:2]) < 0.01
    assert count > 0.5 * (x1 - x0) * (y1 - y0)  # most of the hand, little of the face


def test_no_hand_in_front_of_the_face_finds_nothing():
    rng = np.random.default_rng(2)
    rig = _parallel_rig()
    L, R, mask, (x0, y0, x1, y1) = _scene(2.1, None, rng)
    assert (
        nearer_layer(rig, (L, R), mask, (x0 - 30, y0 - 30, x1 + 30, y1 + 30), (1.5, 2.0), 2.1)
        is None
    )


def test_a_flat_patch_or_a_box_off_the_image_finds_nothing():
    rig = default_rig().in_left_frame()
    flat = np.full((480, 640), 128, np.uint8)
    mask = np.full((480, 640), 255, np.uint8)
    assert nearer_layer(rig, (flat, flat), mask, (300, 200, 360, 260), (1.5, 2.0), 2.1) is None
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 255, (480, 640), dtype=np.uint8)
    assert nearer_layer(rig, (noise, noise), mask, (630, 470, 700, 520), (1.5, 2.0), 2.1) is None


@pytest.mark.parametrize("z_hand", [1.6, 1.9])
def test_the_depth_holds_on_the_real_head_with_its_distortion(z_hand):
    """ARMAR-III's calibration (distortion, a few px off row-aligned): depth within 5 cm."""
    from bimimic.datasets.stereo_planes import textured_planes

    rig = default_rig().in_left_frame()
    z_face = 2.2
    box = (300, 200, 350, 250)
    greys = textured_planes(rig, box, z_face, z_hand, np.random.default_rng(4))
    skin = np.full((480, 640), 255, np.uint8)
    look = (box[0] - 30, box[1] - 30, box[2] + 30, box[3] + 30)
    found = nearer_layer(rig, greys, skin, look, (z_hand - 0.2, z_face - 0.15), z_face)
    assert found is not None
    assert abs(found[0][2] - z_hand) < 0.05


def test_the_shared_statistics_sweep_equals_the_direct_one():
    """sweep_ncc (the right image's statistics once) against local_ncc per shift."""
    rng = np.random.default_rng(5)
    import cv2

    L, R = (
        cv2.GaussianBlur(rng.uniform(0, 255, (120, 160)).astype(np.float32), (0, 0), 1.2).astype(
            np.uint8
        )
        for _ in range(2)
    )
    shifts = np.array([[-9, 1], [-6, 0], [-3, 0], [0, -1], [2, 2]])
    box, w = (40, 30, 110, 90), 7
    fast = sweep_ncc(L, R, box, shifts, w)
    direct = sweep_ncc_direct(L, R, box, shifts, w)
    assert fast.shape == direct.shape == (5, 60, 70)
    inner = (slice(None), slice(w // 2, -(w // 2)), slice(w // 2, -(w // 2)))
    np.testing.assert_allclose(fast[inner], direct[inner], atol=2e-4)
    assert sweep_ncc(L, R, (0, 0, 50, 50), shifts, w) is None  # a shift leaves the image


def test_a_rendered_hand_in_front_of_the_neck_keeps_its_point(tmp_path):
    """Unscrewing: the right hand turns the lid in front of the neck (frames 62-79 of this
    render, ~27 cm nearer than the head).  Its blob merges with the face's; the plane
    sweep finds it again, and the tracked hand follows."""
    from _tracker_data import make_recording

    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import track_recording

    folder = make_recording(tmp_path / "rec", "unscrewing", seed=3, frames=40, start=40)
    rec = open_recording(folder)
    gt = read_joint_position_csv(folder / "ground_truth.csv")
    wrist, tcp = gt.points["right_wrist"], gt.points["right_hand"]
    middle = wrist + 1.25 * (tcp - wrist)
    last = slice(30, 40)  # frames 70-79, the hand in front of the neck
    good, err = {}, {}
    for layer in ("off", "replace"):
        opts = TrackerOptions.from_dict({"identity": {"face_layer": layer}})
        out = track_recording(rec, opts, seed=0)
        off_by = np.linalg.norm(out.observed["right"][last] - middle[last], axis=1)
        good[layer] = int(np.sum(off_by < 0.03))  # NaN (no c_i) is not good
        err[layer] = np.linalg.norm(out.positions.points["right_hand"][22:] - tcp[22:], axis=1)
    assert good["replace"] >= 8
    assert good["off"] <= 3  # the scene does what it should: the cut-out pieces are cm off
    assert np.nanmean(err["replace"]) < 0.04
    assert np.nanmean(err["replace"]) < 0.7 * np.nanmean(err["off"])


@pytest.mark.parametrize("z_box", [2.35, 3.2])
def test_a_hand_before_a_skin_coloured_box_is_found_with_the_box_own_depth(z_box):
    """``far_depth=None``: the box's depth is where most of its pixels match; a hand
    square 0.45 m or more in front of it is found at its depth, on ARMAR-III's rig."""
    from bimimic.datasets.stereo_planes import textured_planes

    rig = default_rig().in_left_frame()
    z_hand = 1.9
    hand = (300, 200, 345, 245)
    greys = textured_planes(rig, hand, z_box, z_hand, np.random.default_rng(5))
    skin = np.full((480, 640), 255, np.uint8)
    region = (hand[0] - 60, hand[1] - 50, hand[2] + 60, hand[3] + 50)  # the box, mostly
    # the hand may be anywhere from 0.7 m in front of the shoulder to 0.2 m behind it
    found = nearer_layer(rig, greys, skin, region, (1.3, 2.2), None, min_px=300)
    assert found is not None
    X, count = found
    assert abs(X[2] - z_hand) < 0.05
    centre = np.array([(hand[0] + hand[2] - 1) / 2, (hand[1] + hand[3] - 1) / 2])
    # the band of box left of the hand that the hand hides from the right camera
    # matches nearer too: it widens with the depth gap (measured 1.0 and 5.3 px)
    assert np.linalg.norm(project(rig.left, X[None])[0] - centre) < 7.0
    assert count > 0.5 * (hand[2] - hand[0]) * (hand[3] - hand[1])


def test_a_skin_coloured_box_just_behind_the_person_is_no_hand():
    """A box 2.2 m away lies within the hand's depths (1.3-2.3 m): with a fixed far range
    behind them it is taken for a hand; as its own layer it is not, and no hand is there."""
    from bimimic.datasets.stereo_planes import textured_planes

    rig = default_rig().in_left_frame()
    plain = (300, 200, 345, 245)
    greys = textured_planes(rig, plain, 2.2, 2.2, np.random.default_rng(6))  # one plane
    skin = np.full((480, 640), 255, np.uint8)
    region = (plain[0] - 60, plain[1] - 50, plain[2] + 60, plain[3] + 50)
    wrong = nearer_layer(rig, greys, skin, region, (1.3, 2.3), (2.5, 4.0), min_px=300)
    assert wrong is not None and abs(wrong[0][2] - 2.2) < 0.05  # the control
    assert nearer_layer(rig, greys, skin, region, (1.3, 2.3), None, min_px=300) is None


def test_a_face_layer_point_gives_way_to_the_hands_own_blob(tmp_path):
    """Synthetic seed 9500, unscrewing no. 5 (as the benchmark renders it), tracker seed 1:
    the left hand holds the jar in front of the neck while the right one turns the lid
    above it.  Both hands are swept as one by the face layer and its pixels split between
    them, so the left hand's layer point lies ~8 cm toward the right hand while its own
    blob pairs 4 mm off; the track drifted onto the layer point (9-10 cm off from frame
    ~100 on).  The layer point within 12 cm of a hand-sized whole pair is dropped."""
    from _tracker_data import make_recording

    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv
    from bimimic.tracking.options import TrackerOptions
    from bimimic.tracking.tracker import track_recording

    folder = make_recording(
        tmp_path / "r", "unscrewing", 9500, frames=130, demo_no=5, benchmark=True
    )
    rec = open_recording(folder)
    tcp = read_joint_position_csv(folder / "ground_truth.csv").points["left_hand"]
    late = slice(105, 130)
    err = {}
    for defer in (0.0, 0.12):
        opts = TrackerOptions.from_dict({"identity": {"face_layer_defer_m": defer}})
        out = track_recording(rec, opts, seed=1)
        e = np.linalg.norm(out.positions.points["left_hand"][late] - tcp[late], axis=1)
        err[defer] = float(np.nanmean(e))
    assert err[0.0] > 0.06  # the control: the track on the layer point
    assert err[0.12] < 0.035
