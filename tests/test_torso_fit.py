"""The torso found by its outline (tracking.torso_fit): drawn bodies, and the tracker's start."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _tracker_data import make_recording

from bimimic.calibration.rig import default_rig
from bimimic.tracking.contour import render_limbs
from bimimic.tracking.gradient import gradient_image
from bimimic.tracking.options import TrackerOptions
from bimimic.tracking.torso_fit import blurred, fit_torso, outline_scores
from bimimic.tracking.tracker import BodyTracker, track_recording

SHIRT, SKIN, BOARD = (40, 90, 40), (110, 120, 150), (120, 150, 190)


def _drawn_body(origin: np.ndarray, seed: int) -> tuple[BodyTracker, list[np.ndarray]]:
    """Both views of the model's torso, neck and head at ``origin`` (yaw 0) on a textured
    background, with a skin-coloured board touching the face (the start's trap)."""
    bt = BodyTracker(default_rig(), 1.75)
    m = bt.outline
    rng = np.random.default_rng(seed)
    w, h = bt.views[0].camera.size
    wall = np.full((h, w, 3), (150, 160, 170), np.float64) + rng.normal(0, 6, (h, w, 3))
    for _ in range(4):  # posters and shelves: edges away from the person
        x, y = int(rng.integers(0, w - 120)), int(rng.integers(0, h - 100))
        wall[y : y + int(rng.integers(40, 100)), x : x + int(rng.integers(60, 120))] = rng.integers(
            30, 230, 3
        )
    wall = np.clip(wall, 0, 255).astype(np.uint8)
    grads = []
    for view in bt.views:
        img = wall.copy()
        head = origin + m.sphere_centre[0]
        board = head + np.array([0.15, 0.0, 0.05])
        limbs = [(board, board + [0.0, 0.12, 0.0], 0.09, 0.09, BOARD)]
        for a, b, ra, rb in zip(m.cone_start, m.cone_end, *m.cone_r, strict=True):
            limbs.append((origin + a, origin + b, ra, rb, SHIRT))
        limbs.append((head, head, float(m.sphere_r[0]), float(m.sphere_r[0]), SKIN))
        grads.append(gradient_image(render_limbs(img, view, limbs)))
    return bt, grads


@pytest.mark.parametrize("seed", [0, 1])
def test_the_outline_is_found_from_a_guess_25_cm_off(seed: int) -> None:
    truth = np.array([-0.05, -0.15, 2.2])
    bt, grads = _drawn_body(truth, seed)
    at_truth = outline_scores(bt.outline, bt.views, grads, truth[None])[0]
    off = truth + np.array([[0.03, 0, 0], [0, 0.03, 0], [0, 0, 0.08], [0.2, 0, 0]])
    # the cue itself: the drawn outline scores highest where it was drawn
    assert at_truth > outline_scores(bt.outline, bt.views, grads, off).max() + 0.1
    guess = truth + np.array([0.2, -0.12, 0.15])
    fit = fit_torso(bt.outline, bt.views, grads, blurred(grads, 3.0), guess)
    assert np.linalg.norm(fit.origin - truth) < 0.03  # the cones' sides say little of height
    assert fit.score >= at_truth - 0.02


def _head_error(folder: Path, opts: TrackerOptions, frames: slice) -> float:
    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv

    rec = open_recording(folder)
    out = track_recording(rec, opts, seed=0)
    gt = read_joint_position_csv(folder / "ground_truth.csv")
    e = np.linalg.norm(out.positions.points["head"] - gt.points["head"], axis=1)
    return float(np.nanmean(e[frames]))


@pytest.mark.parametrize(
    ("task", "seed", "demo", "without", "within"),
    [
        # a board touching the face: their blob is too large for a head, and the
        # face cut from it is taken from the wrong part in each view, so a second
        # board, head-sized, is the head (0.48 m off)
        ("pouring", 14, 4, 0.4, 0.06),
        # the face merged with a board in both views: the head-sized pair left is
        # the left hand (0.47 m off)
        ("pick-and-place", 16, 3, 0.3, 0.06),
        # the head's pair 33 cm too near (merged in one view): the fit lies on its
        # ray, and the pair is no head point until it comes near the model's head
        # (0.25-0.28 m off without the fit, 0.07-0.09 m with it over frames 5-14)
        ("pouring", 18, 3, 0.2, 0.12),
    ],
)
def test_a_wrong_head_at_the_start_gives_way_to_the_torsos_outline(
    tmp_path: Path, task: str, seed: int, demo: int, without: float, within: float
) -> None:
    """Synthetic recordings as the benchmark renders them, where the start takes something
    else for the head; the torso fitted round every candidate head finds the person."""
    folder = make_recording(tmp_path / "r", task, seed, frames=15, demo_no=demo, benchmark=True)

    def err(on: bool) -> float:
        opts = TrackerOptions.from_dict({"identity": {"torso_fit_at_start": on}})
        return _head_error(folder, opts, slice(5, 15))

    assert err(False) > without  # the control: the start's trap is there
    assert err(True) < within


@pytest.mark.parametrize(
    ("task", "seed", "demo"),
    [
        # the face between two skin-coloured boards at its height, one blob with them
        # in both views: the head-sized pairs are the hands, the right one is taken
        ("pouring", 9100, 5),
        # the face merged with a board: the left hand is taken for the head
        ("pick-and-place", 14, 3),
    ],
)
def test_a_hand_taken_for_the_head_gives_way_to_the_outline_above_it(
    tmp_path: Path, task: str, seed: int, demo: int
) -> None:
    """No candidate head is the face, so fitting round candidates alone keeps a hand for the
    head (the torso 0.4-0.5 m low); the outline fitted 0.3 and 0.6 m above the chosen head
    scores 0.61-0.74 against 0.47-0.55 and is taken (measured 2-5 cm from the true torso)."""
    folder = make_recording(tmp_path / "r", task, seed, frames=15, demo_no=demo, benchmark=True)

    def err(above: list[float]) -> float:
        io = {"torso_fit_above_m": above, "torso_fit_away": False}  # this mechanism alone
        opts = TrackerOptions.from_dict({"identity": io})
        return _head_error(folder, opts, slice(5, 15))

    assert err([]) > 0.3  # the control: only the candidates' fits
    assert err([0.3, 0.6]) < 0.08


def test_a_head_whose_own_outline_lies_far_off_gives_way_to_it(tmp_path: Path) -> None:
    """Synthetic seed 9000, pouring no. 5 (as the benchmark renders it): the face lies inside a
    textured skin-coloured board, so the start takes the right hand for the head.  The
    torso searched round that hand finds the person's outline 0.4 m above it, off the
    hand's ray (0.70 against 0.70 at the true torso), which the start used to ignore as no
    fit of this head, keeping the torso 0.39 m low.  Beating the outline right under the
    hand by the margin, it is taken (measured 1-3 cm from the true torso)."""
    folder = make_recording(tmp_path / "r", "pouring", 9000, frames=30, demo_no=5, benchmark=True)

    def err(on: bool) -> float:
        opts = TrackerOptions.from_dict({"identity": {"torso_fit_away": on}})
        return _head_error(folder, opts, slice(10, 30))

    assert err(False) > 0.3  # the control: the hand's torso
    assert err(True) < 0.08


def test_a_person_in_skin_coloured_clothes_is_found_round_their_one_blob(tmp_path: Path) -> None:
    """Synthetic seed 9400, unscrewing no. 5 (as the benchmark renders it): shirt, sleeves and
    face all lie in IVT's skin range, so the person is one blob of 44,000 px, too large for
    any head, and the face split from it by colour stays one blob with a box in the right
    view.  The start took a board on the wall 0.6 m behind for the head (the body 0.9 m
    off).  The outline searched round the person's blob on the dense grid scores 0.66
    against the board's 0.55 and is taken; on the coarse grid the outline's peak, ~3 cm
    wide, fell between the cells (measured 1 cm from the true torso)."""
    folder = make_recording(
        tmp_path / "r", "unscrewing", 9400, frames=15, demo_no=5, benchmark=True
    )

    def err(on: bool) -> float:
        opts = TrackerOptions.from_dict({"identity": {"torso_fit_large": on}})
        return _head_error(folder, opts, slice(5, 15))

    assert err(False) > 0.5  # the control: the board's torso
    assert err(True) < 0.08
