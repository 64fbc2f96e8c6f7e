"""The body model's proportions, zero pose, joint signs, mirror symmetry and volumes (Sec. 3)."""

from __future__ import annotations

import numpy as np
import pytest

from bimimic.demonstration import ARM_JOINT_NAMES
from bimimic.tracking.body.fk import forward_kinematics
from bimimic.tracking.body.model import MIRROR, build_body_model, to_urdf

BODY = build_body_model(1.75)


def _pose(arm: str, **angles_deg: float) -> np.ndarray:
    q = np.zeros(18)
    for name, value in angles_deg.items():
        q[BODY.arm_columns(arm).start + ARM_JOINT_NAMES.index(name)] = np.radians(value)
    return q


def _fk(q: np.ndarray):
    return forward_kinematics(BODY, q)


@pytest.mark.parametrize("height", [1.50, 1.75, 1.95])
def test_segment_lengths_follow_winter(height: float) -> None:
    body = build_body_model(height)
    p = forward_kinematics(body, np.zeros(18)).points
    for arm, side in (("left", 1.0), ("right", -1.0)):
        np.testing.assert_allclose(p[f"{arm}_shoulder"][0], [0.0, side * 0.1295 * height, 0.0])
        np.testing.assert_allclose(
            np.linalg.norm(p[f"{arm}_elbow"] - p[f"{arm}_shoulder"]), 0.186 * height
        )
        np.testing.assert_allclose(
            np.linalg.norm(p[f"{arm}_wrist"] - p[f"{arm}_elbow"]), 0.146 * height
        )
        np.testing.assert_allclose(
            np.linalg.norm(p[f"{arm}_hand"] - p[f"{arm}_wrist"]), 0.4 * 0.108 * height
        )
    # head top (centre + radius) stays below the body height above the shoulders
    assert p["head"][0, 2] + body.lengths["head_radius"] <= (1 - 0.818) * height + 1e-12


def test_proportions_scale_their_segments_only() -> None:
    winter = build_body_model(1.7)
    own = build_body_model(1.7, {"forearm": 0.95, "shoulder_width": 1.04})
    assert own.lengths["forearm"] == pytest.approx(0.95 * winter.lengths["forearm"])
    assert own.lengths["upper_arm"] == winter.lengths["upper_arm"]
    p, w = (forward_kinematics(b, np.zeros(18)).points for b in (own, winter))
    np.testing.assert_allclose(
        np.linalg.norm(p["left_wrist"] - p["left_elbow"]), 0.95 * 0.146 * 1.7
    )
    np.testing.assert_allclose(
        np.linalg.norm(p["left_shoulder"] - p["right_shoulder"]), 1.04 * 0.259 * 1.7
    )
    np.testing.assert_allclose(p["head"], w["head"])
    with pytest.raises(ValueError, match="unknown body proportions"):
        build_body_model(1.7, {"shin": 1.1})
    with pytest.raises(ValueError, match=r"\[0.5, 1.5\]"):
        build_body_model(1.7, {"forearm": 2.0})


def test_bad_height_is_rejected() -> None:
    with pytest.raises(ValueError):
        build_body_model(0.2)
    with pytest.raises(ValueError):
        build_body_model(float("nan"))


def test_zero_pose_arms_hang_palms_face_the_thighs() -> None:
    poses = _fk(np.zeros(18))
    for arm, medial in (("left", -1.0), ("right", 1.0)):
        down = poses.points[f"{arm}_wrist"][0] - poses.points[f"{arm}_shoulder"][0]
        np.testing.assert_allclose(down / np.linalg.norm(down), [0, 0, -1], atol=1e-12)
        R = poses.rotations[f"{arm}_hand"][0]
        np.testing.assert_allclose(R[:, 0], [0, medial, 0], atol=1e-12)  # palm normal -> thigh
        np.testing.assert_allclose(R[:, 2], [0, 0, -1], atol=1e-12)  # fingers down
    assert np.all((BODY.joint_limits[:, 0] <= 0) & (BODY.joint_limits[:, 1] >= 0))


@pytest.mark.parametrize("arm,lateral", [("left", 1.0), ("right", -1.0)])
def test_joint_signs(arm: str, lateral: float) -> None:
    """Each positive angle moves the limb the documented anatomical way."""
    z = _fk(np.zeros(18)).points
    p = _fk(_pose(arm, sc_elevation=20)).points
    assert p[f"{arm}_shoulder"][0, 2] > 0.01
    p = _fk(_pose(arm, sc_protraction=20)).points
    assert p[f"{arm}_shoulder"][0, 0] > 0.01
    p = _fk(_pose(arm, shoulder_flexion=90)).points
    np.testing.assert_allclose(
        p[f"{arm}_elbow"][0] - z[f"{arm}_shoulder"][0], [BODY.upper_arm, 0, 0], atol=1e-12
    )
    p = _fk(_pose(arm, shoulder_abduction=90)).points
    np.testing.assert_allclose(
        p[f"{arm}_elbow"][0] - z[f"{arm}_shoulder"][0], [0, lateral * BODY.upper_arm, 0], atol=1e-12
    )
    p = _fk(_pose(arm, elbow_flexion=90)).points
    np.testing.assert_allclose(
        p[f"{arm}_wrist"][0] - p[f"{arm}_elbow"][0], [BODY.forearm, 0, 0], atol=1e-12
    )
    # internal rotation with the elbow flexed swings the forearm toward the belly
    p = _fk(_pose(arm, elbow_flexion=90, shoulder_rotation=60)).points
    assert -lateral * (p[f"{arm}_wrist"][0, 1] - p[f"{arm}_elbow"][0, 1]) > 0.1
    # pronation turns the palm backward
    R = _fk(_pose(arm, forearm_twist=90)).rotations[f"{arm}_hand"][0]
    np.testing.assert_allclose(R[:, 0], [-1, 0, 0], atol=1e-12)
    # wrist flexion bends the fingers toward the palm side, radial deviation toward the thumb
    R = _fk(_pose(arm, wrist_flexion=60)).rotations[f"{arm}_hand"][0]
    assert -lateral * R[1, 2] > 0.8
    R = _fk(_pose(arm, wrist_deviation=20)).rotations[f"{arm}_hand"][0]
    assert R[0, 2] > 0.3


def test_equal_angles_mirror_the_arms() -> None:
    rng = np.random.default_rng(7)
    q = BODY.random_configurations(100, rng)
    q[:, 0:9] = q[:, 9:18]
    poses = forward_kinematics(BODY, q)
    for key in ("sc", "shoulder", "elbow", "wrist", "hand", "hand_end"):
        np.testing.assert_allclose(
            poses.points[f"left_{key}"], poses.points[f"right_{key}"] @ MIRROR, atol=1e-12
        )
    for key in ("upperarm", "forearm", "hand"):
        np.testing.assert_allclose(
            poses.rotations[f"left_{key}"],
            MIRROR @ poses.rotations[f"right_{key}"] @ MIRROR,
            atol=1e-12,
        )


def test_joint_limits_are_aaos_ranges() -> None:
    lim = np.degrees(BODY.arm_limits("right"))
    named = dict(zip(ARM_JOINT_NAMES, lim, strict=True))
    np.testing.assert_allclose(named["shoulder_flexion"], [-60, 180])
    np.testing.assert_allclose(named["elbow_flexion"], [0, 150])
    np.testing.assert_allclose(named["forearm_twist"], [-80, 80])
    np.testing.assert_allclose(named["wrist_flexion"], [-70, 80])
    np.testing.assert_allclose(named["wrist_deviation"], [-30, 20])
    assert BODY.joint_limits.shape == (18, 2)
    assert (
        BODY.joint_names[0] == "left_sc_elevation"
        and BODY.joint_names[17] == "right_wrist_deviation"
    )


def test_limbs_reference_fk_points_and_do_not_overlap_at_rest() -> None:
    poses = _fk(np.zeros(18))
    names = {limb.name for limb in BODY.limbs}
    assert {"torso", "neck", "head", "left_upperarm", "right_forearm", "right_hand"} <= names
    for limb in BODY.limbs:
        assert limb.start in poses.points and limb.end in poses.points
        assert 0.005 < limb.r_start < 0.2 and 0.005 < limb.r_end < 0.2
    limbs = {limb.name: limb for limb in BODY.limbs}
    torso, upper = limbs["torso"], limbs["right_upperarm"]
    # the hanging upper arm clears the torso: lateral gap between the two surfaces
    gap = BODY.lengths["shoulder_half_width"] - torso.r_start - upper.r_start
    assert gap > 0.0
    # the hand volume ends at the fingertips (hand length beyond the wrist)
    tip = poses.points["right_hand_end"][0, 2] - limbs["right_hand"].r_end
    np.testing.assert_allclose(poses.points["right_wrist"][0, 2] - tip, BODY.lengths["hand"])


def test_urdf_has_visual_primitives() -> None:
    urdf = to_urdf(BODY)
    # one cylinder per capsule limb, two caps each, one sphere for the head
    n_capsules = sum(limb.start != limb.end for limb in BODY.limbs)
    assert urdf.count("<cylinder") == n_capsules == 8
    assert urdf.count("<sphere") == 2 * n_capsules + 1
    assert urdf.count('type="revolute"') == 18


def test_body_command_writes_a_loadable_urdf(tmp_path, capsys) -> None:
    import pinocchio as pin

    from bimimic.cli import main

    path = tmp_path / "sub" / "body.urdf"
    assert main(["body", "--urdf", str(path), "--height", "1.6"]) == 0
    out = capsys.readouterr().out
    assert "18 DOF" in out and "elbow_flexion" in out
    model = pin.buildModelFromXML(path.read_text())
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    np.testing.assert_allclose(
        data.oMf[model.getFrameId("right_shoulder_flexion_link")].translation,
        [0.0, -0.1295 * 1.6, 0.0],
        atol=1e-12,
    )
    assert main(["body", "--height", "7"]) == 2


def test_urdf_loads_in_rerun_with_every_limb(tmp_path) -> None:
    rr = pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    urdf = tmp_path / "body.urdf"
    urdf.write_text(to_urdf(BODY))
    rec = rr.RecordingStream("bimimic_body_test")
    rec.save(tmp_path / "body.rrd")
    rec.log_file_from_path(urdf)
    rec.flush()
    rec.disconnect()
    paths = {str(chunk.entity_path) for chunk in RrdReader(tmp_path / "body.rrd").stream()}
    visuals = {p.rsplit("/", 1)[-1] for p in paths if "/visual_geometries/" in p}
    for limb in BODY.limbs:
        assert f"{limb.name}_start" in visuals, limb.name
        if limb.start != limb.end:
            assert {limb.name, f"{limb.name}_end"} <= visuals, limb.name
