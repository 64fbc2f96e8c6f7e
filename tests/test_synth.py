"""Synthetic recordings end to end: the folder, its ground truth, and what the videos show."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from bimimic.calibration.formats import read_calibration
from bimimic.calibration.rig import project
from bimimic.capture.recording import open_recording
from bimimic.cli import main
from bimimic.datasets.scene import skin_mask
from bimimic.datasets.synth import (
    PROPORTION_KEYS,
    SceneBuilder,
    SynthOptions,
    make_demo,
    synth_dataset,
)
from bimimic.datasets.tasks import TASKS
from bimimic.demonstration import ARM_JOINT_NAMES, ARMS
from bimimic.motion_csv import read_hand_pose_csv, read_joint_position_csv
from bimimic.tracking.body.fk import forward_kinematics
from bimimic.tracking.body.ik import arm_ik
from bimimic.tracking.body.model import build_body_model
from bimimic.tracking.body.urdf import pinocchio_configuration, point_frames, to_pinocchio

FRAMES = 16
GROUPS = [f"{a}_{j}" for a in ARMS for j in ("shoulder", "elbow", "wrist", "hand")] + ["head"]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    """One short recording per task (full 640x480, MJPG), easy and hard mixed."""
    out = tmp_path_factory.mktemp("synth")
    folders = {}
    for k, task in enumerate(TASKS):
        opt = SynthOptions(frames=FRAMES, hard=(k == 1))
        folders[task] = synth_dataset(task, 1, 7, out / task, opt, progress=False)[0]
    return folders


def _meta(folder: Path) -> dict:
    with open(folder / "recording.toml", "rb") as fh:
        return tomllib.load(fh)


def _pose(meta: dict) -> tuple[np.ndarray, np.ndarray]:
    p = meta["pose"]
    return np.reshape(p["body_to_world_R"], (3, 3)), np.asarray(p["body_to_world_t"])


def test_folder_holds_the_recording_and_both_ground_truth_files(recordings):
    for task, folder in recordings.items():
        assert folder.name == f"{task}_01"
        for name in ("left.avi", "right.avi", "calibration.yml", "recording.toml"):
            assert (folder / name).is_file()
        rec = open_recording(folder)
        assert rec.n_frames == FRAMES and rec.fps == 30.0
        meta = _meta(folder)
        assert meta["task"] == task and meta["demo"] == 1 and meta["seed"] == 7
        assert 1.55 <= meta["body_height_m"] <= 1.95
        assert isinstance(meta["hard"], bool) and "conditions" in meta
        jp = read_joint_position_csv(folder / "ground_truth.csv")
        assert set(GROUPS) <= set(jp.points)
        assert (
            len(jp.time) == FRAMES and np.isfinite(np.stack([jp.points[g] for g in GROUPS])).all()
        )
        demo = read_hand_pose_csv(folder / "ground_truth_body.csv")
        for arm in ARMS:
            s = demo.arm(arm)
            assert s.joint_names == ARM_JOINT_NAMES and s.valid.all()
            assert np.allclose(s.joints[:, :2], 0.0)  # theta1 = theta2 = 0 (Sec. 3)
            assert s.orientation is not None
    pouring = _meta(recordings["pouring"])
    assert pouring["hard"] is True
    assert pouring["events"]["right.glass_in_place"] < pouring["events"]["left.pour_start"]


def test_ground_truth_agrees_with_pinocchio_fk_and_the_recorded_pose(recordings):
    """Independent reference: Pinocchio FK of the written joint angles -> the world points."""
    for folder in recordings.values():
        meta = _meta(folder)
        body = build_body_model(meta["body_height_m"])
        model = to_pinocchio(body)
        data = model.createData()
        table = np.genfromtxt(folder / "ground_truth_body.csv", delimiter=",", names=True)
        q = np.column_stack([table[f"{a}_{n}"] for a in ARMS for n in ARM_JOINT_NAMES])
        jp = read_joint_position_csv(folder / "ground_truth.csv")
        R, t = _pose(meta)
        frames = {g: point_frames()[g] for g in GROUPS}
        for i in range(0, len(q), 5):
            pin.framesForwardKinematics(model, data, pinocchio_configuration(model, body, q[i]))
            for g, fname in frames.items():
                p_body = data.oMf[model.getFrameId(fname)].translation
                assert np.allclose(R @ p_body + t, jp.points[g][i], atol=1e-6), g
            for arm in ARMS:
                M = data.oMf[model.getFrameId(f"{arm}_hand")]
                assert np.allclose(
                    M.translation, [table[f"{arm}_{c}"][i] for c in "xyz"], atol=1e-6
                )
                qw, qx, qy, qz = (table[f"{arm}_q{c}"][i] for c in "wxyz")
                quat = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
                assert np.allclose(quat, M.rotation, atol=1e-6)


def test_all_joints_project_inside_both_images(recordings):
    for folder in recordings.values():
        rig = read_calibration(folder / "calibration.yml")
        jp = read_joint_position_csv(folder / "ground_truth.csv")
        X = np.concatenate([jp.points[g] for g in GROUPS])
        for cam in (rig.left, rig.right):
            uv = project(cam, X)
            w, h = cam.size
            assert np.isfinite(uv).all()
            assert (uv[:, 0] > 0).all() and (uv[:, 0] < w - 1).all()
            assert (uv[:, 1] > 0).all() and (uv[:, 1] < h - 1).all()
        d = np.linalg.norm(jp.points["head"] @ rig.left.R.T + rig.left.t, axis=1)
        assert (d > 1.2).all() and (d < 2.8).all()


def test_hands_and_head_lie_on_skin_pixels_of_the_decoded_videos(recordings):
    """The tracker's distance cue (Sec. 4) needs the GT hands and head to be skin blobs."""
    for task, folder in recordings.items():
        rec = open_recording(folder)
        jp = read_joint_position_csv(folder / "ground_truth.csv")
        hits = {g: [] for g in ("left_hand", "right_hand", "head")}
        for i, _, left, right in rec.frames():
            for img, cam in ((left, rec.rig.left), (right, rec.rig.right)):
                mask = skin_mask(img)
                for g in hits:
                    u, v = np.round(project(cam, jp.points[g][i : i + 1])[0]).astype(int)
                    hits[g].append(bool(mask[v, u]))
        for g, h in hits.items():
            assert np.mean(h) >= 0.9, (task, g, np.mean(h))
        assert np.mean(hits["head"]) == 1.0


def test_hard_recordings_have_skin_coloured_things_in_the_background(recordings):
    def stray_skin(folder: Path) -> int:
        rec = open_recording(folder)
        left, _ = rec.frame(0)
        jp = read_joint_position_csv(folder / "ground_truth.csv")
        mask = skin_mask(left)
        uv = project(
            rec.rig.left, np.stack([jp.points[g][0] for g in ("left_hand", "right_hand", "head")])
        )
        vv, uu = np.mgrid[: mask.shape[0], : mask.shape[1]]
        near = np.zeros_like(mask)
        for u, v in uv:
            near |= (uu - u) ** 2 + (vv - v) ** 2 < 60**2
        return int((mask & ~near).sum())

    hard, easy = recordings["pouring"], recordings["pick-and-place"]
    assert _meta(hard)["variation"]["skin_distractors"] >= 2
    assert stray_skin(hard) > stray_skin(easy) + 1500


def test_hand_behind_the_torso_is_hidden():
    """Painter's order: a hand behind the back shows the shirt, the same hand in front shows skin."""
    demo = make_demo("pouring", 0, 1, SynthOptions(hard=False, objects=False, frames=4))
    body = demo.body
    R_cb, t_cb = demo.body_to_camera
    results = {}
    for side, x in (("behind", -0.2), ("front", 0.2)):
        target = np.array([[x, -0.02, -0.30]])
        res = arm_ik(body, "right", target)
        assert res.error_m[0] < 0.02
        q = np.zeros((1, 18))
        q[0, body.arm_columns("right")] = res.q9[0]
        q[0, body.arm_columns("left")] = demo.q[0, body.arm_columns("left")]
        demo.poses = forward_kinematics(body, np.repeat(q, demo.n_frames, 0))
        from bimimic.datasets.synth import make_renderer

        left, _ = make_renderer(demo).render(SceneBuilder(demo).scene(0))
        p_world = demo.world_point("right_hand")[0]
        u, v = np.round(project(demo.rig.left, p_world[None])[0]).astype(int)
        results[side] = bool(skin_mask(left)[v, u])
        # the hand projects inside the torso's silhouette from this camera
        torso = demo.world_point("torso_top")[0]
        r_px = demo.rig.left.K[0, 0] * body.limbs[0].r_start / demo.body_to_camera[1][2]
        assert abs(project(demo.rig.left, torso[None])[0][0] - u) < 0.8 * r_px
    assert results == {"behind": False, "front": True}


def test_same_seed_gives_identical_ground_truth_and_another_seed_does_not(tmp_path):
    opt = SynthOptions(frames=6, scale=0.5)
    a = synth_dataset("unscrewing", 2, 3, tmp_path / "a", opt, progress=False)
    b = synth_dataset("unscrewing", 2, 3, tmp_path / "b", opt, progress=False)
    c = synth_dataset("unscrewing", 1, 4, tmp_path / "c", opt, progress=False)
    for fa, fb in zip(a, b, strict=True):
        for name in ("ground_truth.csv", "ground_truth_body.csv", "recording.toml"):
            assert (fa / name).read_bytes() == (fb / name).read_bytes()
    assert (a[0] / "ground_truth.csv").read_bytes() != (c[0] / "ground_truth.csv").read_bytes()
    assert (a[0] / "ground_truth.csv").read_bytes() != (a[1] / "ground_truth.csv").read_bytes()
    # the half-size rig is written as such
    assert read_calibration(a[0] / "calibration.yml").left.size == (320, 240)


def test_a_persons_own_build_changes_the_body_and_nothing_else(tmp_path):
    plain = make_demo("pouring", 5, 2, SynthOptions(frames=6))
    own = make_demo("pouring", 5, 2, SynthOptions(frames=6, proportions_sd=0.05))
    assert plain.proportions == {} and set(own.proportions) == set(PROPORTION_KEYS)
    assert all(0.875 <= v <= 1.125 for v in own.proportions.values())
    assert (
        own.proportions != make_demo("pouring", 5, 3, SynthOptions(proportions_sd=0.05)).proportions
    )
    for key, f in own.proportions.items():
        assert own.body.lengths[key] == pytest.approx(f * plain.body.lengths[key])
    # every other draw is the same: the task's motion, the conditions, the look
    np.testing.assert_array_equal(own.trajectory.time, plain.trajectory.time)
    for arm in ARMS:
        np.testing.assert_array_equal(own.trajectory.position[arm], plain.trajectory.position[arm])
    assert own.conditions.height_m == plain.conditions.height_m
    assert own.appearance == plain.appearance
    # recorded only where the build differs from Winter's
    a = synth_dataset("pouring", 1, 5, tmp_path / "a", SynthOptions(frames=3), progress=False)
    b = synth_dataset(
        "pouring", 1, 5, tmp_path / "b", SynthOptions(frames=3, proportions_sd=0.05), progress=False
    )
    assert "proportions" not in tomllib.loads((a[0] / "recording.toml").read_text())
    meta = tomllib.loads((b[0] / "recording.toml").read_text())
    assert meta["proportions"] == pytest.approx(
        make_demo("pouring", 5, 1, SynthOptions(proportions_sd=0.05)).proportions
    )
    with pytest.raises(ValueError, match="proportions_sd"):
        make_demo("pouring", 5, 1, SynthOptions(proportions_sd=0.5))


def test_another_rig_moves_the_cameras_apart_and_turns_them_inward():
    from bimimic.calibration.rig import default_rig
    from bimimic.datasets.synth import recording_meta, reshaped_rig

    real = default_rig()
    assert reshaped_rig(real, None, 0.0) is real
    rig = reshaped_rig(real, 0.2, 3.0)
    R, T = rig.relative_pose
    assert np.linalg.norm(T) == pytest.approx(0.2)
    # 3 deg inward each: the right camera turned 6 deg against the left, about y
    assert np.degrees(np.arccos((np.trace(R) - 1) / 2)) == pytest.approx(6.0)
    mid = 0.5 * (rig.left.center + rig.right.center)
    np.testing.assert_allclose(mid, 0.5 * (real.left.center + real.right.center), atol=1e-12)
    np.testing.assert_array_equal(rig.left.K, real.left.K)
    # both optical axes turn toward each other: they meet in front of the rig
    za, zb = rig.left.R[2], rig.right.R[2]
    ca, cb = rig.left.center, rig.right.center
    s_, t_ = np.linalg.lstsq(np.column_stack([za, -zb]), cb - ca, rcond=None)[0]
    assert s_ > 0 and t_ > 0
    demo = make_demo("pouring", 2, 1, SynthOptions(frames=4, baseline_m=0.2, toe_in_deg=3.0))
    assert recording_meta(demo)["rig"] == {"baseline_m": 0.2, "toe_in_deg": 3.0}
    assert "rig" not in recording_meta(make_demo("pouring", 2, 1, SynthOptions(frames=4)))
    for bad in ({"baseline_m": 2.0}, {"toe_in_deg": 40.0}):
        with pytest.raises(ValueError):
            make_demo("pouring", 2, 1, SynthOptions(frames=4, **bad))


def test_a_skin_saturation_range_changes_the_skin_and_nothing_else():
    import cv2

    plain = make_demo("pouring", 7012, 2, SynthOptions(frames=3))
    warm = make_demo("pouring", 7012, 2, SynthOptions(frames=3, skin_saturation=[115, 150]))
    sat = int(cv2.cvtColor(np.uint8([[warm.appearance.skin]]), cv2.COLOR_BGR2HSV)[0, 0, 1])
    assert 115 <= sat <= 151 and sat > 128  # beyond IVT's range
    assert warm.appearance.shirt == plain.appearance.shirt
    assert warm.appearance.hair == plain.appearance.hair
    np.testing.assert_array_equal(warm.q, plain.q)
    with pytest.raises(ValueError, match="skin_saturation"):
        make_demo("pouring", 7012, 2, SynthOptions(frames=3, skin_saturation=(150, 115)))


def test_every_pouring_demonstration_keeps_the_precedence_in_its_joint_ground_truth():
    """Table 1 from the ground truth alone: the glass settles before the left forearm pronates."""
    for k in range(1, 5):
        demo = make_demo("pouring", 11, k, SynthOptions(objects=False), n_demos=4)
        twist = np.rad2deg(demo.q[:, demo.body.arm_columns("left")][:, 6])
        k_max = int(np.argmax(twist))
        tilt_start = np.flatnonzero(twist[:k_max] < twist[0] + 2.0)[-1]
        p = demo.poses.points["right_hand"]
        far = np.linalg.norm(p[: k_max + 1] - p[k_max], axis=1) > 0.01
        settled = np.flatnonzero(far)[-1] + 1
        assert settled < tilt_start


def test_hard_option_records_its_conditions():
    demos = [
        make_demo("pick-and-place", 2, k, SynthOptions(hard=True, frames=4)) for k in (1, 2, 3)
    ]
    for d in demos:
        c = d.conditions
        assert c.hard and c.skin_distractors >= 2 and 8.0 <= abs(c.yaw_deg) <= 20.0
        assert c.raised or c.close
    heights = [d.conditions.height_m for d in demos]
    assert np.ptp(heights) > 0.01


def test_cli_writes_n_recordings_and_rejects_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(
        [
            "synth",
            "pouring",
            "-n",
            "2",
            "--seed",
            "0",
            "-o",
            str(out),
            "--frames",
            "5",
            "--scale",
            "0.5",
            "--quiet",
            "--codec",
            "FFV1",
        ]
    )
    assert rc == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "pouring_01",
        "pouring_02",
    ]
    assert open_recording(out / "pouring_02").n_frames == 5
    with pytest.raises(SystemExit) as err:
        main(["synth", "juggling", "-n", "1", "-o", str(out)])
    assert err.value.code == 2
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["synth", "pouring", "-n", "1", "-o", str(blocker), "--quiet"]) == 2
    assert str(blocker) in capsys.readouterr().err
    assert main(["synth", "pouring", "-n", "1", "-o", str(out), "--shutter", "1.5"]) == 2
    assert main(["synth", "pouring", "-n", "1", "-o", str(out), "--proportions", "0.3"]) == 2
    assert main(["synth", "pouring", "-n", "1", "-o", str(out), "--toe-in", "30"]) == 2


def test_wide_angle_lenses_bring_the_person_closer_and_keep_every_joint_in_view():
    for k in (1, 2):
        demo = make_demo("unscrewing", 2, k, SynthOptions(lens="4mm", frames=30, hard=(k == 2)))
        assert demo.rig.left.K[0, 0] < 600  # the 4 mm calibration
        assert 1.1 < demo.conditions.distance_m < 1.8
        for cam in (demo.rig.left, demo.rig.right):
            for g in GROUPS:
                uv = project(cam, demo.world_point(g))
                assert (
                    (uv >= 0).all()
                    and (uv[:, 0] < cam.width).all()
                    and (uv[:, 1] < cam.height).all()
                )


def test_open_shutter_blurs_around_the_ground_truth_pose():
    from bimimic.datasets.scene import SceneBuilder as Builder

    demo = make_demo("pick-and-place", 1, 1, SynthOptions(frames=40, shutter=0.6, hard=False))
    builder = Builder(demo)
    i = int(np.argmax(np.linalg.norm(np.diff(demo.poses.points["left_hand"], axis=0), axis=1)))
    scenes = builder.exposure(i, 0.6)
    k = [limb.name for limb in demo.body.limbs].index("left_hand")
    starts = np.array([s.capsules[k].start for s in scenes])
    gt = demo.world_point("left_wrist")
    assert np.allclose(starts[1], gt[i])  # the middle of the exposure is the frame's pose
    assert np.allclose(starts[0], gt[i] + 0.3 * (gt[i - 1] - gt[i]))
    assert np.allclose(starts[2], gt[i] + 0.3 * (gt[i + 1] - gt[i]))
    assert len(builder.exposure(i, 0.0)) == 1
