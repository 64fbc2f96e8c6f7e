"""A reduced ``bimimic run`` on the synthetic pouring task: video -> tracking -> learning ->
coordination -> reproduction, checked against the synthetic ground truth."""

from __future__ import annotations

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bimimic.datasets.synth")
pytest.importorskip("bimimic.tracking.tracker")

from bimimic.pipeline import SAMPLE, RunOptions, run_pipeline  # noqa: E402
from bimimic.project import load_project  # noqa: E402

#: 3 demonstrations of 8 s at 15 fps, 640x480, 150 particles (the sample's tracker settings):
#: about 30-40 s on 2 cores (synthesis included).  Not 2: two demonstrations of 6 and 11
#: key points fit the 17 states of their HMM (1.5 x 11) one key point per state, so no
#: state needs to be shared, and whether Baum-Welch shares any came down to the packages'
#: last bits (the right hand's position: 1 common key point, the start, under numpy 2.4.6
#: and OpenCV 5.1; the glass was never reached).  Three have 25 key points for 17 states.
REDUCED = {**SAMPLE, "n": 3, "duration_s": 8.0, "fps": 15.0, "particles": 150, "scale": 1.0}


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    """``bimimic run --out DIR`` (the built-in sample, reduced), through the CLI."""
    import json

    from bimimic import pipeline
    from bimimic.cli import main

    root = tmp_path_factory.mktemp("sample")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(pipeline, "SAMPLE", REDUCED)
        code = main(["run", "--out", str(root), "--no-progress", "--rrd-image-every", "4"])
    summary = json.loads((root / "summary.json").read_text())
    assert code == 0, summary
    return root, summary["stages"]


def _ground_truth(root: Path):
    """Per recording: its events and its body-frame ground-truth hand paths."""
    from bimimic.motion_csv import read_hand_pose_csv

    out = []
    for rec in sorted((root / "recordings").iterdir()):
        table = tomllib.loads((rec / "recording.toml").read_text())["events"]
        out.append((nested_events(table), read_hand_pose_csv(rec / "ground_truth_body.csv")))
    return out


def nested_events(table: dict) -> dict[str, dict[str, float]]:
    """{"left": {"tilted": t}} from either nested tables or flat "left.tilted" / "left/tilted" keys."""
    out: dict[str, dict[str, float]] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.setdefault(key, {}).update({k: float(v) for k, v in value.items()})
        else:
            arm, label = key.replace("/", ".").split(".", 1)
            out.setdefault(arm, {})[label] = float(value)
    return out


@pytest.mark.slow
def test_every_stage_runs_and_writes_its_outputs(sample_run):
    root, results = sample_run
    assert {n: r["status"] for n, r in results.items()} == {
        "calibrate": "fresh",
        "track": "ran",
        "learn": "ran",
        "coordination": "ran",
        "reproduce": "ran",
        "figures": "ran",
        "rerun": "ran",
    }, {n: r["message"] for n, r in results.items()}
    for name in (
        "model.npz",
        "coordination.md",
        "coordination.csv",
        "trajectory.npz",
        "trajectory.csv",
        "bimimic.rrd",
        "summary.md",
        "summary.json",
        "figures/fig6_hand_paths.png",
        "figures/table1.md",
    ):
        assert (root / name).exists(), name
    # the tracker found the hands most of the time
    assert len(results["track"]["info"]["recordings"]) == REDUCED["n"]
    for name, info in results["track"]["info"]["recordings"].items():
        assert info["left_valid_share"] > 0.7 and info["right_valid_share"] > 0.7, name


@pytest.mark.slow
def test_coordination_table_is_consistent_with_the_model(sample_run):
    from bimimic.learning.movement import LearnedMovement

    root, _ = sample_run
    movement = LearnedMovement.load(root / "model.npz")
    with open(root / "coordination.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:7] == [
        "arm",
        "ckp",
        "time_s",
        "relation",
        "other_arm",
        "other_ckp",
        "other_time_s",
    ]
    assert len(rows) == len(movement.relations) > 0
    for row in rows:
        n_ckp = len(movement.common[(row["arm"], "position")])
        assert 1 <= int(row["ckp"]) <= n_ckp
        assert row["arm"] != row["other_arm"]
        if row["relation"] == "after":
            assert float(row["time_s"]) > float(row["other_time_s"])
        else:
            assert row["relation"] == "simultaneous"


def check_pouring_order(traj, truth, radius_m: float = 0.08) -> None:
    """The reproduced movement pours as the demonstrations did (ground truth, body frame).

    The right hand brings the glass to where the demonstrations held it
    (``glass_in_place``), the left hand brings the bottle to where they
    poured (``tilted``) and stays there, and the pour (the middle of the left
    hand's stay there) comes after the right hand's arrival.  In the synthetic
    demonstrations this holds with a margin of >= 0.9 s (300 of 300 sampled);
    the left hand's mere *arrival* at the glass does not (it precedes the
    glass in about 40 %): the coordination is about pouring, not arriving.
    """
    # the synthetic script keeps the order in every demonstration
    assert all(ev["right"]["glass_in_place"] < ev["left"]["pour_start"] for ev, _ in truth)

    def at(demo, arm, t):
        s = demo.arm(arm)
        return s.position[int(np.argmin(np.abs(s.time - t)))]

    pours = np.array([at(gt, "left", ev["left"]["tilted"]) for ev, gt in truth])
    glasses = np.array([at(gt, "right", ev["right"]["glass_in_place"]) for ev, gt in truth])
    pour, glass = pours.mean(axis=0), glasses.mean(axis=0)
    # "reaches" = as close to the demonstrations' mean pose as the farthest demonstration
    # is (people of different heights, objects a few cm elsewhere), and at least radius_m
    r_pour = max(radius_m, float(np.linalg.norm(pours - pour, axis=1).max()))
    r_glass = max(radius_m, float(np.linalg.norm(glasses - glass, axis=1).max()))
    assert np.isfinite(traj.joints).all() and np.isfinite(traj.position["left"]).all()
    mean_duration = np.mean([gt.left.time[-1] for _, gt in truth])
    assert 0.6 * mean_duration < traj.duration < 1.5 * mean_duration
    d_pour = np.linalg.norm(traj.position["left"] - pour, axis=1)
    d_glass = np.linalg.norm(traj.position["right"] - glass, axis=1)
    near_pour, near_glass = d_pour < r_pour, d_glass < r_glass
    assert near_pour.any(), (
        f"the reproduced left hand never reaches the pouring pose (closest "
        f"{d_pour.min():.3f} m at {traj.time[np.argmin(d_pour)]:.2f} s; radius {r_pour:.3f} m)"
    )
    assert near_glass.any(), (
        f"the reproduced right hand never reaches the glass pose (closest "
        f"{d_glass.min():.3f} m at {traj.time[np.argmin(d_glass)]:.2f} s; radius {r_glass:.3f} m)"
    )
    stay = traj.time[np.flatnonzero(near_pour)]
    t_pour = 0.5 * (stay[0] + stay[-1])
    t_glass = traj.time[np.argmax(near_glass)]
    assert t_glass < t_pour, (t_glass, t_pour)
    return t_glass


def check_tilt_after_glass(traj, truth, t_glass: float, max_deg: float = 20.0) -> None:
    """With hand orientations: the reproduced left hand takes the demonstrations' tilted
    (pouring) orientation, 60-75 degrees from the upright bottle, only after the
    right hand has brought the glass (Table 1's key relation, Sec. 5)."""
    from scipy.spatial.transform import Rotation

    def at(demo, t):
        s = demo.left
        return s.orientation[int(np.argmin(np.abs(s.time - t)))]

    each = Rotation.from_euler("xyz", [at(gt, ev["left"]["tilted"]) for ev, gt in truth])
    tilted = each.mean()
    # as close to the mean tilted orientation as the farthest demonstration is, >= max_deg
    limit = max(max_deg, float(np.degrees((each * tilted.inv()).magnitude()).max()))
    q = traj.quaternion["left"]  # w, x, y, z
    angle = np.degrees((Rotation.from_quat(q[:, [1, 2, 3, 0]]) * tilted.inv()).magnitude())
    assert angle.min() < limit, (
        f"the left hand never tilts (closest {angle.min():.1f} deg, limit {limit:.1f} deg)"
    )
    t_tilt = traj.time[np.argmax(angle < limit)]
    assert t_glass < t_tilt, (t_glass, t_tilt)


@pytest.mark.slow
def test_reproduced_left_hand_pours_after_the_right_hand_placed_the_glass(sample_run):
    from bimimic.learning.trajectory import load_trajectory

    root, _ = sample_run
    check_pouring_order(load_trajectory(root / "trajectory.npz"), _ground_truth(root))


def _csv_truth(folder: Path, seed: int = 11, n: int = 5):
    """n synthetic pouring demonstrations as hand-pose CSVs (no rendering) + their events."""
    from bimimic.datasets.synth import SynthOptions, make_demo, write_ground_truth
    from bimimic.motion_csv import read_hand_pose_csv

    folder.mkdir(parents=True, exist_ok=True)
    truth = []
    for k in range(1, n + 1):
        demo = make_demo("pouring", seed, k, SynthOptions(fps=15.0, duration_s=8.0), n_demos=n)
        csv_path = folder / f"pouring_{k:02d}.csv"
        write_ground_truth(demo, folder / f".joints_{k}.csv", csv_path)
        truth.append((nested_events(demo.trajectory.events), read_hand_pose_csv(csv_path)))
    return truth


def test_the_pouring_checks_hold_on_every_demonstration_itself(tmp_path):
    """The checks are fair: each ground-truth demonstration, taken as the trajectory, passes."""
    from bimimic.learning.trajectory import load_trajectory

    truth = _csv_truth(tmp_path)
    for k in range(1, len(truth) + 1):
        traj = load_trajectory(tmp_path / f"pouring_{k:02d}.csv")
        check_tilt_after_glass(traj, truth, check_pouring_order(traj, truth))


def test_hand_pose_csv_project_reproduces_the_pouring_order(tmp_path):
    """The paper's magnetic-tracker route: hand-pose CSVs (the synthetic ground truth)
    as the project's recordings, no video; learning -> coordination -> reproduction."""
    from bimimic.learning.trajectory import load_trajectory

    truth = _csv_truth(tmp_path / "recordings")
    (tmp_path / "config.toml").write_text(
        'task = "pouring"\n[recordings]\npaths = ["recordings/*.csv"]\n'
        # the sample project's measured options (docs/LEARNING.md, docs/REPRODUCTION.md)
        "[hmm]\nstate_factor = 1.5\n[reproduction]\nshape = true\n"
    )
    opts = RunOptions(out=tmp_path / "out", progress=False, log=lambda s: None)
    results = {r.name: r.status for r in run_pipeline(load_project(tmp_path), opts)}
    assert results["reproduce"] == "ran", results
    traj = load_trajectory(tmp_path / "out" / "trajectory.npz")
    t_glass = check_pouring_order(traj, truth)
    check_tilt_after_glass(traj, truth, t_glass)
