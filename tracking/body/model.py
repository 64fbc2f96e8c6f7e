"""The 18-DOF human upper-body model (Sec. 3, Fig. 4): segments, joints, limits, volumes.

Every frame, sign and source is documented in ``docs/BODY_MODEL.md``.  In short:

* Body frame: origin midway between the glenohumeral (GH) centres, x forward,
  y to the person's left, z up.  Metres and radians.
* Zero pose: arms hanging along -z, palms facing the thighs (thumbs forward),
  clavicles horizontal along +-y.  All segment frames then equal the body frame.
* Each arm is a chain of nine revolute joints theta1..theta9
  (:data:`bimimic.demonstration.ARM_JOINT_NAMES`).  The right arm's axes are
  given in :data:`RIGHT_AXES`; the left arm is its mirror image in the sagittal
  (x-z) plane, so equal angles give mirrored postures.
* Segment lengths are fractions of the body height (Winter 2009, Fig. 4.1),
  joint limits are AAOS ranges (Greene & Heckman 1994).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from bimimic.demonstration import ARM_JOINT_NAMES, ARMS

#: Mirror in the sagittal plane (y -> -y): left-arm quantities are M @ right-arm ones.
MIRROR: np.ndarray = np.diag([1.0, -1.0, 1.0])

#: Right-arm joint axes in the local (zero-pose = body) frame, theta1..theta9.
#: Positive: elevation, protraction, flexion, abduction, internal rotation,
#: elbow flexion, pronation, wrist flexion (palmar), radial deviation.
RIGHT_AXES: np.ndarray = np.array(
    [
        [-1.0, 0.0, 0.0],  # theta1 SC elevation: lateral end of the clavicle moves up
        [0.0, 0.0, 1.0],  # theta2 SC protraction: lateral end moves forward
        [0.0, -1.0, 0.0],  # theta3 GH flexion: arm swings forward
        [-1.0, 0.0, 0.0],  # theta4 GH abduction: arm swings out to the side
        [0.0, 0.0, 1.0],  # theta5 humeral internal rotation (about the upper arm)
        [0.0, -1.0, 0.0],  # theta6 elbow flexion: forearm swings forward
        [0.0, 0.0, 1.0],  # theta7 forearm pronation (about the forearm)
        [1.0, 0.0, 0.0],  # theta8 wrist flexion: hand bends toward the palm
        [0.0, -1.0, 0.0],  # theta9 radial deviation: hand bends toward the thumb
    ]
)

#: Joint limits, degrees, theta1..theta9 (same for both arms thanks to the mirror).
#: theta3..theta9: AAOS ranges (Greene & Heckman 1994); theta1, theta2: clavicle
#: elevation/depression and protraction/retraction (Norkin & White 2016).
LIMITS_DEG: np.ndarray = np.array(
    [
        [-10.0, 45.0],  # SC depression / elevation
        [-25.0, 25.0],  # SC retraction / protraction
        [-60.0, 180.0],  # GH extension 60 / flexion 180
        [-50.0, 90.0],  # GH adduction (across the body) 50 / abduction (see BODY_MODEL.md)
        [-90.0, 70.0],  # GH external rotation 90 / internal rotation 70
        [0.0, 150.0],  # elbow extension 0 / flexion 150
        [-80.0, 80.0],  # supination 80 / pronation 80
        [-70.0, 80.0],  # wrist extension 70 / flexion 80
        [-30.0, 20.0],  # ulnar deviation 30 / radial deviation 20
    ]
)

#: Segment proportions, fractions of the body height H (Winter 2009, Fig. 4.1,
#: after Drillis & Contini 1966) unless marked "model".
RATIOS: dict[str, float] = {
    "upper_arm": 0.186,  # Winter
    "forearm": 0.146,  # Winter
    "hand": 0.108,  # Winter
    "shoulder_width": 0.259,  # Winter (biacromial), used as the GH-GH distance
    "clavicle": 0.100,  # model: SC joint -> GH centre
    "shoulder_height": 0.818,  # Winter
    "chin_height": 0.870,  # Winter
    "hip_height": 0.530,  # Winter (greater trochanter)
    "hip_width": 0.191,  # Winter
    "head_radius": 0.058,  # model: between head breadth and head height / 2
    "neck_radius": 0.028,  # model
    "torso_radius_top": 0.078,  # model: chest half-width below the shoulders
    "torso_radius_bottom": 0.085,  # model: ~ hip half-width (0.0955 H) less soft tissue
    "upper_arm_radius_top": 0.027,  # model: arm circumference ~ 0.17 H
    "upper_arm_radius_bottom": 0.022,
    "forearm_radius_top": 0.021,
    "forearm_radius_bottom": 0.015,  # wrist circumference ~ 0.095 H
    "hand_radius": 0.019,
}

#: The TCP lies on the hand's axis this fraction of the hand length beyond the wrist.
TCP_FRACTION: float = 0.4

#: TCP frame in the right hand's segment frame: x out of the palm, y toward the
#: thumb, z along the fingers (wrist -> fingertips).  Left: MIRROR @ R @ MIRROR.
RIGHT_TCP_ROTATION: np.ndarray = np.column_stack(
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
)


@dataclass(frozen=True)
class Limb:
    """A limb volume: the convex hull of two spheres (a capsule / truncated cone).

    ``start`` and ``end`` are keys of :attr:`BodyPoses.points`; the spheres of
    radii ``r_start`` and ``r_end`` are centred there (a sphere when start == end).
    """

    name: str
    start: str
    end: str
    r_start: float
    r_end: float


@dataclass(frozen=True, eq=False)  # identity equality: hashable, usable as a cache key
class BodyModel:
    """The 18-DOF upper body of Sec. 3 / Fig. 4, scaled to one body height."""

    height_m: float
    lengths: dict[str, float]
    #: (18,) joint names, "left_<name>" then "right_<name>"
    joint_names: tuple[str, ...]
    #: (18, 2) radians
    joint_limits: np.ndarray
    limbs: tuple[Limb, ...]
    #: body-frame fixed points of the torso and head (not moved by any joint)
    fixed_points: dict[str, np.ndarray]
    #: per arm: (9, 3) joint axes and (9, 3) joint offsets in the parent frame
    axes: dict[str, np.ndarray] = field(repr=False)
    offsets: dict[str, np.ndarray] = field(repr=False)
    #: per arm: TCP offset (3,) in the hand segment frame and the TCP rotation (3, 3)
    tcp_offset: dict[str, np.ndarray] = field(repr=False)
    tcp_rotation: dict[str, np.ndarray] = field(repr=False)
    #: per arm: hand end point (for the hand volume) in the hand segment frame
    hand_end_offset: dict[str, np.ndarray] = field(repr=False)

    @property
    def upper_arm(self) -> float:
        return self.lengths["upper_arm"]

    @property
    def forearm(self) -> float:
        return self.lengths["forearm"]

    @property
    def tcp_distance(self) -> float:
        """Wrist -> TCP distance along the hand (m)."""
        return self.lengths["tcp"]

    def arm_limits(self, arm: str) -> np.ndarray:
        """(9, 2) limits of one arm's theta1..theta9 (rad)."""
        i = ARMS.index(arm)
        return self.joint_limits[9 * i : 9 * i + 9]

    def arm_columns(self, arm: str) -> slice:
        """The columns of ``q`` (N, 18) that hold ``arm``'s theta1..theta9."""
        i = ARMS.index(arm)
        return slice(9 * i, 9 * i + 9)

    def neutral(self) -> np.ndarray:
        """The zero pose q = 0 (18,), inside all limits."""
        return np.zeros(18)

    def random_configurations(
        self, n: int, rng: np.random.Generator, margin: float = 0.0
    ) -> np.ndarray:
        """(n, 18) configurations uniform within the limits shrunk by ``margin`` rad."""
        lo = self.joint_limits[:, 0] + margin
        hi = self.joint_limits[:, 1] - margin
        return rng.uniform(lo, hi, size=(n, 18))


def mirror_axis(axis: np.ndarray) -> np.ndarray:
    """The mirror image of a rotation axis (a pseudovector): -M a."""
    return -(MIRROR @ axis) + 0.0  # + 0.0 turns -0.0 into 0.0 (tidy URDF)


#: the factors on Winter's ratios that a person's build may take
PROPORTION_RANGE: tuple[float, float] = (0.5, 1.5)
#: recording.toml's ``[body]`` lengths (m) -> the ratios they replace
LENGTH_RATIOS: dict[str, str] = {
    "upper_arm_m": "upper_arm",
    "forearm_m": "forearm",
    "hand_m": "hand",
    "shoulder_width_m": "shoulder_width",
}


def proportions_from_lengths(height_m: float, lengths: Mapping[str, float]) -> dict[str, float]:
    """Measured segment lengths (m, :data:`LENGTH_RATIOS`' keys) as factors on Winter's ratios."""
    unknown = sorted(set(lengths) - set(LENGTH_RATIOS))
    if unknown:
        raise ValueError(f"unknown body lengths {unknown}; known: {sorted(LENGTH_RATIOS)}")
    return {
        LENGTH_RATIOS[k]: float(v) / (RATIOS[LENGTH_RATIOS[k]] * float(height_m))
        for k, v in lengths.items()
    }


def build_body_model(
    height_m: float = 1.75, proportions: Mapping[str, float] | None = None
) -> BodyModel:
    """Build the 18-DOF body model of Sec. 3 scaled by Winter's ratios to ``height_m``.

    ``proportions``: factors on some of :data:`RATIOS` (1 = Winter's), a
    person's own build, e.g. ``{"forearm": 0.95}``; the synthetic generator's
    people can differ from the model that the tracker builds from the height.
    """
    if not np.isfinite(height_m) or not 0.5 <= height_m <= 2.5:
        raise ValueError(f"body height must be between 0.5 and 2.5 m, got {height_m}")
    factors = dict(proportions or {})
    unknown = sorted(set(factors) - set(RATIOS))
    if unknown:
        raise ValueError(f"unknown body proportions {unknown}; known: {sorted(RATIOS)}")
    lo, hi = PROPORTION_RANGE
    bad = {k: v for k, v in factors.items() if not lo <= v <= hi}
    if bad:
        raise ValueError(f"body proportion factors must lie in [{lo}, {hi}], got {bad}")
    H = float(height_m)
    L = {k: v * H * factors.get(k, 1.0) for k, v in RATIOS.items()}
    half = L["shoulder_width"] / 2.0
    L["shoulder_half_width"] = half
    L["sc_offset"] = half - L["clavicle"]
    L["tcp"] = TCP_FRACTION * L["hand"]
    # Heights relative to the GH centres, which sit at Winter's shoulder height.
    z_chin = L["chin_height"] - L["shoulder_height"]
    z_top = H - L["shoulder_height"]
    z_hip = L["hip_height"] - L["shoulder_height"]

    fixed = {
        "neck": np.array([0.0, 0.0, 0.0]),
        "neck_top": np.array([0.0, 0.0, z_chin]),
        "head": np.array([0.0, 0.0, 0.5 * (z_chin + z_top)]),
        # capsule cap centres: the torso's caps reach the shoulder line and the hips
        "torso_top": np.array([0.0, 0.0, -L["torso_radius_top"] + 0.01 * H]),
        "torso_bottom": np.array([0.0, 0.0, z_hip + L["torso_radius_bottom"]]),
    }

    right_offsets = np.array(
        [
            [0.0, -L["sc_offset"], 0.0],  # SC joint from the body origin
            [0.0, 0.0, 0.0],
            [0.0, -L["clavicle"], 0.0],  # GH centre from the SC joint
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -L["upper_arm"]],  # elbow from the GH centre
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -L["forearm"]],  # wrist from the elbow
            [0.0, 0.0, 0.0],
        ]
    )
    axes = {
        "right": RIGHT_AXES.copy(),
        "left": np.array([mirror_axis(a) for a in RIGHT_AXES]),
    }
    offsets = {"right": right_offsets, "left": right_offsets @ MIRROR}
    tcp_off = np.array([0.0, 0.0, -L["tcp"]])
    hand_end = np.array([0.0, 0.0, -(L["hand"] - L["hand_radius"])])
    tcp_rot = {"right": RIGHT_TCP_ROTATION.copy(), "left": MIRROR @ RIGHT_TCP_ROTATION @ MIRROR}

    limits = np.deg2rad(np.vstack([LIMITS_DEG, LIMITS_DEG]))
    names = tuple(f"{arm}_{n}" for arm in ARMS for n in ARM_JOINT_NAMES)

    limbs: list[Limb] = [
        Limb("torso", "torso_top", "torso_bottom", L["torso_radius_top"], L["torso_radius_bottom"]),
        Limb("neck", "neck", "neck_top", L["neck_radius"], L["neck_radius"]),
        Limb("head", "head", "head", L["head_radius"], L["head_radius"]),
    ]
    for arm in ARMS:
        limbs += [
            Limb(
                f"{arm}_upperarm",
                f"{arm}_shoulder",
                f"{arm}_elbow",
                L["upper_arm_radius_top"],
                L["upper_arm_radius_bottom"],
            ),
            Limb(
                f"{arm}_forearm",
                f"{arm}_elbow",
                f"{arm}_wrist",
                L["forearm_radius_top"],
                L["forearm_radius_bottom"],
            ),
            Limb(
                f"{arm}_hand",
                f"{arm}_wrist",
                f"{arm}_hand_end",
                L["forearm_radius_bottom"],
                L["hand_radius"],
            ),
        ]
    return BodyModel(
        height_m=H,
        lengths=L,
        joint_names=names,
        joint_limits=limits,
        limbs=tuple(limbs),
        fixed_points=fixed,
        axes=axes,
        offsets=offsets,
        tcp_offset={"left": tcp_off.copy(), "right": tcp_off.copy()},
        tcp_rotation=tcp_rot,
        hand_end_offset={"left": hand_end.copy(), "right": hand_end.copy()},
    )


def to_pinocchio(body: BodyModel):  # -> pinocchio.Model (imported lazily)
    """The body model as a ``pinocchio.Model`` (see :mod:`bimimic.tracking.body.urdf`)."""
    from bimimic.tracking.body.urdf import to_pinocchio as _to_pinocchio

    return _to_pinocchio(body)


def to_urdf(body: BodyModel) -> str:
    """The body model as URDF text with capsule visuals (see :mod:`bimimic.tracking.body.urdf`)."""
    from bimimic.tracking.body.urdf import to_urdf as _to_urdf

    return _to_urdf(body)
