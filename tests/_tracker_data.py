"""Tiny synthetic stereo recordings for the tracker tests (not a test module).

Rendered by :mod:`bimimic.datasets.synth` (the project's generator) into a
temporary folder once per session; the tests read the ground truth, the
tracker never does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


def make_recording(
    folder: Path,
    task: str = "pouring",
    seed: int = 0,
    frames: int = 30,
    start: int = 0,
    box_behind: str | None = None,
    box_kind: str = "wood",
    box_seed: int | None = None,
    demo_no: int = 1,
    benchmark: bool = False,
    **opts,
) -> Path:
    """Write frames ``start .. start+frames-1`` of a natural-speed synthetic demonstration.

    The task keeps its natural duration (hands move at most ~2.5 cm per
    frame at 30 Hz); only the first frames are rendered, to keep tests fast.
    The ground-truth files hold the same frames.  ``box_behind`` ("left" or
    "right"): a skin-coloured board (45 x 35 cm) stands 0.8 m behind that
    hand's first position, so the hand is seen in front of it; ``box_kind``
    is its texture ("wood" or "cardboard", ``datasets.scene``), drawn with
    ``box_seed`` (default ``seed``).  ``benchmark``: demonstration ``demo_no``
    of ``seed`` with the generator's default options, as ``benchmarks/tracking.py``
    renders it (hard conditions by seed, MJPG), instead of a plain FFV1 one.
    """
    from bimimic.capture.writer import RecordingWriter
    from bimimic.datasets.scene import paste_skin_rectangle
    from bimimic.datasets.synth import (
        SynthOptions,
        make_demo,
        make_renderer,
        recording_meta,
        render_frames,
        write_ground_truth,
    )

    o = (
        SynthOptions(**opts)
        if benchmark
        else SynthOptions(codec="FFV1", hard=opts.pop("hard", False), **opts)
    )
    demo = make_demo(task, seed, demo_no, o)
    renderer = None
    if box_behind is not None:
        renderer = make_renderer(demo)
        cam = demo.rig.left
        hand = cam.R @ demo.world_point(f"{box_behind}_hand")[start] + cam.t
        centre = hand * (hand[2] + 0.8) / hand[2]  # on the hand's viewing ray
        renderer.backgrounds = paste_skin_rectangle(
            renderer.backgrounds,
            demo.rig,
            centre,
            (0.45, 0.35),
            box_kind,
            np.random.default_rng(seed if box_seed is None else box_seed),
        )
    frames_it = render_frames(demo, renderer)
    meta = recording_meta(demo)
    with RecordingWriter(folder, demo.rig, o.fps, o.codec, meta) as writer:
        for i, left, right in frames_it:
            if i >= start + frames:
                break
            if i >= start:
                writer.write(left, right)
        write_ground_truth(
            demo, writer.path("ground_truth.csv"), writer.path("ground_truth_body.csv")
        )
    _drop_rows(folder / "ground_truth.csv", start, frames)
    _drop_rows(folder / "ground_truth_body.csv", start, frames)
    return folder


def _drop_rows(path: Path, start: int, frames: int) -> None:
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0]] + lines[1 + start : 1 + start + frames]) + "\n")


def truth(folder: Path):
    """(world joint positions, body-frame hand poses with joint angles) of a recording."""
    from bimimic.motion_csv import read_hand_pose_csv, read_joint_position_csv

    return (
        read_joint_position_csv(folder / "ground_truth.csv"),
        read_hand_pose_csv(folder / "ground_truth_body.csv"),
    )


def body_pose(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """The true body -> left camera pose (R, t) recorded by the generator."""
    import tomllib

    meta = tomllib.loads((folder / "recording.toml").read_text())
    R = np.array(meta["pose"]["body_to_left_camera_R"]).reshape(3, 3)
    t = np.array(meta["pose"]["body_to_left_camera_t"])
    return R, t
