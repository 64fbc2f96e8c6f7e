"""Synthetic stereo demonstrations of the paper's three tasks (Sec. 5) with ground truth.

The chain per demonstration: a task script (:mod:`bimimic.datasets.tasks`) gives
hand poses in the body frame -> inverse kinematics gives all 18 joints
(theta1 = theta2 = 0, Sec. 3) -> forward kinematics gives the ground-truth
joint positions -> the person is placed in front of the real ARMAR-III rig ->
:mod:`bimimic.datasets.render` draws the body's limb volumes and the task's
objects into both cameras over the real background -> a recording folder.

Frames (docs/SYNTH.md): the person's pose is set in the LEFT camera frame, body
x = -z_cam, y = +x_cam, z = -y_cam when facing the camera, then turned by the
body yaw about the body's z axis; the written calibration keeps the rig's
world frame (IVT's calibration pattern), and ``ground_truth.csv`` is in it.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from bimimic.calibration.rig import StereoRig, armar_wide_rig, default_rig, project
from bimimic.datasets.render import ImageEffects, StereoRenderer
from bimimic.datasets.scene import (
    Appearance,
    SceneBuilder,
    load_backgrounds,
    paste_skin_distractors,
    paste_table,
)
from bimimic.datasets.tasks import (
    ARMS,
    NOMINAL_HEIGHT_M,
    TABLE_Z,
    TASKS,
    ObjectTrack,
    TaskTrajectory,
    object_tracks,
    task_trajectory,
)
from bimimic.demonstration import ARM_JOINT_NAMES
from bimimic.tracking.body.fk import BodyPoses, forward_kinematics, forward_kinematics_arm
from bimimic.tracking.body.model import BodyModel, build_body_model

#: a person facing the left camera: columns = body x, y, z in camera coordinates
FACING_CAMERA = np.column_stack([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])

#: ground-truth point groups of ground_truth.csv -> BodyPoses keys
GT_GROUPS: dict[str, str] = {
    **{f"{arm}_{j}": f"{arm}_{j}" for arm in ARMS for j in ("shoulder", "elbow", "wrist")},
    "left_hand": "left_hand",
    "right_hand": "right_hand",
    "head": "head",
}


@dataclass
class SynthOptions:
    """What ``bimimic synth`` varies; ``hard=None`` mixes hard demonstrations by seed."""

    fps: float = 30.0
    codec: str = "MJPG"
    hard: bool | None = None
    outlier: bool = False  # make the last demonstration an outlier
    objects: bool = True
    frames: int | None = None  # time-scale the whole task to this many frames
    duration_s: float | None = None  # ... or to this duration
    scale: float = 1.0  # image scale (0.5: a 320x240 rig)
    noise_sigma: float = 3.0
    variation: float = 1.0
    p_hard: float = 0.35  # share of hard demonstrations when hard is None
    lens: str = "6mm"  # the ARMAR-III head's "6mm" (default) or wide-angle "4mm" lenses
    shutter: float = 0.0  # exposure time / frame interval; > 0 renders motion blur
    #: std of a person's own build: factors 1 +- this on Winter's upper arm,
    #: forearm, hand and shoulder width (clipped at 2.5 std), which the
    #: tracker, given only the height, does not know (0: Winter's person)
    proportions_sd: float = 0.0
    #: another stereo rig from the real one: the cameras this far apart (m; None:
    #: the real rig's 0.11 m), each turned inward by ``toe_in_deg`` about its y axis
    #: (converging; < 0 turns them outward)
    baseline_m: float | None = None
    toe_in_deg: float = 0.0
    #: the range of the people's skin saturation (OpenCV's 0-255); the default lies
    #: well inside IVT's 20-128, (115, 150) is skin under warm light or darker skin
    skin_saturation: tuple[float, float] = (50.0, 105.0)

    def __post_init__(self) -> None:
        """The variations' ranges, checked once here for every caller (CLI, benchmark, tests)."""
        if not 0.0 <= self.proportions_sd <= 0.2:
            raise ValueError(f"proportions_sd must lie in [0, 0.2], got {self.proportions_sd}")
        if self.baseline_m is not None and not 0.02 <= self.baseline_m <= 1.0:
            raise ValueError(f"baseline_m must lie in [0.02, 1.0], got {self.baseline_m}")
        if not -15.0 <= self.toe_in_deg <= 15.0:
            raise ValueError(f"toe_in_deg must lie in [-15, 15], got {self.toe_in_deg}")
        lo, hi = (float(v) for v in self.skin_saturation)
        if not 0.0 <= lo <= hi <= 255.0:
            raise ValueError(
                f"skin_saturation must be 0 <= low <= high <= 255, got {self.skin_saturation!r}"
            )
        self.skin_saturation = (lo, hi)


@dataclass
class Conditions:
    """The per-demonstration draws recorded in recording.toml."""

    hard: bool
    outlier: bool
    height_m: float
    yaw_deg: float
    raised: bool  # hands above the shoulders
    close: bool  # hands in front of the torso
    skin_distractors: int
    distance_m: float = 0.0


@dataclass
class SynthDemo:
    """One synthetic demonstration before rendering: motion, body, placement, look."""

    task: str
    demo: int
    seed: int
    trajectory: TaskTrajectory
    body: BodyModel
    q: np.ndarray  # (T, 18)
    poses: BodyPoses  # body frame
    ik_error_m: dict[str, np.ndarray]
    objects: list[ObjectTrack]
    body_to_camera: tuple[np.ndarray, np.ndarray]  # left camera <- body
    body_to_world: tuple[np.ndarray, np.ndarray]
    rig: StereoRig
    conditions: Conditions
    appearance: Appearance
    options: SynthOptions = field(default_factory=SynthOptions)
    proportions: dict[str, float] = field(default_factory=dict)  # build_body_model's

    @property
    def time(self) -> np.ndarray:
        return self.trajectory.time

    @property
    def n_frames(self) -> int:
        return len(self.trajectory.time)

    def world(self, points: np.ndarray) -> np.ndarray:
        """Body-frame points (..., 3) in the world frame of the rig."""
        R, t = self.body_to_world
        return points @ R.T + t

    def world_point(self, name: str) -> np.ndarray:
        """(T, 3) world positions of a BodyPoses point (e.g. "left_hand", "head")."""
        return self.world(self.poses.points[name])


# ----------------------------------------------------------------------- IK


def solve_joints(body: BodyModel, traj: TaskTrajectory) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """All 18 joints (T, 18) for a task trajectory; theta1 = theta2 = 0 (Sec. 3).

    The natural closed-form IK (Soechting-Flanders elbow) places the TCP with the
    hand continuing the forearm; the script's hand-on-forearm angles are then
    added to theta7..theta9 (clipped to the limits).  Returns q and, per arm, the
    distance (m) of the reached TCP from the script's target.
    """
    from bimimic.tracking.body.ik import arm_ik

    q = np.zeros((len(traj.time), 18))
    errors = {}
    for arm in ARMS:
        lim = body.arm_limits(arm)
        goal = traj.position[arm]
        target = goal.copy()
        for _ in range(4):
            # a bent wrist moves the TCP off the forearm's axis: aim off by the miss
            q9 = arm_ik(body, arm, target, None, target="tcp").q9.copy()
            q9[:, 6:9] = np.clip(q9[:, 6:9] + traj.wrist[arm], lim[6:9, 0], lim[6:9, 1])
            tcp = forward_kinematics_arm(body, arm, q9).points[f"{arm}_hand"]
            target = target + (goal - tcp)
        q[:, body.arm_columns(arm)] = q9
        errors[arm] = np.linalg.norm(tcp - goal, axis=1)
    return q, errors


# ----------------------------------------------------------------------- placement


def sample_conditions(rng: np.random.Generator, hard: bool, outlier: bool = False) -> Conditions:
    """Body height, yaw and the hard conditions of one demonstration."""
    if hard:
        height = float(rng.uniform(1.55, 1.95))
        yaw = float(rng.choice([-1.0, 1.0]) * rng.uniform(8.0, 20.0))
        raised = bool(rng.random() < 0.5)
        close = bool(not raised or rng.random() < 0.4)
        distractors = int(rng.integers(2, 5))
    else:
        height = float(rng.uniform(1.65, 1.85))
        yaw = float(rng.uniform(-6.0, 6.0))
        raised = close = False
        distractors = 0
    return Conditions(hard, outlier, height, yaw, raised, close, distractors)


def body_rotation_in_camera(yaw_deg: float) -> np.ndarray:
    """Left camera <- body rotation of a person facing the camera, turned by ``yaw_deg``."""
    return FACING_CAMERA @ Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()


def _extent_points(body: BodyModel, poses: BodyPoses, stride: int = 2) -> np.ndarray:
    """Body-frame points that must stay in view: every joint plus the limb surfaces' extremes."""
    pts = []
    for limb in body.limbs:
        for key, r in ((limb.start, limb.r_start), (limb.end, limb.r_end)):
            if limb.name == "torso" and key == limb.end:
                continue  # the hips may leave the image, the joints may not
            p = poses.points[key][::stride]
            for axis in range(3):
                for sign in (-1.0, 1.0):
                    off = np.zeros(3)
                    off[axis] = sign * r
                    pts.append(p + off)
    return np.concatenate(pts)


def place_person(
    rig: StereoRig,
    points_body: np.ndarray,
    yaw_deg: float,
    rng: np.random.Generator,
    margin_px: float = 12.0,
    extra_distance_m: tuple[float, float] = (0.0, 0.3),
) -> tuple[np.ndarray, np.ndarray]:
    """Left camera <- body pose (R, t) with every point in both images.

    The distance is the smallest that fits all points (with ``margin_px``),
    plus a random extra; the person is centred between the cameras and
    shifted randomly within the slack.
    """
    R = body_rotation_in_camera(yaw_deg)
    Q = points_body @ R.T
    cam_l = rig.left
    # both cameras in the left frame: left at 0, right at R_l c_r + t_l
    c_right = cam_l.R @ rig.right.center + cam_l.t
    x_mid = 0.5 * c_right[0]
    inv_l = (cam_l.R.T, -cam_l.R.T @ cam_l.t)

    def fits(t: np.ndarray) -> bool:
        Xw = (Q + t) @ inv_l[0].T + inv_l[1]
        for cam in (rig.left, rig.right):
            uv = project(cam, Xw)
            w, h = cam.size
            if not (
                np.isfinite(uv).all()
                and (uv[:, 0] >= margin_px).all()
                and (uv[:, 0] <= w - 1 - margin_px).all()
                and (uv[:, 1] >= margin_px).all()
                and (uv[:, 1] <= h - 1 - margin_px).all()
            ):
                return False
        return True

    K = cam_l.K
    w, h = cam_l.size

    def centred(d: float) -> np.ndarray:
        z = Q[:, 2] + d
        # centre the normalized extents on the image centre
        xn = Q[:, 0] / z
        yn = Q[:, 1] / z
        cx_n = ((w - 1) / 2 - K[0, 2]) / K[0, 0]
        cy_n = ((h - 1) / 2 - K[1, 2]) / K[1, 1]
        tx = (cx_n - 0.5 * (xn.max() + xn.min())) * d + x_mid
        ty = (cy_n - 0.5 * (yn.max() + yn.min())) * d
        return np.array([tx, ty, d])

    d_fit = None
    for d in np.arange(0.8, 6.0, 0.02):
        if fits(centred(d)):
            d_fit = float(d)
            break
    if d_fit is None:
        raise RuntimeError("the person does not fit into the images at any distance")
    d = d_fit + float(rng.uniform(*extra_distance_m))
    t = centred(d)
    for _ in range(10):
        trial = t + np.array([rng.normal(0, 0.04), rng.normal(0, 0.03), 0.0])
        if fits(trial):
            return R, trial
    return R, t


# ----------------------------------------------------------------------- demo


LENSES: dict[str, str] = {"6mm": "scene", "4mm": "distorted"}  # lens -> real background


def lens_rig(lens: str) -> StereoRig:
    """The real ARMAR-III rig with the 6 mm (default) or the 4 mm wide-angle lenses."""
    if lens not in LENSES:
        raise ValueError(f"unknown lens {lens!r}; expected one of {tuple(LENSES)}")
    return default_rig() if lens == "6mm" else armar_wide_rig()


#: the segments whose length ``SynthOptions.proportions_sd`` varies
PROPORTION_KEYS: tuple[str, ...] = ("upper_arm", "forearm", "hand", "shoulder_width")


def draw_proportions(seed: int, task: str, demo: int, sd: float) -> dict[str, float]:
    """A person's own build: factors on :data:`PROPORTION_KEYS` ({} for ``sd`` 0).

    Drawn from a stream of their own, so that every other draw of the
    demonstration is the same with and without them.
    """
    if sd == 0.0:
        return {}
    rng = np.random.default_rng(
        np.random.SeedSequence([int(seed), TASKS.index(task), int(demo), 1])
    )
    z = np.clip(rng.standard_normal(len(PROPORTION_KEYS)), -2.5, 2.5)
    return {k: round(float(1.0 + sd * v), 4) for k, v in zip(PROPORTION_KEYS, z, strict=True)}


def reshaped_rig(rig: StereoRig, baseline_m: float | None, toe_in_deg: float) -> StereoRig:
    """The rig with its cameras moved apart along the left's x axis and turned inward.

    The cameras keep their intrinsics; the midpoint of the centres stays.  A
    converging rig sees far things with a large disparity and tilts the
    epipolar lines away from the image centre.
    """
    if baseline_m is None and toe_in_deg == 0.0:
        return rig
    from dataclasses import replace

    cl, cr = rig.left.center, rig.right.center
    x_axis = rig.left.R.T @ np.array([1.0, 0.0, 0.0])  # the left camera's x, world frame
    b = float(np.linalg.norm(cr - cl)) if baseline_m is None else float(baseline_m)
    mid = 0.5 * (cl + cr)

    def camera(cam, centre: np.ndarray, turn_deg: float):
        # x_cam = Ry(-a) x_cam_left: the optical axis turned by a toward the camera's +x
        R = Rotation.from_euler("y", -turn_deg, degrees=True).as_matrix() @ rig.left.R
        return replace(cam, R=R, t=-R @ centre)

    return replace(
        rig,
        left=camera(rig.left, mid - 0.5 * b * x_axis, toe_in_deg),  # toward the right camera
        right=camera(rig.right, mid + 0.5 * b * x_axis, -toe_in_deg),
    )


def demo_rng(seed: int, task: str, demo: int) -> np.random.Generator:
    """The generator of demonstration ``demo`` (1-based) of ``task`` under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), TASKS.index(task), int(demo)]))


def make_demo(
    task: str,
    seed: int,
    demo: int,
    options: SynthOptions | None = None,
    rig: StereoRig | None = None,
    n_demos: int = 1,
) -> SynthDemo:
    """Sample demonstration ``demo`` of ``task``: motion, IK, FK, placement, look."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {TASKS}")
    opt = options or SynthOptions()
    rng = demo_rng(seed, task, demo)
    rig = rig if rig is not None else lens_rig(opt.lens)
    rig = reshaped_rig(rig, opt.baseline_m, opt.toe_in_deg)
    if opt.scale != 1.0:
        rig = rig.scaled(opt.scale)
    hard = bool(rng.random() < opt.p_hard) if opt.hard is None else bool(opt.hard)
    outlier = bool(opt.outlier and demo == n_demos)
    cond = sample_conditions(rng, hard, outlier)
    duration = opt.duration_s
    if opt.frames is not None:
        duration = (int(opt.frames) - 1) / opt.fps
    traj = task_trajectory(
        task,
        rng,
        opt.fps,
        height_m=cond.height_m,
        variation=opt.variation,
        outlier=outlier,
        raised=cond.raised,
        close=cond.close,
        duration_s=duration,
    )
    proportions = draw_proportions(seed, task, demo, opt.proportions_sd)
    body = build_body_model(cond.height_m, proportions)
    q, err = solve_joints(body, traj)
    poses = forward_kinematics(body, q)
    # objects follow the hands the body really reaches (the FK), not the targets
    hand_p = {arm: poses.points[f"{arm}_hand"] for arm in ARMS}
    hand_r = {arm: poses.rotations[f"{arm}_hand"] for arm in ARMS}
    objects = object_tracks(traj, hand_p, hand_r) if opt.objects else []
    R_cb, t_cb = place_person(rig, _extent_points(body, poses), cond.yaw_deg, rng)
    cond.distance_m = round(float(t_cb[2]), 4)
    Rl, tl = rig.left.R, rig.left.t
    body_to_world = (Rl.T @ R_cb, Rl.T @ (t_cb - tl))
    return SynthDemo(
        task=task,
        demo=demo,
        seed=seed,
        trajectory=traj,
        body=body,
        q=q,
        poses=poses,
        ik_error_m=err,
        objects=objects,
        body_to_camera=(R_cb, t_cb),
        body_to_world=body_to_world,
        rig=rig,
        conditions=cond,
        appearance=Appearance.sample(rng, opt.skin_saturation),
        options=opt,
        proportions=proportions,
    )


# ----------------------------------------------------------------------- rendering


def make_renderer(demo: SynthDemo, rng: np.random.Generator | None = None) -> StereoRenderer:
    """The renderer of one demonstration: its background (with distractors) and noise."""
    rng = rng if rng is not None else demo_rng(demo.seed + 7919, demo.task, demo.demo)
    bgs = _scaled(load_backgrounds(LENSES[demo.options.lens]), demo.rig)
    info: list[dict[str, object]] = []
    if demo.conditions.skin_distractors:
        d = demo.conditions.distance_m
        bgs, info = paste_skin_distractors(
            bgs,
            demo.rig,
            rng,
            demo.conditions.skin_distractors,
            (d + 0.6, d + 1.6),
        )
    demo.trajectory.variation["distractors"] = info
    if demo.options.objects:
        top = TABLE_Z * demo.conditions.height_m / NOMINAL_HEIGHT_M
        bgs = paste_table(bgs, demo.rig, demo.body_to_world, top, rng)
    exposure = float(rng.uniform(0.9, 1.08))
    demo.trajectory.variation["exposure"] = exposure
    effects = ImageEffects(noise_sigma=demo.options.noise_sigma, exposure=exposure)
    return StereoRenderer(demo.rig, bgs, rng, effects, demo.options.fps)


def _scaled(bgs: tuple[np.ndarray, np.ndarray], rig: StereoRig) -> tuple[np.ndarray, np.ndarray]:
    import cv2

    return tuple(  # type: ignore[return-value]
        bg
        if (bg.shape[1], bg.shape[0]) == cam.size
        else cv2.resize(bg, cam.size, interpolation=cv2.INTER_AREA)
        for bg, cam in zip(bgs, (rig.left, rig.right), strict=True)
    )


def render_frames(
    demo: SynthDemo, renderer: StereoRenderer | None = None
) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """(frame index, left BGR, right BGR) for every frame of the demonstration.

    The renderer (background, distractors, table, noise tables) is built on the
    call, not on the first frame, so :func:`recording_meta` called right after
    already records the distractors; ``renderer``: one from :func:`make_renderer`,
    e.g. with more pasted into its backgrounds.
    """
    renderer = renderer if renderer is not None else make_renderer(demo)
    builder = SceneBuilder(demo)

    def frames() -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        for i in range(demo.n_frames):
            left, right = renderer.render(builder.exposure(i, demo.options.shutter), i)
            yield i, left, right

    return frames()


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = Rotation.from_matrix(R).as_quat()  # x, y, z, w
    q = np.column_stack([q[:, 3], q[:, :3]])
    # one hemisphere along time, so the quaternion stream stays continuous
    for i in range(1, len(q)):
        if np.dot(q[i], q[i - 1]) < 0:
            q[i] = -q[i]
    return q


def write_ground_truth(demo: SynthDemo, joint_csv: Path, body_csv: Path) -> None:
    """ground_truth.csv (joint positions, world frame) and ground_truth_body.csv (hand poses)."""
    from bimimic.motion_csv import JointPositions, write_hand_pose_csv, write_joint_position_csv

    points = {group: demo.world_point(key) for group, key in GT_GROUPS.items()}
    write_joint_position_csv(joint_csv, JointPositions(demo.time, points, frame="world"))
    position = {arm: demo.poses.points[f"{arm}_hand"] for arm in ARMS}
    quaternion = {arm: _quat_wxyz(demo.poses.rotations[f"{arm}_hand"]) for arm in ARMS}
    joints = {arm: demo.q[:, demo.body.arm_columns(arm)] for arm in ARMS}
    write_hand_pose_csv(body_csv, demo.time, position, quaternion, joints, ARM_JOINT_NAMES)


def recording_meta(demo: SynthDemo) -> dict[str, object]:
    """recording.toml: the INTERFACES keys plus the synthetic draws and the body pose."""
    c = demo.conditions
    R_cb, t_cb = demo.body_to_camera
    R_bw, t_bw = demo.body_to_world
    var = demo.trajectory.variation
    return {
        "body_height_m": float(c.height_m),  # exact: the tracker builds its model from it
        "task": demo.task,
        "demo": int(demo.demo),
        "seed": int(demo.seed),
        "synthetic": True,
        "hard": bool(c.hard),
        "outlier": bool(c.outlier),
        "objects": bool(demo.options.objects),
        "lens": demo.options.lens,
        "shutter": float(demo.options.shutter),
        "ik_error_max_m": float(max(e.max() for e in demo.ik_error_m.values())),
        "duration_s": round(demo.trajectory.duration, 4),
        "conditions": {
            k: v for k, v in asdict(c).items() if k not in ("hard", "outlier", "height_m")
        },
        "variation": {
            "pace": float(var.get("pace", 1.0)),
            "hesitation": "hesitation" in var,
            "extra_movement": "extra_movement" in var,
            "skin_distractors": len(var.get("distractors", [])),
            "exposure": round(float(var.get("exposure", 1.0)), 4),
        },
        "events": {
            k.replace("/", "."): round(float(v), 4) for k, v in demo.trajectory.events.items()
        },
        "pose": {
            # x_cam_left = R_body_to_left_camera @ x_body + t ; likewise for the world frame
            "body_to_left_camera_R": [float(v) for v in R_cb.ravel()],
            "body_to_left_camera_t": [float(v) for v in t_cb],
            "body_to_world_R": [float(v) for v in R_bw.ravel()],
            "body_to_world_t": [float(v) for v in t_bw],
        },
        "appearance": {
            "skin_bgr": list(demo.appearance.skin),
            "shirt_bgr": list(demo.appearance.shirt),
            "hair_bgr": list(demo.appearance.hair),
            "sleeves_bgr": list(demo.appearance.arms),
        },
        # only where the person's build differs from Winter's, which the tracker assumes
        **({"proportions": dict(demo.proportions)} if demo.proportions else {}),
        **(
            {"rig": {"baseline_m": o.baseline_m, "toe_in_deg": o.toe_in_deg}}
            if (o := demo.options).baseline_m is not None or o.toe_in_deg != 0.0
            else {}
        ),
    }


def write_recording(demo: SynthDemo, folder: str | Path, progress: bool = False) -> Path:
    """Render ``demo`` and write its recording folder (videos, calibration, meta, ground truth)."""
    from tqdm import tqdm

    from bimimic.capture.writer import RecordingWriter

    folder = Path(folder)
    renderer = make_renderer(demo)  # first: it records the distractors it pastes
    builder = SceneBuilder(demo)
    meta = recording_meta(demo)
    with RecordingWriter(folder, demo.rig, demo.options.fps, demo.options.codec, meta) as writer:
        for i in tqdm(
            range(demo.n_frames), desc=folder.name, unit="frame", disable=not progress, leave=False
        ):
            writer.write(*renderer.render(builder.exposure(i, demo.options.shutter), i))
        write_ground_truth(
            demo, writer.path("ground_truth.csv"), writer.path("ground_truth_body.csv")
        )
    return folder


def synth_dataset(
    task: str,
    n: int,
    seed: int,
    out_dir: str | Path,
    options: SynthOptions | None = None,
    progress: bool = True,
) -> list[Path]:
    """Write ``n`` recordings ``out_dir/<task>_01 ...`` of ``task``."""
    from tqdm import tqdm

    opt = options or SynthOptions()
    out_dir = Path(out_dir)
    folders = []
    rig = lens_rig(opt.lens)
    for k in tqdm(range(1, n + 1), desc=f"synth {task}", unit="demo", disable=not progress):
        demo = make_demo(task, seed, k, opt, rig, n_demos=n)
        folders.append(write_recording(demo, out_dir / f"{task}_{k:02d}", progress=progress))
    return folders
