"""The start checked against a second one where a start hand may be merged with a board."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _tracker_data import make_recording

from bimimic.tracking.options import TrackerOptions
from bimimic.tracking.start_check import (
    SETTLE_FRAMES,
    second_start_options,
    second_start_wins,
)
from bimimic.tracking.tracker import BodyTracker, track_recording


def _results(left: list[float], right: list[float], started: int = 0) -> list[SimpleNamespace]:
    return [
        SimpleNamespace(
            state=None if k < started else np.zeros(12),
            arm_gradient={"left": gl, "right": gr},
        )
        for k, (gl, gr) in enumerate(zip(left, right, strict=True))
    ]


def test_the_second_start_wins_only_by_the_margin_and_with_no_arm_worse() -> None:
    n = 20
    first = _results([0.5] * n, [0.35] * n)
    assert second_start_wins(first, _results([0.5] * n, [0.45] * n), 0.08)
    assert not second_start_wins(first, _results([0.5] * n, [0.42] * n), 0.08)
    # the gain of one arm does not pay for the other's loss
    assert not second_start_wins(first, _results([0.4] * n, [0.6] * n), 0.08)
    assert second_start_wins(first, _results([0.45] * n, [0.6] * n), 0.08)
    # the settling frames do not count: there the second start is far better, then not
    settle = [0.9] * SETTLE_FRAMES + [0.35] * (n - SETTLE_FRAMES)
    assert not second_start_wins(first, _results([0.5] * n, settle), 0.08)
    # nor frames where either has no estimate yet; with none left, the first stands
    late = _results([0.5] * n, [0.6] * n, started=n)
    assert not second_start_wins(first, late, 0.08)
    assert not second_start_wins(_results([0.5] * n, [0.35] * n, started=n), first, 0.08)


def test_the_second_start_caps_the_hands_and_checks_no_further() -> None:
    opts = TrackerOptions.from_dict({"identity": {"start_check_radius_h": 0.03}})
    second = second_start_options(opts)
    assert second.identity.start_hand_radius_h == 0.03
    assert second.identity.start_check_s == 0.0
    assert opts.identity.start_hand_radius_h == 0.05  # the first is left as it was
    assert second.filter == opts.filter and second.skin == opts.skin
    for bad, msg in (
        ({"start_check_s": -1.0}, "start_check_s must be >= 0"),
        ({"start_check_margin": -0.1}, "start_check_margin must be >= 0"),
        ({"start_hand_radius_h": 0.0}, "start_hand_radius_h must be positive"),
        ({"start_check_radius_h": -0.02}, "start_check_radius_h must be positive"),
    ):
        with pytest.raises(ValueError, match=msg):
            TrackerOptions.from_dict({"identity": bad})


def test_a_hand_merged_with_a_board_at_the_start_is_found_by_the_second_start(
    tmp_path: Path,
) -> None:
    """Synthetic seed 13, pouring no. 2 (as the benchmark renders it): at the first frame
    the right hand is one blob with the skin-coloured strip behind the gap between arm
    and torso (0.049 H, where a hand is 0.02-0.03 H).  Started on it, the track follows
    the blob, 20-60 cm off, for the first 1.5 s.  Tracked again with hands capped at
    0.034 H, the arm starts without a hand, takes it a few frames later, and its arm fits
    the image's edges better (mean gradient cue 0.35 -> 0.65), so that start is kept."""
    from bimimic.capture.recording import open_recording
    from bimimic.motion_csv import read_joint_position_csv

    folder = make_recording(tmp_path / "p02", "pouring", 13, frames=45, demo_no=2, benchmark=True)
    rec = open_recording(folder)
    gt = read_joint_position_csv(folder / "ground_truth.csv")

    starts = []

    def right_error(check_s: float, edge_cut: bool = False) -> np.ndarray:
        # the cut along the edges at the start finds this hand on the first frame (the
        # last lines); off, the start takes the merged blob and the check has work to do
        opts = TrackerOptions.from_dict(
            {"identity": {"start_check_s": check_s, "edge_cut_at_start": edge_cut}}
        )
        out = track_recording(rec, opts, seed=0)
        starts.append(out.demo.meta["start"])
        p = out.positions.points["right_hand"]
        return 1000 * np.linalg.norm(p - gt.points["right_hand"][: len(p)], axis=1)

    # the first start took the merged blob
    no_cut = TrackerOptions.from_dict({"identity": {"edge_cut_at_start": False}})
    tracker = BodyTracker(rec.rig, rec.meta["body_height_m"], no_cut, 0, rec.fps)
    for i, t, left, right in rec.frames(0, 1):
        tracker.step(i, t, left, right)
    assert tracker.start_doubt
    assert np.nanmean(right_error(0.0)[20:]) > 150.0  # the control: no second start
    assert np.nanmean(right_error(1.0)[20:]) < 40.0
    assert starts == ["first", "second, hands capped (a start hand was merged)"]
    assert TrackerOptions().identity.start_check_s == 1.0
    # with the defaults the hand is cut out of the strip at once: nothing left to check
    tracker = BodyTracker(rec.rig, rec.meta["body_height_m"], TrackerOptions(), 0, rec.fps)
    for i, t, left, right in rec.frames(0, 1):
        tracker.step(i, t, left, right)
    assert not tracker.start_doubt
    assert np.nanmean(right_error(1.0, edge_cut=True)[20:]) < 40.0
    assert starts[-1] == "first"


def test_the_check_is_reproducible_and_survives_a_recording_shorter_than_it(
    tmp_path: Path,
) -> None:
    """A generator as the seed gives the second start a child of it, so two runs from
    equal generators agree; a recording that ends within the checked second is still
    checked, at its end."""
    from bimimic.capture.recording import open_recording

    folder = make_recording(tmp_path / "p02", "pouring", 13, frames=20, demo_no=2, benchmark=True)
    rec = open_recording(folder)
    # the edge cut off, so that the start is doubtful (the test above)
    opts = TrackerOptions.from_dict({"identity": {"edge_cut_at_start": False}})
    runs = [track_recording(rec, opts, seed=np.random.default_rng(7)) for _ in range(2)]
    for out in runs:
        assert out.frames_tracked == 20
        assert out.demo.meta["start"] != "first"  # checked, though the recording is short
        assert np.isfinite(out.demo.right.position[SETTLE_FRAMES:]).all()
    np.testing.assert_array_equal(runs[0].demo.right.position, runs[1].demo.right.position)
    np.testing.assert_array_equal(runs[0].demo.left.joints, runs[1].demo.left.joints)
