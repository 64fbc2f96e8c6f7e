"""The sleeve-region cue: an upper arm's axis should project onto its sleeve's colour."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from _tracker_data import make_recording

from bimimic.calibration.rig import default_rig, project
from bimimic.tracking.contour import ViewGeometry
from bimimic.tracking.options import TrackerOptions
from bimimic.tracking.region import colour_mask, region_term, skin_closeness


def test_colour_mask_is_the_colour_box_inside_the_image_box_only() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    colour = np.array([120.0, 100.0, 150.0])
    box = (20, 10, 140, 100)
    got = colour_mask(img, colour, 60.0, box)
    # reference: every pixel, each channel within the threshold
    want = (np.abs(img.astype(np.float64) - colour) <= 60.0).all(axis=2)
    inside = np.zeros(want.shape, bool)
    inside[10:100, 20:140] = True
    assert np.array_equal(got > 0, want & inside)
    assert 0 < (got > 0).sum() < inside.sum()  # the random image has some of it, not all
    assert not colour_mask(img, colour, 60.0, (200, 0, 300, 50)).any()  # a box off the image


def test_the_sleeve_term_prefers_the_upper_arm_that_lies_on_its_sleeve() -> None:
    """A teal band in the image (the sleeve) against a pink background: of two upper arms
    from the same shoulder, the one whose axis projects onto the band scores 0, the one
    raised to the side (held out level) up to the cap's penalty."""
    rig = default_rig()
    cam = rig.left
    view = ViewGeometry.of(cam, np.eye(3), np.zeros(3))
    w, h = cam.size
    img = np.full((h, w, 3), (180, 120, 230), np.uint8)  # pink (BGR)
    shoulder = np.array([0.0, -0.1, 2.0])
    elbow = np.array([0.0, 0.18, 2.0])  # hanging down, in the left camera's frame
    side = np.array([0.28, -0.1, 2.0])  # the same length, held out level
    a, b = project(cam, np.stack([shoulder, elbow])).astype(int)
    cv2.line(img, tuple(int(v) for v in a), tuple(int(v) for v in b), (140, 130, 20), 20)
    box = (0, 0, w, h)
    teal = np.array([140.0, 130.0, 20.0])
    closeness = skin_closeness(colour_mask(img, teal, 25.0, box), 18.0, box, precise=False)
    f = np.array([0.3, 0.5, 0.7])
    arms = np.stack(
        [shoulder + f[:, None] * (e - shoulder) for e in (elbow, side)]
    )  # (2 particles, 3 points, 3)
    term = region_term([view], [closeness], arms, 18.0, 10.0)
    assert term[0] == pytest.approx(0.0)
    assert term[1] < -1.0
    assert term[1] >= -0.5 * (18.0 / 10.0) ** 2 - 1e-9  # never beyond the cap


def test_sleeve_options_are_checked_and_scale_with_the_image() -> None:
    with pytest.raises(ValueError, match="sleeve_sigma_px"):
        TrackerOptions.from_dict({"likelihood": {"sleeve_sigma_px": -1.0}})
    with pytest.raises(ValueError, match="sleeve_fractions"):
        TrackerOptions.from_dict({"likelihood": {"sleeve_fractions": [0.5, 1.5]}})
    half = TrackerOptions.from_dict({"likelihood": {"sleeve_sigma_px": 10.0}}).scaled_to_width(320)
    assert half.likelihood.sleeve_sigma_px == pytest.approx(5.0)
    assert half.likelihood.sleeve_cap_px == pytest.approx(9.0)


def test_a_forearm_toward_the_cameras_keeps_its_elbow_down_by_the_sleeve(tmp_path: Path) -> None:
    """Synthetic seed 9700, unscrewing no. 4 (as the benchmark renders it): the right hand
    rests low with its forearm toward the cameras, so the hand's point leaves the swivel
    to the contour.  Under tracker seed 0 the elbow swings out over a striped box beside
    the arm (shoulder flexion 25.9 deg off over frames 40-79; seeds 1-2 keep it, 4.3-5.1
    deg).  The teal sleeve's colour keeps the upper arm on the sleeve: 3.5-3.9 deg under
    seeds 0-2."""
    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_hand_pose_csv
    from bimimic.tracking.tracker import track_recording

    folder = make_recording(
        tmp_path / "u04", "unscrewing", 9700, frames=80, demo_no=4, benchmark=True
    )
    rec = open_recording(folder)
    truth = read_hand_pose_csv(folder / "ground_truth_body.csv").arm("right")
    names = list(truth.joint_names)

    def shoulder_error(sigma_px: float, seed: int) -> float:
        opts = TrackerOptions.from_dict({"likelihood": {"sleeve_sigma_px": sigma_px}})
        arm = track_recording(rec, opts, seed=seed).demo.arm("right")
        c = arm.joint_names.index("shoulder_flexion")
        d = arm.joints[40:80, c] - truth.joints[40:80, names.index("shoulder_flexion")]
        return float(np.degrees(np.nanmean(np.abs(d))))

    assert shoulder_error(0.0, 0) > 15.0  # the control: the elbow out over the box
    assert max(shoulder_error(10.0, s) for s in (0, 1, 2)) < 8.0
    assert TrackerOptions().likelihood.sleeve_sigma_px == 10.0


def test_the_fast_closeness_is_within_a_third_of_a_pixel_of_the_euclidean() -> None:
    """OpenCV's 5x5 distance mask, which the sleeve cue uses for speed, against the precise
    transform: 5 / 255 of the 18 px cap is 0.35 px."""
    rng = np.random.default_rng(0)
    mask = np.zeros((200, 300), np.uint8)
    for _ in range(12):
        centre = (int(rng.integers(0, 300)), int(rng.integers(0, 200)))
        cv2.circle(mask, centre, int(rng.integers(3, 20)), 255, -1)
    precise = skin_closeness(mask, 18.0).astype(int)
    fast = skin_closeness(mask, 18.0, precise=False).astype(int)
    assert np.abs(precise - fast).max() <= 5
    assert np.array_equal(precise == 255, fast == 255)  # on the mask either way


def test_the_cue_is_off_where_the_shirt_has_the_sleeves_colour(tmp_path: Path) -> None:
    """The plain 40-frame pouring recording of the tracker's tests: its sleeves have the
    shirt's colour, so an upper arm over the torso would cost nothing and one beside it
    the cap, and the cue would pull the arms in (per-joint shoulder MAE 4.2-4.6 ->
    5.2-5.7 deg over tracker seeds 0-2).  The chest is looked at when the sleeve's colour
    is learnt, and the cue left off: the tracks are those without it, to the bit."""
    import tomllib

    from bimimic.capture.recording import open_recording
    from bimimic.tracking.options import FilterOptions, LikelihoodOptions
    from bimimic.tracking.tracker import track_recording

    folder = make_recording(tmp_path / "pouring_01", frames=40, objects=False)
    look = tomllib.loads((folder / "recording.toml").read_text())["appearance"]
    assert look["sleeves_bgr"] == look["shirt_bgr"]  # the scene does what it should
    rec = open_recording(folder)

    def joints(sigma_px: float) -> np.ndarray:
        opts = TrackerOptions(
            filter=FilterOptions(particles=150, layers=1),
            likelihood=LikelihoodOptions(sleeve_sigma_px=sigma_px),
        )
        arm = track_recording(rec, opts, seed=0).demo.arm("right")
        return arm.joints

    assert np.array_equal(joints(10.0), joints(0.0), equal_nan=True)
