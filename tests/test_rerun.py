"""Rerun recordings of tracking and learning, read back with rerun.chunk.RrdReader."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from _pipeline_data import constructed_trajectory, learn_positions, pouring_demos  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

from bimimic.demonstration import ArmStreams, Demonstration  # noqa: E402


def read_rrd(path: Path) -> dict[str, list]:
    """entity path -> list of its chunks (the static property chunk dropped)."""
    out: dict[str, list] = defaultdict(list)
    for ch in RrdReader(str(path)).stream():
        if ch.entity_path != "/__properties":
            out[ch.entity_path].append(ch)
    return out


def rows(chunks: list) -> int:
    return sum(c.num_rows for c in chunks)


def column(chunks: list, name: str) -> list:
    """All values of one component column, row by row."""
    values = []
    for c in chunks:
        rb = c.to_record_batch()
        if name in rb.schema.names:
            values.extend(rb.column(name).to_pylist())
    return values


@pytest.fixture(scope="module")
def learned():
    demos = pouring_demos(3, seed=1)
    movement = learn_positions(demos)
    trajs = {w: constructed_trajectory(movement, w) for w in (0.0, 0.5, 1.0)}
    return demos, movement, trajs


def test_learning_rrd_has_key_points_relations_and_animated_reproductions(tmp_path, learned):
    from bimimic.viz.rerun_learning import log_learning
    from bimimic.viz.rerun_tracking import open_rrd

    demos, movement, trajs = learned
    path = tmp_path / "learning.rrd"
    rec = open_rrd(path)
    log_learning(rec, movement, {f"d{i}": d for i, d in enumerate(demos)}, trajs)
    rec.flush()
    del rec
    ents = read_rrd(path)
    for arm in ("left", "right"):
        ckps = movement.common[(arm, "position")]
        pos = column(ents[f"/learning/common_key_points/{arm}"], "Points3D:positions")
        assert len(pos) == 1 and len(pos[0]) == len(ckps)
        np.testing.assert_allclose(pos[0], [c.value[:3] for c in ckps], atol=1e-6)
        for i in range(len(demos)):
            kp = column(ents[f"/learning/demos/d{i}/{arm}/key_points"], "Points3D:positions")
            assert len(kp[0]) == len(movement.key_points[(arm, "position")][i])
            # each demonstration's CKP markers lie on its own hand path at the CKP frames
            ck = column(ents[f"/learning/demos/d{i}/{arm}/common_key_points"], "Points3D:positions")
            frames = [c.frames[i] for c in ckps if c.frames[i] >= 0]
            np.testing.assert_allclose(ck[0], demos[i].arm(arm).position[frames], atol=1e-6)
    text = column(ents["/learning/relations"], "TextDocument:text")[0][0]
    assert "CKP (right)" in text and "Precondition (left)" in text
    n_pos_rel = sum(r.stream == "position" for r in movement.relations)
    arrows = column(ents["/learning/relations/arrows"], "Arrows3D:vectors")
    assert len(arrows[0]) == n_pos_rel > 0
    for w, traj in trajs.items():
        base = f"/reproduction/omega_{w:g}"
        assert rows(ents[f"{base}/left/hand"]) == len(traj.time)
        assert rows(ents[f"{base}/body/skeleton"]) == len(traj.time)
        assert rows(ents[f"{base}/joints/left_forearm_twist"]) == len(traj.time)
        hands = column(ents[f"{base}/right/hand"], "Points3D:positions")
        np.testing.assert_allclose(
            np.array([h[0] for h in hands]), traj.position["right"], atol=1e-5
        )
        assert "frame" in ents[f"{base}/left/hand"][0].timeline_names
        assert "time" in ents[f"{base}/left/hand"][0].timeline_names


def _tiny_recording(folder: Path, n: int = 6):
    """A real recording folder: a bright square per hand moving in both images (FFV1)."""
    from bimimic.calibration.rig import default_rig, project
    from bimimic.capture.recording import open_recording
    from bimimic.capture.writer import RecordingWriter

    rig = default_rig().in_left_frame()
    hand = np.array([[0.1, 0.0, 1.2], [-0.1, 0.0, 1.2]])
    with RecordingWriter(folder, rig, fps=15.0, codec="FFV1", meta={"body_height_m": 1.7}) as w:
        for i in range(n):
            imgs = []
            for cam in (rig.left, rig.right):
                img = np.full((cam.size[1], cam.size[0], 3), 40, np.uint8)
                for uv in project(cam, hand + [0.01 * i, 0, 0]):
                    u, v = int(uv[0]), int(uv[1])
                    img[v - 8 : v + 8, u - 8 : u + 8] = (120, 160, 220)
                imgs.append(img)
            w.write(*imgs)
    return open_recording(folder), hand


def test_tracking_rrd_images_overlays_cameras_and_series(tmp_path):
    from bimimic.viz.rerun_tracking import log_tracking, open_rrd

    pytest.importorskip("bimimic.capture.writer")
    recording, hand = _tiny_recording(tmp_path / "rec", n=6)
    n = recording.n_frames
    t = recording.timestamps
    joints = np.column_stack([np.linspace(0, 0.5, n), np.linspace(0.2, 1.2, n)])
    arm = ArmStreams(
        time=t,
        position=np.zeros((n, 3)),
        joints=joints,
        joint_names=("shoulder_flexion", "elbow_flexion"),
    )
    demo = Demonstration(arm, arm, confidence={"ess": np.linspace(0.1, 0.9, n)})

    class Dbg:  # the FrameDebug fields log_tracking reads (docs/PIPELINE.md)
        def __init__(self, i):
            self.frame = i
            self.blobs_left = np.array([[100.0, 120.0], [300.0, 140.0]])
            self.blobs_right = np.array([[90.0, 120.0]])
            self.blob_boxes_left = np.array([[90.0, 110.0, 110.0, 130.0]])
            self.points_3d = hand
            self.particle_hands = np.repeat(hand[None], 7, axis=0)
            self.contour_left = [np.array([[0.0, 0.0], [10.0, 10.0], [20.0, 0.0]])]
            self.observed = {"head": None, "left": hand[0], "right": hand[1]}
            self.torso_yaw = 0.01 * i
            self.yaw_shoulders = np.nan if i < 4 else 0.3  # none before enough measurements

    debug = [Dbg(i) for i in range(0, n, 2)]  # debug for every other frame
    path = tmp_path / "t.rrd"
    rec = open_rrd(path)
    log_tracking(rec, recording, demo, debug, entity="tracking/rec", image_every=2)
    rec.flush()
    del rec
    ents = read_rrd(path)
    root = "/tracking/rec/world"
    assert rows(ents[f"{root}/cam_left/image"]) == len(range(0, n, 2)) + 1  # + static Pinhole
    blobs = column(ents[f"{root}/cam_left/image/blobs"], "Points2D:positions")
    assert len(blobs) == len(debug) and len(blobs[0]) == 2
    assert rows(ents[f"{root}/cam_right/image/particles/left"]) == len(debug)
    # particles' hands projected into the right image where the rig puts them
    from bimimic.calibration.rig import project

    uv = column(ents[f"{root}/cam_right/image/particles/right"], "Points2D:positions")[0]
    np.testing.assert_allclose(uv[0], project(recording.rig.right, hand[1:2])[0], atol=1e-3)
    # the two camera poses are one baseline apart
    tl = np.array(column(ents[f"{root}/cam_left"], "Transform3D:translation")[0])
    tr = np.array(column(ents[f"{root}/cam_right"], "Transform3D:translation")[0])
    assert abs(np.linalg.norm(tr - tl) - recording.rig.baseline_m) < 1e-6
    assert rows(ents["/tracking/rec/joints/left_elbow_flexion"]) == n
    yaw = column(ents["/tracking/rec/torso/yaw"], "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(yaw), 0.01 * np.arange(0, n, 2), atol=1e-12)
    held = column(ents["/tracking/rec/torso/yaw_shoulders"], "Scalars:scalars")
    assert len(held) == len(range(4, n, 2)) and np.allclose(np.ravel(held), 0.3)
    conf = column(ents["/tracking/rec/confidence/ess"], "Scalars:scalars")
    np.testing.assert_allclose(np.ravel(conf), np.linspace(0.1, 0.9, n), atol=1e-9)
    labels = column(ents[f"{root}/observed"], "Points3D:labels")
    assert labels[0] == ["left", "right"]  # the missing head is left out
    pts = column(ents[f"{root}/points_3d"], "Points3D:positions")
    np.testing.assert_allclose(pts[0], hand, atol=1e-6)
    if "bimimic.tracking.body.fk" in __import__("sys").modules or _has_fk():
        assert rows(ents[f"{root}/body/skeleton"]) == n


def _has_fk() -> bool:
    try:
        import bimimic.tracking.body.fk  # noqa: F401
        import bimimic.tracking.body.model  # noqa: F401
    except ImportError:
        return False
    return True


def test_merge_rrds_gives_one_recording_with_every_entity(tmp_path):
    from bimimic.viz.rerun_tracking import merge_rrds, open_rrd

    parts = []
    for k in ("a", "b"):
        p = tmp_path / f"{k}.rrd"
        rec = open_rrd(p, recording_id=k)
        for i in range(4):
            rec.set_time("frame", sequence=i)
            rec.log(f"{k}/x", rr.Scalars(float(i)))
        rec.flush()
        del rec
        parts.append(p)
    out = merge_rrds(parts, tmp_path / "all.rrd", recording_id="run")
    reader = RrdReader(str(out))
    assert [r.recording_id for r in reader.recordings()] == ["run"]
    ents = read_rrd(out)
    assert rows(ents["/a/x"]) == 4 and rows(ents["/b/x"]) == 4
    assert not list(tmp_path.glob(".all.rrd*"))  # atomic: no temp file left
