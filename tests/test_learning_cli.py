"""bimimic learn / keypoints / coordination / recognize: outputs, and exit code 2 with a clear message."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _learning_data import pouring_demo

from bimimic.cli import main
from bimimic.datasets.motion import assembly_files
from bimimic.learning.movement import LearnedMovement
from bimimic.motion_csv import write_demonstration_csv


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos")
    rng = np.random.default_rng(5)
    return [write_demonstration_csv(pouring_demo(rng), root / f"pour{d}.csv") for d in range(5)]


@pytest.fixture(scope="module")
def model_file(demo_files, tmp_path_factory):
    out = tmp_path_factory.mktemp("model") / "pouring.npz"
    assert main(["learn", *map(str, demo_files), "-o", str(out), "--task", "pouring"]) == 0
    return out


def test_learn_coordination_recognize(model_file, demo_files, tmp_path, capsys):
    m = LearnedMovement.load(model_file)
    assert m.task == "pouring" and set(m.models) == {("left", "position"), ("right", "position")}
    capsys.readouterr()
    table = tmp_path / "table.csv"
    assert main(["coordination", str(model_file), "-o", str(table)]) == 0
    out = capsys.readouterr().out
    assert "| CKP (right) | t (s) | Precondition (left) |" in out
    lines = table.read_text().splitlines()
    assert lines[0] == "arm,ckp,time_s,relation,other_arm,other_ckp,other_time_s"
    assert len(lines) - 1 == len(m.relations) > 0
    # recognition between two models: the pouring model and one learned from the assembly data
    other = tmp_path / "assembly.npz"
    assert main(["learn", *map(str, assembly_files()), "-o", str(other), "--q", "0.75"]) == 0
    capsys.readouterr()
    assert main(["recognize", str(model_file), str(other), "--demo", str(demo_files[0])]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["best"] == "pouring" and set(result["loglik"]) == {"pouring", "assembly"}


def test_learn_notes_streams_whose_demonstrations_need_share_no_state(demo_files, tmp_path, capsys):
    """Two demonstrations whose key points fit the HMM's states one each (docs/LEARNING.md):
    the CLI says so on stderr, for exactly those streams (here 7 + 7 key points for 14
    states, 5 + 5 for 10); three demonstrations (21 for 14, 15 for 10) need no note."""
    out = tmp_path / "m.npz"
    assert main(["learn", *map(str, demo_files[:2]), "-o", str(out), "--state-factor", "2"]) == 0
    m = LearnedMovement.load(out)
    err = capsys.readouterr().err
    unshared = m.unshared_streams()
    assert unshared  # 2 x max k states hold any two demonstrations' key points
    for arm, stream in m.key_points:
        named = f"the {arm} {stream} stream has" in err
        assert named == ((arm, stream) in unshared)
        total = sum(len(k) for k in m.key_points[(arm, stream)])
        assert named == (total <= m.models[(arm, stream)].n_states)
    # the pipeline's summary lists them too
    from bimimic.pipeline import movement_summary

    assert movement_summary(m)["unshared_streams"] == sorted(f"{a}/{s}" for a, s in unshared)
    assert main(["learn", *map(str, demo_files[:3]), "-o", str(out), "--state-factor", "2"]) == 0
    assert LearnedMovement.load(out).unshared_streams() == {}
    assert "note:" not in capsys.readouterr().err


def test_learn_options_and_config(demo_files, tmp_path):
    cfg = tmp_path / "config.toml"
    cfg.write_text("[key_points]\nposition_change_m = 0.06\n[learning]\nq = 1.0\n")
    out = tmp_path / "m.npz"
    assert (
        main(
            [
                "learn",
                *map(str, demo_files[:3]),
                "-o",
                str(out),
                "--config",
                str(cfg),
                "--states",
                "12",
                "--init",
                "paper",
                "--delta",
                "0.1",
            ]
        )
        == 0
    )
    m = LearnedMovement.load(out)
    assert m.options.q == 1.0 and m.options.thresholds.position_change_m == 0.06
    assert m.options.init == "paper" and m.options.delta_s == 0.1
    assert all(model.n_states == 12 for model in m.models.values())
    # --init paper picks a terminal last state unless told otherwise; --state-factor sets N
    assert all(model.last_state == "terminal" for model in m.models.values())
    args = ["learn", *map(str, demo_files[:3]), "-o", str(out), "--init", "paper"]
    assert main([*args, "--last-state", "absorbing", "--state-factor", "2"]) == 0
    m = LearnedMovement.load(out)
    assert m.options.last_state == "absorbing" and m.options.state_factor == 2.0
    for key, model in m.models.items():
        assert model.last_state == "absorbing"
        assert model.n_states == 2 * max(len(k) for k in m.key_points[key])
    assert main([*args, "--state-factor", "0.5"]) == 2
    cfg.write_text("[learning]\nqq = 1\n")
    assert main(["learn", *map(str, demo_files[:2]), "-o", str(out), "--config", str(cfg)]) == 2


def test_keypoints_prints_and_plots(demo_files, tmp_path, capsys):
    png = tmp_path / "kp.png"
    assert main(["keypoints", str(demo_files[0]), "-o", str(png)]) == 0
    out = capsys.readouterr().out
    assert "left  position" in out and "key points at t = 0.00" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    assert main(["keypoints", str(assembly_files()[0])]) == 0


def _bad(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


HEADER = "time,left_x,left_y,left_z,right_x,right_y,right_z\n"


@pytest.mark.parametrize(
    ("files", "message"),
    [
        (lambda d, t: [_bad(t, "empty.csv", ""), d[0]], "empty file"),
        (lambda d, t: [_bad(t, "cols.csv", "time,a,b\n0,1,2\n"), d[0]], "unknown CSV"),
        (
            lambda d, t: [
                _bad(t, "half.csv", "time,left_x,left_y,left_z,right_x\n0,1,2,3,4\n"),
                d[0],
            ],
            "missing columns ['right_y', 'right_z']",
        ),
        (
            lambda d, t: [
                _bad(t, "nan.csv", HEADER + "0,nan,0,0,0,0,0\n0.1,inf,0,0,0,0,0\n"),
                d[0],
            ],
            "every row of the left arm",
        ),
        (
            lambda d, t: [_bad(t, "text.csv", HEADER + "0,1,2,x,1,2,3\n"), d[0]],
            "non-numeric value 'x'",
        ),
        (lambda d, t: [d[0]], "at least 2 demonstrations"),
        (
            lambda d, t: [
                _bad(
                    t, "still.csv", HEADER + "".join(f"{i / 30},0,0,0,0,0,0\n" for i in range(60))
                ),
                d[0],
            ],
            "no key points",
        ),
        (
            lambda d, t: [
                d[0],
                _bad(
                    t,
                    "joints.csv",
                    HEADER.strip()
                    + ",left_elbow_flexion\n"
                    + "".join(
                        f"{i / 30},{np.sin(i / 9)},0,0,0,{np.cos(i / 7)},0,0.5\n" for i in range(90)
                    ),
                ),
            ],
            "joints stream is missing in",
        ),
        (lambda d, t: [t / "nothere.csv", d[0]], "file not found"),
    ],
)
def test_bad_input_exits_2_naming_the_file(demo_files, tmp_path, capsys, files, message):
    paths = [str(p) for p in files(demo_files, tmp_path)]
    out = tmp_path / "m.npz"
    assert main(["learn", *paths, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert any(p in err for p in paths)
    assert not out.exists()


def test_bad_model_and_demo_for_the_other_commands(tmp_path, capsys):
    bad = _bad(tmp_path, "model.npz", "nope")
    assert main(["coordination", bad]) == 2
    assert "model.npz" in capsys.readouterr().err
    assert main(["keypoints", _bad(tmp_path, "e.csv", "")]) == 2
    assert "e.csv: empty file" in capsys.readouterr().err
