"""The markerless stereo upper-body tracker (Sec. 4, after Azad et al.).

Per frame: skin blobs in both images -> stereo pairs -> head / hand points
c_i with kept identities; gradient images; then a particle filter over the
body configuration with the paper's likelihood, prioritized fusion (arm
particles re-drawn through the IK from the triangulated hands) and
annealing layers.  The estimate is the weighted mean of the particles.

State (12 numbers, :data:`STATE_NAMES`): the torso's position (the body
origin, midway between the shoulders) in the left camera frame (3), its yaw
about the up axis (1), and theta3..theta6 of each arm (4 + 4).  theta1,
theta2 and theta7..theta9 stay at the body model's neutral value 0.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np

from bimimic.calibration.rig import StereoRig
from bimimic.demonstration import ARMS
from bimimic.tracking.blobs import (
    ENTITIES,
    HAND_RADIUS_H,
    HEAD_CANDIDATE_RADIUS_H,
    IdentityTracker,
    StereoBlobs,
    hands_for_head,
    initial_assignment,
    match_stereo_blobs,
    one_view_pairs,
    refine_stereo_depth,
)
from bimimic.tracking.clothes import colour_split, in_large_blob
from bimimic.tracking.contour import (
    ViewGeometry,
    contour_uv,
    limb_contour_means,
    project_points,
)
from bimimic.tracking.depth_layers import nearer_layer
from bimimic.tracking.fusion import arm_from_hand, reference_swivel
from bimimic.tracking.gradient import gradient_image
from bimimic.tracking.hand_point import HandPoint
from bimimic.tracking.likelihood import (
    distance_term,
    nearest_on_segment,
    partitioned_log_likelihood,
)
from bimimic.tracking.merged import cut_along_edges, inscribed_discs, split_touching
from bimimic.tracking.options import PIXEL_OPTIONS_WIDTH, SkinOptions, TrackerOptions
from bimimic.tracking.particle_filter import ParticleFilter
from bimimic.tracking.region import colour_mask, hand_on_skin, region_term, skin_closeness
from bimimic.tracking.resampling import normalise_log_weights, systematic_resample
from bimimic.tracking.shoulder_yaw import (
    COLOUR_ROW,
    ROW_FRACTIONS,
    shoulder_depth_offset,
    sleeve_bgr,
    sleeve_colour,
    yaw_correction,
)
from bimimic.tracking.skin import Blobs, components, find_blobs, person_skin, skin_mask
from bimimic.tracking.smoothing import smooth_runs
from bimimic.tracking.start_check import second_start_options, second_start_wins
from bimimic.tracking.torso_fit import (
    DENSE,
    OutlineModel,
    blurred,
    fit_torso,
    local_outline_score,
)

#: px (all pixel constants here are at 640 px wide, scaled by ``BodyTracker._px``):
#: the smallest blob cut apart at initialisation (a head at 4 m is ~2000 px)
_SPLIT_MIN_AREA = 1500.0
#: a blob this large (px of a 640 x 480 image, scaled with the image's area) may hold a
#: person in skin-coloured clothes (a face at 1.2 m: ~6000)
_COLOUR_SPLIT_MIN_AREA = 6000.0
#: the distance-transform fractions tried at initialisation (a poster is wider than a head)
_START_FRACTIONS = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
#: the torso fit at the start: the gradient images blurred by this (px) for the
#: coarse search; candidate heads this near one tried are not tried again; a
#: fit this far from the chosen head's is another person-sized place; a pair
#: this near the fitted head's blob is the head
_FIT_BLUR_PX = 3.0
_SAME_HEAD_M = 0.05
_FIT_APART_M = 0.12
_FIT_OFF_M = 0.06
_FIT_NEAR_M = 0.08
#: frames running a head point off its fitted torso at the start must stay within
#: ``_FIT_OFF_M`` of the model's head before it is the head's c_i again
_HEAD_BACK_FRAMES = 5
#: m: a piece this near a blob pair's point is that pair (a blob that was not cut)
_SAME_POINT_M = 0.03
#: how far in front of a track come to rest (body frame) the point it is handed over to lies
_AGAIN_FORWARD_M = 0.15
#: how far (m) the particles' upper arms reach beyond the predicted one, for the box
#: of the sleeve-region cue
_SLEEVE_SPREAD_M = 0.15
#: the shoulders' depth is read only where the upper arm runs within 40 deg of vertical
_TAN_40 = float(np.tan(np.radians(40.0)))
#: a yaw measured further than this (rad) from the estimate is no measurement
_MAX_YAW_CHANGE = 0.6

#: Estimated joints per arm (theta3..theta6), as named in the Demonstration.
ARM_STATE_JOINTS: tuple[str, ...] = (
    "shoulder_flexion",
    "shoulder_abduction",
    "shoulder_rotation",
    "elbow_flexion",
)
STATE_NAMES: tuple[str, ...] = (
    "torso_x",
    "torso_y",
    "torso_z",
    "torso_yaw",
    *(f"left_{n}" for n in ARM_STATE_JOINTS),
    *(f"right_{n}" for n in ARM_STATE_JOINTS),
)
ARM_SLICE: dict[str, slice] = {"left": slice(4, 8), "right": slice(8, 12)}
#: columns of q (N, 18) that the arm states fill: theta3..theta6
Q_COLUMNS: dict[str, list[int]] = {"left": [2, 3, 4, 5], "right": [11, 12, 13, 14]}
#: body axes in the (unrotated) left camera frame: body x = -z_cam, y = +x_cam, z = -y_cam
BODY_TO_CAMERA: np.ndarray = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
#: points written to the joint-position CSV
OUTPUT_POINTS: tuple[str, ...] = tuple(
    f"{a}_{p}" for a in ARMS for p in ("shoulder", "elbow", "wrist", "hand")
) + ("head",)

STAGES: tuple[str, ...] = ("cues", "prediction", "likelihood", "resampling")


@dataclass
class FrameDebug:
    """Per-frame debug record for visualisation; 3D points in the WORLD frame.

    2D fields are pixels of the distorted (raw) images.  ``particle_hands`` is
    (P, 2, 3): each particle's left and right TCP after weighting.
    ``contour_left/right``: the estimate's projected silhouette, one (S, 2)
    strip per limb edge.  ``body_to_world``: (4, 4) pose of the estimated body
    frame.  ``observed``: the c_i (``head``, ``left``, ``right``; None when
    missing).  ``masks``: the skin masks (only with ``collect_masks``).
    """

    frame: int
    time: float
    blobs_left: np.ndarray  # (K, 2) centroids
    blobs_right: np.ndarray
    blob_boxes_left: np.ndarray  # (K, 4) x0, y0, x1, y1
    blob_boxes_right: np.ndarray
    blob_areas_left: np.ndarray  # (K,)
    blob_areas_right: np.ndarray
    points_3d: np.ndarray  # (K, 3) every triangulated blob pair
    observed: dict[str, np.ndarray | None]
    particle_hands: np.ndarray  # (P, 2, 3)
    estimate: dict[str, np.ndarray]  # OUTPUT_POINTS -> (3,)
    contour_left: list[np.ndarray]
    contour_right: list[np.ndarray]
    body_to_world: np.ndarray | None  # (4, 4)
    ess: float
    best_loglik: float
    masks: tuple[np.ndarray, np.ndarray] | None = None
    #: the estimated torso's yaw and the yaw its prior holds it to from the
    #: shoulders' depth (rad; NaN before enough measurements, ``filter.shoulder_yaw``)
    torso_yaw: float = float("nan")
    yaw_shoulders: float = float("nan")


@dataclass
class FrameResult:
    """The tracker's output for one frame (body-frame quantities + validity)."""

    state: np.ndarray | None  # (12,) or None before initialisation
    joints: dict[str, np.ndarray]  # arm -> (4,) theta3..theta6
    hand_body: dict[str, np.ndarray]  # arm -> (3,) TCP in the body frame
    points_track: dict[str, np.ndarray]  # OUTPUT_POINTS in the tracking (left camera) frame
    valid: dict[str, bool]
    observed: dict[str, np.ndarray | None]
    ess: float
    best_loglik: float
    arm_gradient: dict[str, float]
    debug: FrameDebug | None = None


class FrameSizeError(ValueError):
    """A frame whose size differs from the calibration's."""


def _rot_z(yaw: np.ndarray) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((len(yaw), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def body_to_track(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P,3,3) rotations and (P,3) origins of the body frames in the tracking frame."""
    return BODY_TO_CAMERA @ _rot_z(state[:, 3]), state[:, :3]


@dataclass
class _Stillness:
    """An arm whose hand has not moved since the start (``identity.still_handover_s``) or
    since it came to rest (``still_again_s``)."""

    start: np.ndarray  # the hand's point at the start (or where it came to rest)
    frames: int = 0  # frames seen within ``still_m`` of it
    again: bool = False  # a stillness after the hand moved (``still_again_s``)
    seen: int = 0  # frames running with a point to hand over to
    candidate: np.ndarray | None = None  # that point, last frame


@dataclass
class _Timers:
    total: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))

    def add(self, stage: str, t0: float) -> float:
        t = _time.perf_counter()
        self.total[stage] += t - t0
        return t


def _with_new_hands(
    obs: StereoBlobs, assignment: dict[str, int], pairs: StereoBlobs, new: dict[str, int]
) -> tuple[StereoBlobs, dict[str, int]]:
    """``obs`` with the pairs ``new`` (arm -> index into ``pairs``) appended, and the
    assignment with those arms pointing at them."""
    keep = np.array(list(new.values()), dtype=np.intp)
    assignment = dict(assignment)
    for j, arm in enumerate(new):
        assignment[arm] = len(obs) + j
    return obs.concat(pairs.subset(keep)), assignment


class BodyTracker:
    """Frame-by-frame tracker of one person in front of a calibrated stereo rig."""

    def __init__(
        self,
        rig: StereoRig,
        body_height_m: float = 1.75,
        options: TrackerOptions | None = None,
        seed: int | np.random.Generator | None = 0,
        fps: float = 30.0,
        collect_debug: bool = False,
        collect_masks: bool = False,
        proportions: Mapping[str, float] | None = None,
    ) -> None:
        """``proportions``: the person's own build as factors on Winter's ratios
        (``body.model.build_body_model``; from recording.toml's ``[body]`` lengths)."""
        from bimimic.tracking.body.model import build_body_model

        #: the options as given (pixel sizes at 640 px), and as used on this rig's images
        self.options = options or TrackerOptions()
        self.opts = self.options.scaled_to_width(rig.left.width)
        #: this rig's pixels per pixel of a 640-px-wide image, for the pixel constants here
        self._px = rig.left.width / PIXEL_OPTIONS_WIDTH
        self.rig = rig
        self.track_rig = rig.in_left_frame()
        # tracking (left camera) frame -> world: x_w = R_l^T (x - t_l)
        self.track_to_world = (rig.left.R.T, -rig.left.R.T @ rig.left.t)
        self.views = [
            ViewGeometry.of(cam, np.eye(3), np.zeros(3))
            for cam in (self.track_rig.left, self.track_rig.right)
        ]
        self.body = build_body_model(body_height_m, proportions)
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.dt = 1.0 / fps
        self.collect_debug = collect_debug or collect_masks
        self.collect_masks = collect_masks
        self.ids = IdentityTracker(self.dt, self.opts.identity)
        self.timers = _Timers()
        self.pf: ParticleFilter | None = None
        self.prev_estimates: list[np.ndarray] = []
        self.missing_hand = dict.fromkeys(ARMS, 0)
        #: whether the first start took a hand larger than ``start_check_radius_h`` (None: not yet)
        self.start_doubt: bool | None = None
        self.missing_head = 0
        self._lost = 0  # frames in a row without any head or hand
        #: per arm, while its hand has not moved since the start
        self._still: dict[str, _Stillness | None] = dict.fromkeys(ARMS)
        self._persist: list[np.ndarray | None] = [None, None]  # uint16 runs of skin frames
        #: per arm, whether its hand was cut out of a board at the start (``_hands_cut_by_edges``)
        self._edge_cut: dict[str, bool] = dict.fromkeys(ARMS, False)
        self._static_skin: np.ndarray | None = None  # left image: skin that was background
        self._raw_left_mask: np.ndarray | None = None  # this frame's, static skin included
        #: left image: skin in every frame since the first (one with no skin skipped)
        self._skin_since_first: np.ndarray | None = None
        self.prev_ess = 1.0
        self._anchor: np.ndarray | None = None  # (4,) smoothed torso x, y, z, yaw
        self._anchor_n = 0  # estimates averaged into the anchor
        self._skin = self.opts.skin  # narrowed to the person's face colour once it is found
        self._prev_points: dict[str, np.ndarray] | None = None
        self._greys: tuple[np.ndarray, np.ndarray] | None = None  # this frame's, from cues()
        #: the head's blob lay off the torso fitted at the start (merged with a board)
        self._head_off = False
        self._head_back = 0
        #: per arm, the sleeve's Lab colour near the shoulder (``filter.shoulder_yaw``)
        self._sleeve: dict[str, np.ndarray | None] = dict.fromkeys(ARMS)
        #: per arm, the sleeve's BGR colour for the sleeve cue (None: not learnt, or the
        #: shirt has it too)
        self._sleeve_cue: dict[str, np.ndarray | None] = dict.fromkeys(ARMS)
        self._yaw_measured: list[float] = []  # the torso's yaw from the shoulders' depth
        self._setup_model()

    # ------------------------------------------------------------------ model
    def _setup_model(self) -> None:
        body = self.body
        self.q_neutral = body.neutral()
        lim = body.joint_limits
        # the person stays in front of the cameras (x, y within 3 m, depth 0.5-6 m)
        pos_lim = np.array([[-3.0, 3.0], [-3.0, 3.0], [0.5, 6.0]])
        yaw_lim = np.array([[-np.pi / 2, np.pi / 2]])
        arm_lim = [lim[Q_COLUMNS[a]] for a in ARMS]
        self.limits = np.vstack([pos_lim, yaw_lim, *arm_lim])
        sel = self.opts.contour.limbs
        limbs = [lb for lb in body.limbs if not sel or lb.name in sel]
        self.cones = [lb for lb in limbs if lb.start != lb.end]
        self.spheres = [lb for lb in limbs if lb.start == lb.end]
        self.cone_r = (
            np.array([lb.r_start for lb in self.cones]),
            np.array([lb.r_end for lb in self.cones]),
        )
        self.sphere_r = np.array([lb.r_start for lb in self.spheres])
        ordered = self.cones + self.spheres
        #: partition of each limb: 0 torso/neck/head, 1 left arm, 2 right arm
        self.limb_part = np.array(
            [
                1 if lb.name.startswith("left") else 2 if lb.name.startswith("right") else 0
                for lb in ordered
            ]
        )
        needed = {lb.start for lb in limbs} | {lb.end for lb in limbs}
        self.point_names = sorted(needed | set(OUTPUT_POINTS) | {f"{a}_wrist" for a in ARMS})
        L = body.lengths
        #: the hand's axis ends at its fingertip sphere: wrist + this x (TCP - wrist)
        self.hand_end_ratio = (L["hand"] - L["hand_radius"]) / L["tcp"]
        self.hand_radius = L["hand_radius"]
        lo = self.opts.likelihood
        self.hand_point = HandPoint(
            lo.hand_blob_ratio, self.hand_end_ratio, self.hand_radius, lo.end_on_scale
        )
        self.head_blob_offset = np.array(
            [0.0, 0.0, -self.opts.identity.head_blob_drop_h * body.height_m]
        )
        neutral = self._fk(self.q_neutral[None])
        self.head_body = neutral["head"][0] + self.head_blob_offset
        #: the head's blob from the body's origin at yaw 0, in the tracking frame
        self.head_at = BODY_TO_CAMERA @ self.head_body
        self.outline = self._outline_model(neutral)

    def _outline_model(self, neutral: dict[str, np.ndarray]) -> OutlineModel:
        """The torso, neck and head at yaw 0 (``neutral``: FK points), as offsets from the origin."""
        at = {n: BODY_TO_CAMERA @ p[0] for n, p in neutral.items()}
        body = [lb for lb in self.body.limbs if not lb.name.startswith(ARMS)]
        cones = [lb for lb in body if lb.start != lb.end]
        spheres = [lb for lb in body if lb.start == lb.end]
        return OutlineModel(
            np.array([at[lb.start] for lb in cones]),
            np.array([at[lb.end] for lb in cones]),
            (np.array([lb.r_start for lb in cones]), np.array([lb.r_end for lb in cones])),
            np.array([at[lb.start] for lb in spheres]),
            np.array([lb.r_start for lb in spheres]),
            self.opts.contour.samples_per_edge,
        )

    def _fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        from bimimic.tracking.body.fk import forward_kinematics

        return forward_kinematics(self.body, q, rotations=False).points

    def state_to_q(self, state: np.ndarray) -> np.ndarray:
        """(P,12) tracker states -> (P,18) body configurations (theta1,2,7-9 neutral)."""
        q = np.tile(self.q_neutral, (len(state), 1))
        for arm in ARMS:
            q[:, Q_COLUMNS[arm]] = state[:, ARM_SLICE[arm]]
        return q

    def model_points(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Body points of each particle in the tracking frame, (P,3) each."""
        R, o = body_to_track(state)
        return self.points_from_configuration(self.state_to_q(state), R, o)

    def points_from_configuration(
        self, q: np.ndarray, R: np.ndarray, o: np.ndarray
    ) -> dict[str, np.ndarray]:
        """Body points in the tracking frame of full configurations q (P,18) at poses R (P,3,3), o (P,3)."""
        pts = self._fk(q)
        out = {n: np.einsum("pij,pj->pi", R, pts[n]) + o for n in self.point_names}
        # where the head's skin blob centres: below the head's centre (hair on top, neck below)
        out["head_blob"] = out["head"] + R @ self.head_blob_offset
        return out

    def gradient_score(self, pts: dict[str, np.ndarray], gradients: list[np.ndarray]) -> np.ndarray:
        """(P,) the paper's (1/M_g) sum g_m over all limbs and both cameras."""
        return self._limb_gradients(pts, gradients).mean(axis=1)

    # ------------------------------------------------------------------ cues
    def _limb_gradients(
        self, pts: dict[str, np.ndarray], gradients: list[np.ndarray]
    ) -> np.ndarray:
        """(P, L) mean gradient on each limb's projected contour, averaged over the cameras."""
        start = np.stack([pts[lb.start] for lb in self.cones], axis=1)
        end = np.stack([pts[lb.end] for lb in self.cones], axis=1)
        centres = np.stack([pts[lb.start] for lb in self.spheres], axis=1)
        return limb_contour_means(
            self.views,
            gradients,
            start,
            end,
            self.cone_r,
            centres,
            self.sphere_r,
            self.opts.contour.samples_per_edge,
        )

    def _likelihood(
        self,
        state: np.ndarray,
        observed: dict[str, np.ndarray | None],
        gradients: list[np.ndarray],
        regions: list[np.ndarray] | None = None,
        region_views: dict[str, list[bool]] | None = None,
        sleeves: dict[str, list[np.ndarray]] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """Per-partition (P,3) log-likelihood terms (torso, left, right), per-limb g, points.

        ``region_views``: per arm, the views whose skin-region term counts (default all).
        ``sleeves``: per arm, each view's sleeve closeness (``_sleeve_regions``).
        """
        pts = self.model_points(state)
        lo = self.opts.likelihood
        w = lo.depth_weight
        terms = [distance_term({"head": pts["head_blob"]}, {"head": observed["head"]}, w)]
        for arm in ARMS:
            c = observed[arm]
            f = pts[f"{arm}_hand"]
            if c is not None and lo.hand_surface_radii:
                c = c + lo.hand_surface_radii * self.hand_radius * c / np.linalg.norm(c)
            if lo.hand_blob_ratio != 1.0 or lo.end_on_scale > 0:
                f = self.hand_point.point(pts[f"{arm}_wrist"], f)
            if c is not None and lo.hand_axis:
                wrist = pts[f"{arm}_wrist"]
                f = nearest_on_segment(wrist, wrist + self.hand_end_ratio * (f - wrist), c)
            terms.append(distance_term({arm: f}, {arm: c}, w))
        d = np.stack(terms, axis=1)
        g = self._limb_gradients(pts, gradients)
        parts = partitioned_log_likelihood(d, g, self.limb_part, self.opts.likelihood)
        if regions is not None and lo.region_sigma_px > 0:
            for k, arm in ((1, "left"), (2, "right")):
                parts[:, k] += region_term(
                    self.views,
                    regions,
                    self._hand_ends(pts, arm),
                    lo.region_cap_px,
                    lo.region_sigma_px,
                    (region_views or {}).get(arm),
                )
        for k, arm in ((1, "left"), (2, "right")):
            if sleeves and arm in sleeves:
                parts[:, k] += region_term(
                    self.views,
                    sleeves[arm],
                    self._upper_arm_axis(pts, arm),
                    lo.sleeve_cap_px,
                    lo.sleeve_sigma_px,
                )
        return parts + self._torso_prior(state)[:, None] * (np.arange(3) == 0), g, pts

    def _shirt_share(
        self, image: np.ndarray, colour_bgr: np.ndarray, estimate: np.ndarray
    ) -> float:
        """The share of the chest's pixels (left image) in a sleeve's colour box.

        Where the shirt has the sleeves' colour, the sleeve cue cannot tell the
        upper arm from the torso behind it: an arm swung in over the torso
        costs nothing and one swung out costs the cap, so the cue pulls the
        arms in (the plain 40-frame test recording: shoulder MAE 4.2-4.6 ->
        5.2-5.7 deg per joint).
        """
        R, o = body_to_track(estimate[None])
        chest = R[0] @ np.array([0.0, 0.0, -0.1 * self.body.height_m]) + o[0]
        uv = project_points(self.views[0], chest[None])[0]
        z = float((self.views[0].R @ chest + self.views[0].t)[2])
        if not np.isfinite(uv).all() or z <= 0.1:
            return 1.0
        half = max(int(float(self.views[0].camera.K[0, 0]) * 0.04 / z), 1)
        box = (int(uv[0]) - half, int(uv[1]) - half, int(uv[0]) + half + 1, int(uv[1]) + half + 1)
        mask = colour_mask(image, colour_bgr, self.opts.filter.sleeve_threshold, box)
        x0, y0 = max(box[0], 0), max(box[1], 0)
        patch = mask[y0 : box[3], x0 : box[2]]
        return float((patch > 0).mean()) if patch.size else 1.0

    def _upper_arm_axis(self, pts: dict[str, np.ndarray], arm: str) -> np.ndarray:
        """(P, M, 3) points on each particle's upper-arm axis at ``likelihood.sleeve_fractions``."""
        s, e = pts[f"{arm}_shoulder"], pts[f"{arm}_elbow"]
        f = np.asarray(self.opts.likelihood.sleeve_fractions)
        return s[:, None, :] + f[None, :, None] * (e - s)[:, None, :]

    def _sleeve_regions(
        self, images: tuple[np.ndarray, np.ndarray], pred: dict[str, np.ndarray], arms: list[str]
    ) -> dict[str, list[np.ndarray]]:
        """Per arm of ``arms`` with a sleeve colour for the cue, each view's closeness to it.

        Computed only in a box round the predicted upper arm, widened by the
        particles' spread round it (``_SLEEVE_SPREAD_M``) and the cap: a box
        round the shoulder's whole reach, in Lab, cost 7.3 ms a frame, this 2.0.
        """
        lo, fo = self.opts.likelihood, self.opts.filter
        out: dict[str, list[np.ndarray]] = {}
        for arm in arms:
            colour = self._sleeve_cue[arm]
            if colour is None:
                continue
            X = np.stack([pred[f"{arm}_shoulder"][0], pred[f"{arm}_elbow"][0]])
            closeness = []
            for view, img in zip(self.views, images, strict=True):
                uv = project_points(view, X[None])[0]
                z = (X @ view.R.T + view.t)[:, 2]
                if not np.isfinite(uv).all() or z.min() <= 0.1:
                    closeness.append(np.zeros(img.shape[:2], np.uint8))
                    continue
                pad = float(view.camera.K[0, 0]) * _SLEEVE_SPREAD_M / z.min() + lo.sleeve_cap_px
                a, b = uv.min(axis=0) - pad, uv.max(axis=0) + pad
                box = (int(a[0]), int(a[1]), int(b[0]) + 1, int(b[1]) + 1)
                mask = colour_mask(img, colour, fo.sleeve_threshold, box)
                closeness.append(skin_closeness(mask, lo.sleeve_cap_px, box, precise=False))
            out[arm] = closeness
        return out

    def _hand_ends(self, pts: dict[str, np.ndarray], arm: str) -> np.ndarray:
        """(P, 2, 3) each particle's TCP and fingertip end of the arm's hand."""
        wrist, tcp = pts[f"{arm}_wrist"], pts[f"{arm}_hand"]
        return np.stack([tcp, wrist + self.hand_end_ratio * (tcp - wrist)], axis=1)

    def _torso_prior(self, state: np.ndarray) -> np.ndarray:
        """(P,) log prior of the torso around the anchor (0 without one)."""
        fo = self.opts.filter
        out = np.zeros(len(state))
        # the first estimates of a turned body are still off: no prior while the anchor settles
        if self._anchor is None or self._anchor_n * self.dt < fo.torso_prior_after_s:
            return out
        if fo.torso_prior_m > 0:
            d = state[:, :3] - self._anchor[:3]
            out -= 0.5 * np.einsum("pk,pk->p", d, d) / fo.torso_prior_m**2
        yaw, std = self._anchor[3], fo.torso_prior_yaw
        measured = self._shoulder_yaw()
        if np.isfinite(measured):
            # a median of few measurements is held more loosely: its error ~ 1 / sqrt(n)
            n = len(self._yaw_measured)
            yaw = measured
            std = fo.shoulder_yaw_prior * np.sqrt(max(fo.shoulder_yaw_min / n, 1.0))
        if std > 0:
            out -= 0.5 * ((state[:, 3] - yaw) / std) ** 2
        return out

    def _shoulder_yaw(self) -> float:
        """The torso's yaw from the shoulders' depth (rad): the median of the last
        measurements, NaN before ``filter.shoulder_yaw_first`` of them."""
        fo = self.opts.filter
        if not fo.shoulder_yaw or len(self._yaw_measured) < fo.shoulder_yaw_first:
            return float("nan")
        return float(np.median(self._yaw_measured[-fo.shoulder_yaw_window :]))

    def _measure_shoulder_yaw(self, images: tuple[np.ndarray, np.ndarray], estimate) -> None:
        """The torso's yaw from the sleeves' outer edges below both shoulders, if both are seen.

        Each upper arm's depth near its shoulder is measured against the
        estimate's (``tracking/shoulder_yaw.py``); the yaw that moves the
        model's shoulders by the difference is appended to ``_yaw_measured``.
        Rows are scanned only where the upper arm runs within 40 deg of the
        image's vertical, so that the row crosses the sleeve's side.  Each
        arm's sleeve colour is taken at the first such frame, across the
        middle of its upper arm just below the shoulder.
        """
        fo = self.opts.filter
        p, L = self._est_points, self.body.lengths
        f = ROW_FRACTIONS
        radius = L["upper_arm_radius_top"] + f * (
            L["upper_arm_radius_bottom"] - L["upper_arm_radius_top"]
        )
        focal = float(self.track_rig.left.K[0, 0])
        # per arm the rows' axis points, then both shoulders: one projection per view
        axes = [
            p[f"{a}_shoulder"][None] + f[:, None] * (p[f"{a}_elbow"] - p[f"{a}_shoulder"])
            for a in ARMS
        ]
        X = np.concatenate([*axes, [p["left_shoulder"], p["right_shoulder"]]])
        if not np.isfinite(X).all() or X[:, 2].min() <= 0.1:
            return
        uvs = [project_points(v, X[None])[0] for v in self.views]
        n = len(f)
        offsets = {}
        for j, arm in enumerate(ARMS):
            A = axes[j]
            uv = tuple(q[j * n : (j + 1) * n] for q in uvs)
            du, dv = uv[0][-1] - uv[0][0]
            if abs(du) > _TAN_40 * abs(dv):
                return
            if self._sleeve[arm] is None:
                c = COLOUR_ROW
                self._sleeve[arm] = sleeve_colour(
                    images[0], uv[0][c], 0.6 * focal * radius[c] / A[c, 2]
                )
                if self._sleeve[arm] is not None:
                    bgr = sleeve_bgr(self._sleeve[arm])
                    if self._shirt_share(images[0], bgr, estimate) < 0.5:
                        self._sleeve_cue[arm] = bgr
                return
            # away from the other shoulder, in each view
            outward = tuple(float(np.sign(q[j * n, 0] - q[2 * n + 1 - j, 0])) for q in uvs)
            found = shoulder_depth_offset(
                self.track_rig,
                images,
                uv,
                outward,
                A[:, 2],
                focal * radius / A[:, 2],
                self._sleeve[arm],
                fo.sleeve_threshold,
                max_shift_px=2.5 * self._px,
            )
            if found is None:
                return
            offsets[arm] = found.offset_m
        # d(z_left - z_right) / d yaw, central difference: the shoulders are fixed in
        # the body frame, which the yaw turns (body_to_track), so no FK is needed
        eps = 0.01
        s = np.repeat(estimate[None], 2, axis=0)
        s[:, 3] += (-eps, eps)
        R, _ = body_to_track(s)
        dz = R[:, 2] @ (self._est_body["left_shoulder"] - self._est_body["right_shoulder"])
        slope = float(dz[1] - dz[0]) / (2 * eps)
        if abs(slope) < 0.1:  # turned side-on: the depths hardly tell the yaw
            return
        change = yaw_correction(offsets["left"], offsets["right"], slope)
        if abs(change) <= _MAX_YAW_CHANGE:
            self._yaw_measured.append(float(estimate[3] + change))

    def _anchored_head(self) -> np.ndarray | None:
        """Where the anchored torso puts the head's skin blob (tracking frame)."""
        if self._anchor is None:
            return None
        s = np.zeros((1, 12))
        s[0, :4] = self._anchor
        R, o = body_to_track(s)
        return R[0] @ self.head_body + o[0]

    def _update_anchor(self, estimate: np.ndarray) -> None:
        fo = self.opts.filter
        if fo.torso_anchor_s <= 0:
            return
        self._anchor_n += 1
        if self._anchor is None:
            self._anchor = estimate[:4].copy()
            return
        # a running mean at first, then an exponential average
        a = min(1.0, max(self.dt / fo.torso_anchor_s, 1.0 / self._anchor_n))
        self._anchor = (1 - a) * self._anchor + a * estimate[:4]

    def _reference_swivel(
        self, arm: str, hand_body: np.ndarray, elbow_body: np.ndarray | None
    ) -> float:
        return reference_swivel(self.body, arm, hand_body, elbow_body)

    def _fuse(
        self,
        arm: str,
        hand_track: np.ndarray,
        fraction: float,
        swivel_ref: float,
        swivel_std: float,
        blob_ratio: float | None = None,
    ) -> None:
        """Prioritized fusion: re-draw a fraction of the arm particles from the hand by IK.

        ``blob_ratio``: where on the hand's axis the hand point lies (wrist ->
        TCP units; default ``likelihood.hand_blob_ratio``).
        """
        pf = self.pf
        n = int(round(fraction * pf.n))
        if n == 0:
            return
        idx = self.rng.choice(pf.n, size=n, replace=False)
        S = pf.particles[idx]
        fo = self.opts.filter
        target = hand_track + self.rng.standard_normal((n, 3)) * fo.fusion_hand_std_m
        R, o = body_to_track(S)
        hand_b = np.einsum("pji,pj->pi", R, target - o)  # R^T (x - o)
        swivel = swivel_ref + self.rng.standard_normal(n) * swivel_std
        # out of reach (the torso estimate is a little off): the arm stretches toward the hand
        ratio = self.opts.likelihood.hand_blob_ratio if blob_ratio is None else blob_ratio
        q4, _ = arm_from_hand(self.body, arm, hand_b, swivel, ratio * self.body.tcp_distance)
        lo, hi = self.limits[ARM_SLICE[arm], 0], self.limits[ARM_SLICE[arm], 1]
        ok = np.isfinite(q4).all(axis=1)
        S[ok, ARM_SLICE[arm]] = np.clip(q4[ok], lo, hi)
        pf.particles[idx] = S

    # ------------------------------------------------------------------ init
    def _start(
        self, obs: StereoBlobs, assignment: dict[str, int], origin: np.ndarray | None = None
    ) -> None:
        """Particles round the torso under the head (or at ``origin``), arms to the hands.

        A head point 6 cm or more off the head of the torso at ``origin``
        (``_fit_start``) is no head point (``_head_off``) until the head's
        point has stayed within 6 cm of where the model puts it for 5 frames.
        """
        fo = self.opts.filter
        P = fo.particles
        head = obs.points[assignment["head"]]
        state0 = np.zeros(12)
        state0[:3] = head - self.head_at if origin is None else origin
        parts = np.tile(state0, (P, 1))
        parts[:, :3] += self.rng.standard_normal((P, 3)) * 0.02
        parts[:, 3] = self.rng.standard_normal(P) * 0.05
        parts[:, 4:] += self.rng.standard_normal((P, 8)) * 0.1
        self.pf = ParticleFilter(parts, self.limits, self.rng)
        self.ids.start(obs, assignment)
        at = None if origin is None else origin + self.head_at
        self._head_off = at is not None and bool(np.linalg.norm(at - head) > _FIT_OFF_M)
        self._head_back = 0  # frames running with the head's point near the model's head
        if self._head_off:
            # the head's blob lies off its fitted torso (merged with a board): its
            # track starts at the outline's head, so the gates look there
            self.ids.restart("head", at, float(obs.areas[assignment["head"]]))
        self._still = {
            a: _Stillness(obs.points[assignment[a]].copy()) if a in assignment else None
            for a in ARMS
        }
        for arm in ARMS:
            if arm in assignment:
                hand = obs.points[assignment[arm]]
                hb = BODY_TO_CAMERA.T @ (hand - state0[:3])
                ref = self._reference_swivel(arm, hb, None)
                self._fuse(arm, hand, 1.0, ref, 0.6)

    # ------------------------------------------------------------------ per frame
    def cues(self, left: np.ndarray, right: np.ndarray):
        """Skin blobs (static skin-coloured background removed), masks and gradient images.

        The frame's grey images are kept (``self._greys``) for the stereo depth.
        """
        o = self.opts
        blobs, masks = [], []
        for k, img in enumerate((left, right)):
            person = None if self._skin is o.skin else self._skin
            mask = skin_mask(img, o.skin, person, self._face_box(k) if person else None)
            if k == 0:
                self._raw_left_mask = mask
                if o.identity.still_again_s > 0:  # read only by that hand-over
                    self._update_skin_since_first(mask)
            mask = self._remove_static_skin(k, mask)
            blobs.append(find_blobs(mask, o.skin))
            masks.append(mask)
        self._greys = tuple(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) for img in (left, right))
        grads = [gradient_image(grey, o.gradient) for grey in self._greys]
        return tuple(blobs), tuple(masks), grads

    def _update_skin_since_first(self, mask: np.ndarray) -> None:
        """The left image's skin since the first frame, less this frame's non-skin.

        A frame without any skin (a dropout) says nothing, as for the static map.
        """
        if self._skin_since_first is None:
            self._skin_since_first = mask > 0
        elif mask.any():
            self._skin_since_first &= mask > 0

    def _remove_static_skin(self, cam: int, mask: np.ndarray) -> np.ndarray:
        """Drop pixels that have been skin-coloured for ~``static_skin_s`` without a break.

        A wooden table, a cardboard box or a poster does not move; a hand
        does.  An exponential average of "was skin" (time constant
        ``static_skin_s``), reset by any frame where the pixel is not skin,
        passes 0.95 after n = ln 0.05 / ln(1 - dt / static_skin_s) frames of
        unbroken skin (~3 ``static_skin_s``): each pixel counts its run of skin
        frames (uint16) and is background from n on.  A frame with no skin at
        all (a dropout) leaves the counts alone.  Every skin pixel of the first
        frame starts as background, except the head and hands that the
        initialisation assigns, and the person's own skin never becomes it.
        """
        o = self.opts.skin
        if o.static_skin_s <= 0:
            return mask
        a = self.dt / o.static_skin_s
        n = 1 if a >= 1 else int(np.ceil(np.log(0.05) / np.log(1.0 - a)))
        skin = mask > 0
        if self._persist[cam] is None:
            self._persist[cam] = np.where(skin, np.uint16(min(n, 65535)), np.uint16(0))
        elif skin.any():  # an image without any skin (a dropout) says nothing about the background
            c = self._persist[cam]
            np.minimum(c, 65534, out=c)
            c += 1
            c *= skin  # one frame without skin and the pixel is not background
        if cam == 0:  # the left image's, the only one the static layer looks in
            self._update_static_skin(skin, n)
        if self.pf is None:
            return mask  # not initialised yet: the head and hands are still to be found
        self._keep_person(cam)
        # a product, not a masked assignment: 40x faster on a 640 x 480 mask, same pixels
        return mask * (self._persist[cam] < n)

    def _update_static_skin(self, skin: np.ndarray, n: int) -> None:
        """Skin that was static background once stays marked while it stays skin.

        Whatever the person's kept skin (``_keep_person``) says: a hand over a
        skin-coloured box keeps the box's pixels skin, and
        ``_hands_before_static_skin`` tells the two apart by depth.
        """
        bg_skin = self._static_skin
        if bg_skin is None:
            bg_skin = self._static_skin = np.zeros(skin.shape, bool)
        elif skin.any():  # a dropout says nothing, as for the run counts
            bg_skin &= skin
        bg_skin |= skin & (self._persist[0] >= n)

    def _predicted_face(self, pred) -> tuple[np.ndarray, np.ndarray, float] | None:
        """The predicted head (3,), its left-image centre and radius (px); None behind."""
        head = pred["head"][0]
        disc = self._image_disc(self.views[0], head, self.body.lengths["head_radius"])
        return None if disc is None else (head, disc[0], disc[1])

    def _hand_pairs_off_head(self, masks, greys, pred, window) -> StereoBlobs | None:
        """Hand blob pairs with the model's head and neck cut out of the skin masks.

        A hand in front of or beside the face merges with the face's blob, and
        the merged blob pairs badly or not at all: the hand is lost exactly
        while it pours or drinks.  Where a predicted hand is near the predicted
        head in the left image, the projected head sphere and neck (the model's,
        slightly widened) are erased from both masks and the blobs that remain
        are paired again.  None where no hand is near the head.
        """
        L = self.body.lengths
        f = float(self.track_rig.left.K[0, 0])
        face = self._predicted_face(pred)
        if face is None:
            return None
        head, uv_head, r_head = face
        uv = {
            n: project_points(self.views[0], pred[n][:, None, :])[0, 0]
            for n in ("left_hand", "right_hand")
        }
        near = [
            np.linalg.norm(uv[f"{a}_hand"] - uv_head) < 2.5 * r_head
            for a in ARMS
            if np.isfinite(uv[f"{a}_hand"]).all()
        ]
        if not any(near):
            return None
        cut = []
        for cam, m in enumerate(masks):
            view = self.views[cam]
            c = {
                n: project_points(view, pred[n][:, None, :])[0, 0]
                for n in ("head", "neck", "neck_top")
            }
            if not all(np.isfinite(v).all() for v in c.values()):
                return None
            out = m.copy()
            ctr = tuple(int(round(v)) for v in c["head"])
            cv2.circle(out, ctr, int(round(1.15 * r_head)), 0, -1)
            r_neck = L["neck_radius"] * f / max(float(head[2]), 0.1)
            p0 = tuple(int(round(v)) for v in c["neck"])
            p1 = tuple(int(round(v)) for v in c["neck_top"])
            cv2.line(out, p0, p1, 0, max(1, int(round(2.6 * r_neck))))
            cut.append(out)
        bl, br = (find_blobs(m, self._skin) for m in cut)
        return self._stereo(bl, br, greys, tuple(cut), None, window)

    def _layer_without_own_blobs(self, layer: StereoBlobs, obs: StereoBlobs) -> StereoBlobs | None:
        """The face layer's points with no hand-sized whole pair within ``face_layer_defer_m``.

        Both hands in front of the neck are swept as one and their pixels
        split between them, so a hand whose own blob pairs (seed 9500
        unscrewing_05: 4 mm off) also gets a layer point 8 cm toward the other
        hand, and a track drifting toward it took it frame after frame.  A
        pair no larger than a hand (``merged_radius_h``: no face's blob) and
        at least half as large as the smaller tracked hand's blob is a hand
        seen whole; a smaller one near a hand at the face (the glass it
        holds, seed 14 pouring_03) is not.  None where no point is left.
        """
        io = self.opts.identity
        areas = [self.ids.tracks[a].area for a in ARMS if a in self.ids.tracks]
        if not areas:
            return layer
        r = obs.radius_m / self.body.height_m
        own = obs.points[(r <= io.merged_radius_h) & (obs.areas >= 0.5 * min(areas))]
        if not len(own):
            return layer
        apart = np.linalg.norm(layer.points[:, None] - own[None], axis=2).min(axis=1)
        keep = apart > io.face_layer_defer_m
        return layer.subset(keep) if keep.any() else None

    def _hands_before_face(self, masks, pred) -> StereoBlobs | None:
        """Points of tracked hands in front of the face, found by their disparity.

        For each tracked hand that the model expects near the head (2.5 head
        radii) or the neck (1.5) in the left image and at least a head radius
        + 5 cm nearer the cameras, the skin round its predicted image position
        is swept over the hand's possible depths
        (``tracking.depth_layers.nearer_layer``); both hands in one look-up
        box are swept once and the pixels split between them.  None where
        none is found.
        """
        L = self.body.lengths
        f = float(self.track_rig.left.K[0, 0])
        face = self._predicted_face(pred)
        if face is None:
            return None
        head, uv_head, r_head = face
        z_head = float(head[2])
        uv_neck = project_points(self.views[0], pred["neck"][:, None, :])[0, 0]
        far = z_head - L["head_radius"]
        looks = {}  # arm -> (image position, look-up half size, predicted depth)
        for arm in ARMS:
            if arm not in self.ids.tracks:
                continue
            hand = pred[f"{arm}_hand"][0]
            uv = project_points(self.views[0], hand[None, None, :])[0, 0]
            if not np.isfinite(uv).all():
                continue
            # the face's blob goes on down the neck: a hand in front of the chin or
            # neck merges with it as well
            on_neck = nearest_on_segment(uv_head[None], uv_neck[None], uv)[0]
            near = np.linalg.norm(uv - uv_head) <= 2.5 * r_head
            if not (near or np.linalg.norm(uv - on_neck) <= 1.5 * r_head):
                continue
            z = float(hand[2])
            if z > far - 0.05:
                continue  # beside the face, not in front of it: no depth to tell them apart
            looks[arm] = (uv, 0.6 * L["hand"] * f / max(z, 0.1), z)
        if not looks:
            return None
        groups = [[a] for a in looks]
        if len(looks) == 2:
            (ua, ha, _), (ub, hb, _) = looks.values()
            if np.abs(ua - ub).max() <= max(ha, hb):
                groups = [list(looks)]  # both hands in one box: one sweep, its pixels split
        points, areas = [], []
        for group in groups:
            uvs = np.array([looks[a][0] for a in group])
            half = max(looks[a][1] for a in group)
            zs = [looks[a][2] for a in group]
            lo, hi = uvs.min(axis=0) - half, uvs.max(axis=0) + half + 1
            depths = (max(min(zs) - 0.2, 0.3), min(max(zs) + 0.2, far - 0.05))
            # most of a hand's pixels: a few on a stripe or the face's rim that
            # happen to match nearer are no hand
            min_px = max(self._min_layer_px, int(0.3 * min(self.ids.tracks[a].area for a in group)))
            found = nearer_layer(
                self.track_rig,
                self._greys,
                masks[0],
                (lo[0], lo[1], hi[0], hi[1]),
                depths,
                z_head - 0.5 * L["head_radius"],
                min_px=min_px,
                seeds=uvs if len(group) > 1 else None,
            )
            for arm, res in zip(group, found if len(group) > 1 else [found], strict=True):
                if res is not None:
                    points.append(res[0])
                    areas.append(self.ids.tracks[arm].area)
        if not points:
            return None
        return self._layer_pieces(points, areas)

    def _layer_pieces(self, points: list[np.ndarray], areas: list[float]) -> StereoBlobs:
        """Points found by their disparity as pairs with no blobs behind them (indices -1)."""
        k = len(points)
        P, a = np.array(points), np.array(areas, float)
        f = float(self.track_rig.left.K[0, 0])
        return StereoBlobs(
            P,
            np.full(k, -1, np.intp),
            np.full(k, -1, np.intp),
            a,
            np.zeros(k),
            np.sqrt(a / np.pi) * P[:, 2] / f,
            np.ones(k),
        )

    def _hands_before_static_skin(self, pred) -> tuple[StereoBlobs, list[str]] | None:
        """Points of hands in front of skin-coloured background, found by their disparity.

        A hand held still in front of a skin-coloured box or poster is part
        of its blob and, like it, becomes static background; one that moves
        over it joins it.  The box lies behind the person, so the hand's
        pixels match the right image at a larger disparity
        (``tracking.depth_layers.nearer_layer``).  Looked for around a
        tracked hand with background skin in its look-up box (the far layer:
        from 25 cm behind the hand to 4 m), and, for an arm without a hand,
        in each region of background skin within its reach (the far layer:
        the region's own depth, where most of its pixels match, and behind:
        a poster just behind the person is within a hand's depths).  Returns
        the points and the arm each was looked for (None: none).
        """
        static = self._static_skin
        if static is None or self._raw_left_mask is None:
            return None
        L = self.body.lengths
        f = float(self.track_rig.left.K[0, 0])
        h, w = static.shape
        reach = self.body.upper_arm + self.body.forearm + self.body.tcp_distance
        behind = self.opts.identity.max_behind_torso_m
        looks = []  # (arm, box, hand depths, far depths, min px)
        for arm in ARMS:
            track = self.ids.tracks.get(arm)
            if track is not None:
                hand = pred[f"{arm}_hand"][0]
                disc = self._image_disc(self.views[0], hand, 0.6 * L["hand"])
                if disc is None:
                    continue
                (u, v), r = disc
                box = (int(u - r), int(v - r), int(u + r) + 1, int(v + r) + 1)
                min_px = max(self._min_layer_px, int(0.3 * track.area))
                x0, y0, x1, y1 = max(box[0], 0), max(box[1], 0), min(box[2], w), min(box[3], h)
                if x1 <= x0 or y1 <= y0 or static[y0:y1, x0:x1].sum() < min_px:
                    continue
                z = float(hand[2])
                looks.append((arm, box, (max(z - 0.2, 0.3), z + 0.2), (z + 0.25, 4.0), min_px))
                continue
            shoulder = pred[f"{arm}_shoulder"][0]
            box = self._disc_box(self.views[0], shoulder, reach)
            if box is None:
                continue
            x0, y0, x1, y1 = box
            z = float(shoulder[2])
            # 15 % of a hand's box (length x width) at the shoulder's depth must be
            # seen nearer: the region of background skin often holds only part of
            # the hand (seed 15 unscrewing_04: 443-455 px of it at frames 1-12,
            # where 30 % asked for 781, and the hand stayed unseen until frame 13)
            min_px = max(
                self._min_layer_px, int(0.15 * L["hand"] * 2 * L["hand_radius"] * (f / z) ** 2)
            )
            n, _, stats, _ = components(static[y0:y1, x0:x1].astype(np.uint8))
            for bx, by, bw, bh, area in stats[1:]:
                if area >= min_px:
                    box = (x0 + bx, y0 + by, x0 + bx + bw, y0 + by + bh)
                    depths = (max(z - reach, 0.3), z + behind)
                    looks.append((arm, box, depths, None, min_px))
        points, areas, arms = [], [], []
        for arm, box, depths, far, min_px in looks:
            found = nearer_layer(
                self.track_rig, self._greys, self._raw_left_mask, box, depths, far, min_px=min_px
            )
            if found is not None:
                points.append(found[0])
                areas.append(found[1])
                arms.append(arm)
        if not points:
            return None
        return self._layer_pieces(points, areas), arms

    def _initial_look(
        self, bl, br, masks, obs, images
    ) -> tuple[StereoBlobs, dict[str, int], frozenset[str]]:
        """Head and hands at (re-)initialisation, and the entities found in cut masks.

        A skin-coloured poster touching the face makes one blob with it, too
        large to be a head, so another blob is taken: where the head found is
        not head-sized, the blobs are cut where their distance transform has
        2-3 cores and the head is looked for again.  So is a head-sized one
        whose two blobs differ in area (``head_area_ratio``: a face merged
        with a box in one view).  Where no cut gives a head-sized head and the
        first was not head-sized, the blobs are cut to their inscribed discs
        (``disc_at_start``: a box behind the neck).  The hands then come from
        the whole masks (a piece of the poster is no hand), paired again where
        the new head says the person is.  Where the head found has no hand
        (or there is no head) the large blobs are split by colour
        (``colour_split_at_start``: clothes in the skin range) and head and
        hands taken from the colour that explains the most hands.  Indices of
        the returned pairs refer to ``bl``/``br``, except those of the
        entities returned as found in cut masks (their blob boxes are
        released here).
        """
        none: frozenset[str] = frozenset()
        first = obs
        obs, assignment = self._first_look(bl, br, masks, obs)
        io = self.opts.identity
        if io.colour_split_at_start and len(assignment) <= 1:
            found = self._colour_look(masks, images)
            if found is not None:
                return *found, frozenset(found[1])
        if "head" not in assignment:
            return obs, assignment, none
        sized = self._head_sized(obs, assignment["head"])
        if sized and not self._lopsided(bl, br, obs, assignment["head"]):
            return obs, assignment, none
        cut = self._cut_at_start(masks) if io.split_at_start else None
        found = None if cut is None else self._head_in(bl, br, masks, cut, io.head_radius_h)
        if found is None and io.disc_at_start and not sized:
            # no cut gave a face: the face as the merged blob's roundest part
            discs = tuple(inscribed_discs(m, _SPLIT_MIN_AREA * self._px**2) for m in masks)
            found = self._head_in(bl, br, masks, discs, io.disc_radius_h)
        if found is None and not sized and io.sized_head_look:
            # a head too small for one is a hand-sized thing: any hand for a real head beats it
            small = obs.radius_m[assignment["head"]] < io.head_radius_h[0] * self.body.height_m
            hands = 1 if small else len(assignment) - 1
            sized_look = self._sized_head_look(bl, br, masks, first, hands)
            if sized_look is not None:
                return *sized_look, none
        return (obs, assignment, none) if found is None else (*found, frozenset({"head"}))

    def _sized_head_look(
        self, bl, br, masks, first: StereoBlobs, hands: int
    ) -> tuple[StereoBlobs, dict[str, int]] | None:
        """A head-sized pair of the first look, with the hands paired where it says the person is.

        With no depth window yet, two hands at one image row can pair
        crosswise (each hand's blob with the other hand's in the other view),
        at depths that a wide or converging rig makes plausible; the real
        head then explains no hand, and a small pair elsewhere that explains
        some is taken for the head.  Each head-sized pair of equal-sized
        blobs is tried with the blobs paired again in its own depth window;
        the one that explains the most hands, and at least ``hands`` (as many
        as the head found, or one where that head is too small for a head),
        wins (the highest among equals).  None where none does.
        """
        if not self.opts.stereo.depth_window:
            return None
        best: tuple[float, StereoBlobs, dict[str, int]] | None = None
        for k in range(len(first)):
            if not self._head_sized(first, k) or self._lopsided(bl, br, first, k):
                continue
            window = self._depth_window(float(first.points[k, 2]))
            pairs = self._stereo(bl, br, self._greys, masks, None, window)
            if not len(pairs):
                continue
            j = int(np.argmin(np.linalg.norm(pairs.points - first.points[k], axis=1)))
            if np.linalg.norm(pairs.points[j] - first.points[k]) > _SAME_POINT_M:
                continue
            found = self._hands_for_head(pairs, j)
            score = len(found) - 0.1 * float(pairs.points[j, 1])
            if len(found) - 1 >= max(hands, 1) and (best is None or score > best[0]):
                best = (score, pairs, found)
        return None if best is None else best[1:]

    def _fit_start(self, bl, br, masks, grads, first, obs, assignment, from_cut):
        """The start's head checked against the torso's outline (``torso_fit_at_start``).

        Every pair of the first look that may be a head (0.02-0.12 H, as
        :func:`initial_assignment` allows) is tried: the torso is fitted
        round it (:func:`fit_torso`).  Where one candidate's outline beats the
        chosen head's by ``torso_fit_margin`` and lies 12 cm or more away,
        the head is the pair at that torso's head (within 8 cm), or a point
        there with no blob (a face merged with a board is no pair of its
        own), and the hands are those that fit it.  Otherwise the start
        stands, and its torso is the fitted one only where the head's point
        lies 6-12 cm off the fit's head, or further along its ray (the pair's
        depth is off).  Returns the pairs, the assignment,
        the entities found in cut masks and the torso's origin to start at
        (None: from the head's point, as without the fit).
        """
        io = self.opts.identity
        H = self.body.height_m
        coarse = blurred(grads, _FIT_BLUR_PX * self._px)

        def fit(p: np.ndarray, grid: np.ndarray | None = None):
            return fit_torso(self.outline, self.views, grads, coarse, p - self.head_at, grid=grid)

        head = obs.points[assignment["head"]]
        lo, hi = HEAD_CANDIDATE_RADIUS_H
        chosen = fit(head)

        def far_from(p: np.ndarray, guesses: list[np.ndarray]) -> bool:
            return all(np.linalg.norm(p - q) >= _SAME_HEAD_M for q in guesses)

        # a head candidate is tried wherever no other was; a person-sized blob only
        # where no fit runs yet
        candidates, large = [head], []
        for pairs in (first, obs):
            for p, r in zip(pairs.points, pairs.radius_m, strict=True):
                if lo * H <= r <= hi * H and far_from(p, candidates):
                    candidates.append(p)
                elif r > hi * H and io.torso_fit_large and far_from(p, candidates + large):
                    large.append(p)
        # and above the chosen head, with no pair there: where a hand was taken for
        # the face, the face (one blob with boards beside it) may be no candidate
        # (the tracking frame's y points down)
        above = [head - np.array([0.0, up, 0.0]) for up in io.torso_fit_above_m]
        # a person in skin-coloured clothes is one blob, too large for any head,
        # whose centroid lies anywhere in the torso: the dense grid round it
        guesses = [(p, None) for p in candidates[1:] + above] + [(p, DENSE) for p in large]
        best = chosen
        for p, grid in guesses:
            f = fit(p, grid)
            if f.score > best.score:
                best = f
        if np.linalg.norm(best.origin - chosen.origin) <= _FIT_APART_M:
            chosen = best  # the chosen head's torso, fitted better from a pair beside it
        at = chosen.origin + self.head_at
        gap = np.linalg.norm(at - head)
        ray = head / np.linalg.norm(head)
        on_ray = np.linalg.norm(at - ray * (at @ ray)) <= _FIT_OFF_M
        if io.torso_fit_away and best is chosen and gap > _FIT_APART_M and not on_ray:
            # the chosen head's own search found an outline far off it, and off its
            # ray (a hand taken for the face): that outline against the torso right
            # under the head decides, by the same margin as another candidate's
            under = local_outline_score(self.outline, self.views, grads, head - self.head_at)
            away = chosen.score >= under + io.torso_fit_margin
        else:
            away = best is not chosen and best.score >= chosen.score + io.torso_fit_margin
        if not away:
            # the head blob's torso stands unless the blob is off the outline's head (a
            # face merged with a box beside it centres between the two, or with one in
            # one view only: the pair's depth is off, not its ray); a fit further off
            # than a merged blob's centroid can be, and off the ray, is no fit of this head
            off = gap > _FIT_OFF_M and (gap <= _FIT_APART_M or on_ray)
            return obs, assignment, from_cut, chosen.origin if off else None
        at = best.origin + self.head_at
        whole = self._stereo(bl, br, self._greys, masks, None, self._depth_window(float(at[2])))
        gap = np.linalg.norm(whole.points - at, axis=1) if len(whole) else np.zeros(0)
        if len(gap) and gap.min() <= _FIT_NEAR_M:
            k, cut = int(np.argmin(gap)), frozenset()
        else:
            f = float(self.track_rig.left.K[0, 0])
            area = np.pi * (0.06 * H * f / at[2]) ** 2  # a head-sized disc, as seen
            whole = whole.concat(self._layer_pieces([at], [area]))
            k, cut = len(whole) - 1, frozenset({"head"})
        return whole, self._hands_for_head(whole, k), cut, best.origin

    def _colour_look(self, masks, images) -> tuple[StereoBlobs, dict[str, int]] | None:
        """Head and hands in the masks split by colour, the colour with the most hands.

        None where no large blob was split or no colour gives a head-sized
        head with a hand, and where the head was not part of a large blob in
        both views: a face of its own was no person in skin-coloured clothes
        (hands out of view at the start, a wooden table split by colour into
        hand-sized pieces).  The blobs of what is found leave the static map.
        """
        h, w = masks[0].shape
        min_area = _COLOUR_SPLIT_MIN_AREA * (w * h) / (640 * 480)
        split = colour_split(images, masks, min_area)
        if split is None:
            return None
        labels = [components(m)[1:3] for m in masks]
        # a colour's blobs end differently in the two views where the face meets the
        # hair or the collar (the face's centroids 22 px off the epipolar line on seed
        # 30 pouring_04); the depth is refined by the grey images' correlation anyway
        so = self.opts.stereo
        so = replace(so, max_epipolar_px=1.5 * so.max_epipolar_px)
        best = None
        for cut in split:
            cbl, cbr = (find_blobs(m, self.opts.skin) for m in cut)
            cobs = self._stereo(cbl, cbr, self._greys, cut, None, None, so)
            cobs, cassign = self._first_look(cbl, cbr, cut, cobs, so)
            if "head" not in cassign or len(cassign) < 2:
                continue
            if not self._head_sized(cobs, cassign["head"]):
                continue
            head = cassign["head"]
            inside = True
            for (lab, stats), b, k in zip(
                labels, (cbl, cbr), (cobs.left_index[head], cobs.right_index[head]), strict=True
            ):
                if k >= 0:
                    inside &= in_large_blob(lab, stats, b.centroids[k], min_area)
            if not inside:
                continue
            # the most hands; among equals the highest head (y is down), as at the first look
            score = len(cassign) - 0.1 * cobs.points[head, 1]
            if best is None or score > best[0]:
                best = (score, (cbl, cbr), cobs, cassign)
        if best is None:
            return None
        self._release_blobs(best[1], best[2], best[3])
        return best[2], best[3]

    def _head_in(
        self, bl, br, masks, cut, radius_h: tuple[float, float]
    ) -> tuple[StereoBlobs, dict[str, int]] | None:
        """The head found in cut-up masks, with the hands for it from the whole masks (None: none)."""
        cbl, cbr = (find_blobs(m, self.opts.skin) for m in cut)
        cobs, cassign = self._first_look(
            cbl, cbr, cut, self._stereo(cbl, cbr, self._greys, cut, None, None)
        )
        if "head" not in cassign or not self._head_sized(cobs, cassign["head"], radius_h):
            return None
        head_pair = cobs.subset(np.arange(len(cobs)) == cassign["head"])
        self._release_blobs((cbl, cbr), head_pair, {"head": 0})
        window = self._depth_window(float(head_pair.points[0, 2]))
        whole = self._stereo(bl, br, self._greys, masks, None, window)
        obs = whole.concat(head_pair)
        return obs, self._hands_for_head(obs, len(whole))

    def _hands_in_person_skin(
        self,
        person_masks: tuple[np.ndarray, np.ndarray],
        obs: StereoBlobs,
        assignment: dict[str, int],
        missing: list[str],
    ) -> tuple[StereoBlobs, dict[str, int]] | None:
        """Hands the first look missed, looked for again in this person's skin colours.

        The first frame is segmented with the default skin range: a hand
        touching a skin-coloured box is one blob with it, too large for a
        hand, and, not picked, all of it starts as static background, so the
        hand stays unseen until the static layer finds it.  Once the face
        has given the person's own colours the box often drops out and the
        hand is a blob of its own: the missing hands are taken from pairs of
        those (on their side of the head, within reach, not behind, as at the
        first look, and 12 cm or more from the hands found), and their blobs
        leave the static map.  Returns the pairs with the new ones appended
        and the assignment (None: none found).
        """
        o = self.opts
        person_blobs = [find_blobs(m, o.skin) for m in person_masks]
        head = obs.subset(np.arange(len(obs)) == assignment["head"])
        window = self._depth_window(float(head.points[0, 2]))
        pairs = self._stereo(*person_blobs, self._greys, person_masks, None, window)
        found = self._hands_for_head(pairs.concat(head), len(pairs))
        taken = [obs.points[assignment[a]] for a in ARMS if a in assignment and a not in missing]
        new = {}
        for arm in missing:
            k = found.get(arm)
            if k is None:
                continue
            if any(np.linalg.norm(pairs.points[k] - p) < o.identity.acquire_apart_m for p in taken):
                continue
            if arm in assignment and pairs.radius_m[k] < self._speck_m:
                continue  # a speck again: the first look's stays
            new[arm] = k
        if not new:
            return None
        self._release_blobs(tuple(person_blobs), pairs, new, person_masks)
        return _with_new_hands(obs, assignment, pairs, new)

    def _hands_cut_by_edges(
        self, masks: tuple[np.ndarray, np.ndarray], obs: StereoBlobs, assignment: dict[str, int]
    ) -> tuple[StereoBlobs, dict[str, int]] | None:
        """Start hands merged with skin-coloured background, cut out of it along the grey edges.

        A hand resting in front of a skin-coloured board is one blob with it
        in both views: larger than a hand (``merged_radius_h``), its centroid
        between the two and its pair's depth toward the board's, or too
        large to be taken at all (a speck or nothing is).  The hand's outline
        is an edge in the grey image, so cut along the edges inside the
        large blobs (``merged.cut_along_edges``) the hand is a piece of its
        own in each view.  A merged hand becomes the nearest hand-sized piece
        paired within its blob in both views and not behind it (the board is
        behind the person); a missing hand (or a speck) the piece the first
        look's rules take.  The arms found are marked in ``self._edge_cut``
        (:meth:`_hand_pairs_edge_cut` goes on cutting for them).  Returns the
        pairs with the new ones appended and the assignment (None: none found).
        """
        io = self.opts.identity
        H = self.body.height_m
        big = io.merged_radius_h * H
        merged = [a for a in ARMS if a in assignment and obs.radius_m[assignment[a]] > big]
        missing = [
            a for a in ARMS if a not in assignment or obs.radius_m[assignment[a]] < self._speck_m
        ]
        if not merged and not missing:
            return None
        head = assignment["head"]
        head_z = float(obs.points[head, 2])
        f = float(self.track_rig.left.K[0, 0])
        min_area = np.pi * (big * f / head_z) ** 2  # larger than a hand at the person's depth
        cuts = [
            cut_along_edges(m, g, min_area, io.edge_step)
            for m, g in zip(masks, self._greys, strict=True)
        ]
        if all(c is None for c in cuts):
            return None
        cut = tuple(m if c is None else c[0] for m, c in zip(masks, cuts, strict=True))
        cbl, cbr = (find_blobs(m, self.opts.skin) for m in cut)
        pairs = self._stereo(cbl, cbr, self._greys, cut, None, self._depth_window(head_z))
        if not len(pairs):
            return None
        # each pair's blob centroid per view (NaN: a one-view pair), and whether both
        # lie in a blob that was cut (a piece, not a blob that was whole anyway)
        uv, piece = [], np.ones(len(pairs), bool)
        for b, index, c in ((cbl, pairs.left_index, cuts[0]), (cbr, pairs.right_index, cuts[1])):
            at = np.full((len(pairs), 2), np.nan)
            ok = index >= 0
            at[ok] = b.centroids[index[ok]]
            uv.append(at)
            piece &= ok & (c is not None)
            if c is not None:
                h, w = c[1].shape
                px = np.round(np.nan_to_num(at)).astype(int)
                inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
                piece &= inside & c[1][np.clip(px[:, 1], 0, h - 1), np.clip(px[:, 0], 0, w - 1)]
        sized = (
            piece
            & (pairs.radius_m >= max(HAND_RADIUS_H[0] * H, self._speck_m))
            & (pairs.radius_m <= big)
            & (pairs.elongation <= io.max_hand_elongation)
        )
        taken = {a: obs.points[assignment[a]] for a in ARMS if a in assignment}

        def apart(arm: str) -> np.ndarray:
            """(K,) whether each pair lies clear of the other hands' points."""
            ok = np.ones(len(pairs), bool)
            for a, p in taken.items():
                if a != arm:
                    ok &= np.linalg.norm(pairs.points - p, axis=1) >= io.acquire_apart_m
            return ok

        new: dict[str, int] = {}
        for arm in merged:
            k = assignment[arm]
            old = obs.points[k]
            within = np.ones(len(pairs), bool)
            for cam, view in enumerate(self.views):
                # within 1.5 merged-blob radii of the merged pair, as seen
                disc = self._image_disc(view, old, 1.5 * float(obs.radius_m[k]))
                if disc is None:
                    within[:] = False
                    break
                within &= np.linalg.norm(uv[cam] - disc[0][None], axis=1) <= disc[1]
            ok = np.flatnonzero(sized & within & apart(arm) & (pairs.points[:, 2] <= old[2] + 0.02))
            if len(ok):
                new[arm] = int(ok[np.argmin(pairs.points[ok, 2])])
        idx = np.flatnonzero(sized)
        if missing and len(idx):
            found = self._hands_for_head(
                pairs.subset(idx).concat(obs.subset(np.arange(len(obs)) == head)), len(idx)
            )
            for arm in missing:
                if arm in found and apart(arm)[idx[found[arm]]]:
                    new[arm] = int(idx[found[arm]])
        if not new:
            return None
        self._release_blobs((cbl, cbr), pairs, new)
        for arm in new:
            self._edge_cut[arm] = True
        return _with_new_hands(obs, assignment, pairs, new)

    def _hands_for_head(self, obs: StereoBlobs, head: int) -> dict[str, int]:
        """The head plus the hands that fit it, as a start takes them (``start_hand_radius_h``)."""
        io = self.opts.identity
        H = self.body.height_m
        return hands_for_head(obs, head, H, io.max_hand_elongation, io.start_hand_radius_h)

    def _first_look(self, bl, br, masks, obs, so=None) -> tuple[StereoBlobs, dict[str, int]]:
        """Head and hands with no history; paired again where the head says the person is."""
        cap = self.opts.identity.start_hand_radius_h
        assignment = initial_assignment(obs, self.body.height_m, max_hand_radius_h=cap)
        if "head" in assignment and self.opts.stereo.depth_window:
            window = self._depth_window(float(obs.points[assignment["head"], 2]))
            obs = self._stereo(bl, br, self._greys, masks, None, window, so)
            assignment = initial_assignment(obs, self.body.height_m, max_hand_radius_h=cap)
        return obs, assignment

    @property
    def _min_layer_px(self) -> int:
        """The fewest pixels a depth layer needs to be a hand's (20 at 640 px wide)."""
        return int(20 * self._px**2)

    @property
    def _speck_m(self) -> float:
        """The radius (m) under which a point is a speck, not a hand (``speck_radius_h`` H)."""
        return self.opts.identity.speck_radius_h * self.body.height_m

    def _head_sized(
        self, obs: StereoBlobs, k: int, radius_h: tuple[float, float] | None = None
    ) -> bool:
        """Whether pair k has the size of a face with neck (0.057-0.075 H on the tuning renders)."""
        lo, hi = radius_h or self.opts.identity.head_radius_h
        return lo <= obs.radius_m[k] / self.body.height_m <= hi

    def _lopsided(self, bl: Blobs, br: Blobs, obs: StereoBlobs, k: int) -> bool:
        """Whether pair k's blobs differ in area by more than ``head_area_ratio``."""
        limit = self.opts.identity.head_area_ratio
        if limit <= 0:
            return False
        a, b = bl.areas[obs.left_index[k]], br.areas[obs.right_index[k]]
        return max(a, b) > limit * min(a, b)

    def _cut_at_start(self, masks) -> tuple[np.ndarray, np.ndarray] | None:
        """Both masks with every large blob of 2-3 distance-transform cores cut (None: no cut)."""
        cut = [
            split_touching(
                m,
                (0, 0, m.shape[1], m.shape[0]),
                _SPLIT_MIN_AREA * self._px**2,
                _START_FRACTIONS,
                0.03,
                3,
                int(100 * self._px**2),
            )
            for m in masks
        ]
        if all(c is None for c in cut):
            return None
        return tuple(m if c is None else c for m, c in zip(masks, cut, strict=True))

    def _add_pieces(
        self, obs, split, candidates, acquire, model_pred, exclude_cut=False, n_whole=None
    ):
        """``obs`` with the pairs of cut-up blobs added, and who may take them.

        A piece (of a blob with the face cut out, or of two touching hands
        cut apart) is only for a hand being tracked and within
        ``split_near_m`` of where the model expects it: a fragment is no hand
        to start a track on, and a face remnant within a hand's gate is no hand.
        With ``exclude_cut`` no hand may take a blob that was cut up; only the
        first ``n_whole`` points of ``obs`` (all by default) are whole blobs
        (pieces added before have no twin among these pieces and were not cut).
        """
        cut = np.zeros(len(obs), bool)
        if split is not None and len(split) and len(obs):
            # a blob that was not cut is in both sets: keep only the new pieces
            gap = np.linalg.norm(split.points[:, None] - obs.points[None], axis=2)
            cut = gap.min(axis=0) > _SAME_POINT_M
            if n_whole is not None:
                cut[n_whole:] = False
            split = split.subset(gap.min(axis=1) > _SAME_POINT_M)
        if split is None or not len(split):
            return obs, candidates
        n_full = len(obs)
        old = candidates
        obs = obs.concat(split)
        full = np.arange(len(obs)) < n_full
        candidates = {}
        for n in ENTITIES:
            prev = full.copy()
            if old is not None:
                prev[:n_full] = old[n]
                prev[n_full:] = False
            candidates[n] = prev
        for arm in ARMS:
            if exclude_cut:
                candidates[arm][:n_full] &= ~cut
            if arm in self.ids.tracks:
                near = np.linalg.norm(obs.points - model_pred[arm], axis=1)
                candidates[arm] |= ~full & (near <= self.opts.identity.split_near_m)
        for arm in acquire:
            if arm != "head":
                c, rad, own = acquire[arm]
                acquire[arm] = (c, rad, np.concatenate([own, np.zeros(len(split), bool)]))
        return obs, candidates

    def _add_static_pieces(self, obs, points, arms, candidates, acquire, model_pred, n_whole):
        """``obs`` with the points of :meth:`_hands_before_static_skin` added.

        A point for an arm without a hand may start its track (a hand there
        is no fragment: most of its pixels stand out in depth); one for a
        tracked hand follows :meth:`_add_pieces`.  A point within
        ``_SAME_POINT_M`` of a blob pair's is that pair and is left out here,
        before :meth:`_add_pieces` would, so that ``arms`` keeps up.
        """
        arms = np.array(arms)
        if len(obs):
            gap = np.linalg.norm(points.points[:, None] - obs.points[None], axis=2).min(axis=1)
            keep = gap > _SAME_POINT_M
            points, arms = points.subset(keep), arms[keep]
        if not len(points):
            return obs, candidates
        n_before = len(obs)
        obs, candidates = self._add_pieces(
            obs, points, candidates, acquire, model_pred, False, n_whole
        )
        new = np.arange(len(obs)) >= n_before
        for arm in ARMS:
            if arm in acquire:
                c, rad, own = acquire[arm]
                own = own.copy()
                own[new] = arms == arm
                acquire[arm] = (c, rad, own)
                candidates[arm][new] = arms == arm
        return obs, candidates

    def _hand_pairs_split(self, masks, greys, pred, window) -> StereoBlobs | None:
        """Blob pairs with touching hands' blob cut into its two hands (``tracking.merged``).

        Only where both hands are tracked and the model expects them within
        ``2 touch_m`` of each other; None otherwise or where nothing was cut.
        """
        io = self.opts.identity
        if not all(a in self.ids.tracks for a in ARMS):
            return None
        hands = np.stack([pred["left_hand"][0], pred["right_hand"][0]])
        if not np.isfinite(hands).all() or np.linalg.norm(hands[0] - hands[1]) > 2 * io.touch_m:
            return None
        min_area = io.merge_area_ratio * min(self.ids.tracks[a].area for a in ARMS)
        f = float(self.track_rig.left.K[0, 0])
        margin = 0.15 * f / max(float(hands[:, 2].min()), 0.1)
        cut, any_cut = [], False
        for cam, m in enumerate(masks):
            uv = project_points(self.views[cam], hands[:, None, :])[:, 0]
            if not np.isfinite(uv).all():
                return None
            lo, hi = uv.min(axis=0) - margin, uv.max(axis=0) + margin
            out = split_touching(m, (lo[0], lo[1], hi[0] + 1, hi[1] + 1), min_area)
            any_cut |= out is not None
            cut.append(m if out is None else out)
        if not any_cut:
            return None
        bl, br = (find_blobs(m, self._skin) for m in cut)
        return self._stereo(bl, br, greys, tuple(cut), None, window)

    def _hand_pairs_edge_cut(self, masks, greys, pred, window) -> StereoBlobs | None:
        """Blob pairs with the blob round a start hand merged with a board cut along its edges.

        For the arms :meth:`_hands_cut_by_edges` found, while the hand rests
        where it started (``_still``; a moving hand's pieces pair at wrong
        depths as the cut differs between the views) and while it lies in a
        blob larger than a hand: the masks within two hand lengths of the
        predicted hand are cut as at the start.  An arm whose hand moved or
        left the large blob is done with.  None where nothing was cut.
        """
        io = self.opts.identity
        f = float(self.track_rig.left.K[0, 0])
        cut, any_cut = list(masks), False
        for arm in ARMS:
            if not self._edge_cut[arm]:
                continue
            still = self._still.get(arm)
            if arm not in self.ids.tracks or still is None or still.again:
                self._edge_cut[arm] = False
                continue
            hand = pred[f"{arm}_hand"][0]
            z = max(float(hand[2]), 0.1)
            min_area = np.pi * (io.merged_radius_h * self.body.height_m * f / z) ** 2
            merged_here = False
            for cam, view in enumerate(self.views):
                box = self._disc_box(view, hand, 2.0 * self.body.lengths["hand"])
                if box is None:
                    continue
                x0, y0, x1, y1 = box
                if x1 - x0 < 3 or y1 - y0 < 3:
                    continue
                out = cut_along_edges(
                    cut[cam][y0:y1, x0:x1], greys[cam][y0:y1, x0:x1], min_area, io.edge_step
                )
                if out is None:
                    continue
                merged_here |= cam == 0
                if cut[cam] is masks[cam]:
                    cut[cam] = masks[cam].copy()
                cut[cam][y0:y1, x0:x1] = out[0]
                any_cut = True
            if not merged_here:
                self._edge_cut[arm] = False  # the hand left what it was merged with
        if not any_cut:
            return None
        bl, br = (find_blobs(m, self._skin) for m in cut)
        return self._stereo(bl, br, greys, tuple(cut), None, window)

    def _still_handover(self, obs, observed, allowed) -> None:
        """Hand a track that has not moved since the start over to a moving hand (in place).

        The start can take a hand-sized piece of skin-coloured background for
        a hand (a board cut in two by the arm); every other skin pixel of the
        first frame, the real hand's too, starts as static background, and the
        track keeps to the piece, which never moves.  Once the real hand moves
        it is a blob on fresh pixels: a free, compact, hand-sized point on the
        arm's side within reach, off the static skin and 12 cm or more from the
        points taken.  Seen ``handover_frames`` frames running, it gets the track.

        With ``still_again_s``, a track that moved and came to rest again is
        handed over too (the start's point of a hand merged with a board
        drifts onto the board), but only where half or more of the skin at
        its point has been skin since the first frame (a hand come to rest
        is on pixels it moved onto) and to a point 15 cm or more in front of
        it in the body frame (skin-coloured background is behind the person).
        With ``still_front_m``, a track still since the start also takes a point
        on static skin that far in front of it: the real hand, still itself, is
        static skin, and the board the start took lies behind it.
        """
        io = self.opts.identity
        again = io.still_again_s > 0
        # hand-sized as at the start (blobs.hands_for_head), and no speck
        H = self.body.height_m
        lo, hi = HAND_RADIUS_H
        r_min, r_max = max(lo * H, self._speck_m), hi * H
        # the body frame's forward axis: skin-coloured background lies behind the person
        forward = body_to_track(self.prev_estimates[-1][None])[0][0][:, 0]
        for arm in ARMS:
            st = self._still[arm]
            if arm not in self.ids.tracks:
                self._still[arm] = None
                continue
            if observed[arm] is None:
                continue
            if st is None:
                if not again:
                    continue
                st = self._still[arm] = _Stillness(observed[arm].copy(), again=True)
            if np.linalg.norm(observed[arm] - st.start) > io.still_m:
                # it moved: a hand (or, with still_again_s, a point that may come to rest)
                self._still[arm] = _Stillness(observed[arm].copy(), again=True) if again else None
                continue
            st.frames += 1
            need = int(round((io.still_again_s if st.again else io.still_handover_s) / self.dt))
            if st.frames < need or not len(obs):
                continue
            if st.again:
                # a hand come to rest is on pixels it moved onto; a board has
                # been skin since the first frame
                skin = self._share(self._raw_left_mask, st.start, self.hand_radius)
                old = self._share(self._skin_since_first, st.start, self.hand_radius)
                if old < 0.5 * skin or skin == 0.0:
                    continue
            ok = (obs.radius_m >= r_min) & (obs.radius_m <= r_max)
            ok &= obs.elongation <= io.max_hand_elongation
            ok &= self._own_side(obs.points, arm)
            if observed["head"] is not None:  # and on its side of the head, as at the start
                sign = 1.0 if arm == "left" else -1.0
                ok &= sign * (obs.points[:, 0] - observed["head"][0]) >= 0.0
            c, rad, zmax = allowed[arm]
            ok &= (np.linalg.norm(obs.points - c, axis=1) <= rad) & (obs.points[:, 2] <= zmax)
            # apart in each view too: a second pairing of a taken hand's blob lies
            # 20 cm off in depth but on that hand in one image
            uvs = [project_points(view, obs.points[:, None, :])[:, 0] for view in self.views]
            for p in observed.values():
                if p is None:
                    continue
                ok &= np.linalg.norm(obs.points - p, axis=1) >= io.acquire_apart_m
                for view, uv in zip(self.views, uvs, strict=True):
                    disc = self._image_disc(view, p, io.acquire_apart_m)
                    if disc is not None:
                        ok &= ~(np.linalg.norm(uv - disc[0], axis=1) < disc[1])
            if st.again:
                # skin-coloured background lies behind the person: the real hand
                # of a track come to rest on it is in front of it
                ok &= (obs.points - st.start) @ forward >= _AGAIN_FORWARD_M
            share = np.ones(len(obs))
            for k in np.flatnonzero(ok):
                share[k] = self._static_share(obs.points[k], obs.radius_m[k])
            fresh = share < 0.25
            if not st.again and io.still_front_m > 0:
                # a still hand is static skin itself; the board the start took
                # lies behind it
                fresh |= (obs.points - st.start) @ forward >= io.still_front_m
            ok &= fresh
            if st.candidate is not None:  # the same thing as last frame's, not a flicker
                ok &= np.linalg.norm(obs.points - st.candidate, axis=1) <= 0.1
            if not ok.any():
                st.seen, st.candidate = 0, None
                continue
            # the freshest skin (a moving hand), the largest among equals
            idx = np.flatnonzero(ok)
            k = int(idx[np.lexsort((-obs.areas[idx], np.round(share[idx], 1)))[0]])
            st.seen, st.candidate = st.seen + 1, obs.points[k].copy()
            if st.seen < io.handover_frames:
                continue
            self.ids.restart(arm, obs.points[k], obs.areas[k])
            observed[arm] = obs.points[k].copy()
            self.missing_hand[arm] = max(self.missing_hand[arm], 4)  # fused as a hand found again
            self._still[arm] = None

    def _static_share(self, X: np.ndarray, r_m: float) -> float:
        """The share of static skin in the left image within half the radius of point X."""
        return self._share(self._static_skin, X, 0.5 * r_m)

    def _share(self, left_map: np.ndarray | None, X: np.ndarray, r_m: float) -> float:
        """The share of set pixels (bool, or a 0/255 mask) in a left-image map within
        radius r_m (m) of point X (0: no map, or X not in view)."""
        if left_map is None:
            return 0.0
        box = self._disc_box(self.views[0], X, r_m)
        if box is None:
            return 0.0
        x0, y0, x1, y1 = box
        return float((left_map[y0:y1, x0:x1] > 0).mean())

    def _own_side(self, points: np.ndarray, arm: str) -> np.ndarray:
        """(K,) whether points (K, 3) lie on the arm's side of the estimated body (10 cm slack)."""
        R, o = body_to_track(self.prev_estimates[-1][None])
        side_y = (points - o[0]) @ R[0][:, 1]  # body-frame y
        return side_y > -0.1 if arm == "left" else side_y < 0.1

    def _gated_head(self, head: np.ndarray | None, predicted: np.ndarray) -> np.ndarray | None:
        """The head's point, or None where it is not the head.

        Dropped beyond ``head_anchor_gate_m`` of where the anchored torso puts
        the head blob (a hand, the held object or a merge), and, after a start
        whose head blob lay off the fitted torso (``_head_off``), until it has
        stayed within ``_FIT_OFF_M`` of the model's head for
        ``_HEAD_BACK_FRAMES`` frames: the filtered point passes the model's
        head on its way to the merged blob.
        """
        if head is None:
            return None
        gate = self.opts.filter.head_anchor_gate_m
        anchored = self._anchored_head()
        if gate > 0 and anchored is not None and np.linalg.norm(head - anchored) > gate:
            return None
        if self._head_off:
            near = np.linalg.norm(head - predicted) <= _FIT_OFF_M
            self._head_back = self._head_back + 1 if near else 0
            if self._head_back < _HEAD_BACK_FRAMES:
                return None  # its blob still holds the board beside the face
            self._head_off = False
        return head

    def _hand_boxes(self, pred: dict[str, np.ndarray] | None) -> list[tuple | None]:
        """Per camera, the image box where the skin-region cue can be asked (None: all)."""
        if pred is None:
            return [None, None]
        # the cap, and the particles' spread and more
        margin = self.opts.likelihood.region_cap_px + 120.0 * self._px
        out = []
        for view in self.views:
            X = np.stack([pred["left_hand"][0], pred["right_hand"][0]])
            uv = project_points(view, X)
            if not np.isfinite(uv).all():
                out.append(None)
                continue
            lo, hi = uv.min(axis=0) - margin, uv.max(axis=0) + margin
            out.append((int(lo[0]), int(lo[1]), int(hi[0]) + 1, int(hi[1]) + 1))
        return out

    def _image_disc(
        self, view: ViewGeometry, X: np.ndarray, r_m: float
    ) -> tuple[np.ndarray, float] | None:
        """Pixel centre and radius of a ball at X (3,), tracking frame, radius r_m; None behind."""
        uv = project_points(view, X[None, None, :])[0, 0]
        if not np.isfinite(uv).all():
            return None
        return uv, r_m * float(self.track_rig.left.K[0, 0]) / max(float(X[2]), 0.1)

    def _disc_box(
        self, view: ViewGeometry, X: np.ndarray, r_m: float
    ) -> tuple[int, int, int, int] | None:
        """The image box (x0, y0, x1, y1) round the ball's disc, clipped; None behind or outside."""
        disc = self._image_disc(view, X, r_m)
        if disc is None:
            return None
        (u, v), r = disc
        w, h = view.camera.size
        x0, x1 = max(int(u - r), 0), min(int(u + r) + 1, w)
        y0, y1 = max(int(v - r), 0), min(int(v + r) + 1, h)
        return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None

    def _face_box(self, cam: int) -> tuple[int, int, int, int] | None:
        """Image box (x0, y0, x1, y1) around the estimated head and neck in one camera."""
        pts = self._prev_points
        if pts is None:
            return None
        disc = self._image_disc(
            self.views[cam], pts["head"][0], 1.6 * self.body.lengths["head_radius"]
        )
        if disc is None:
            return None
        (u, v), r = disc
        return int(u - r), int(v - r), int(u + r) + 1, int(v + 1.8 * r) + 1

    def _keep_person(self, cam: int) -> None:
        """The person's own skin never becomes background: a standing person's face
        (and a hand held still) is skin without a break for as long as they stay."""
        pts = self._prev_points
        if pts is None:
            return
        p = self._persist[cam]
        for name, r_m in (("head", 0.16), ("left_hand", 0.12), ("right_hand", 0.12)):
            box = self._disc_box(self.views[cam], pts[name][0], r_m)
            if box is not None:
                x0, y0, x1, y1 = box
                p[y0:y1, x0:x1] = 0.0

    def _release_blobs(
        self,
        blobs: tuple[Blobs, Blobs],
        obs: StereoBlobs,
        assignment: dict[str, int],
        person_masks: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Un-mark as background the image boxes of the blobs the initialisation assigned.

        With ``person_masks`` (each view's skin in the person's own colours)
        only their pixels: a hand's blob merged with a skin-coloured box holds
        part of the box, which would otherwise be the hand's skin from then
        on, and, kept as the person's near the estimated hand, pull it onto
        the box frame by frame.
        """
        for cam, (b, index) in enumerate(((blobs[0], obs.left_index), (blobs[1], obs.right_index))):
            p = self._persist[cam]
            if p is None:
                continue
            bg_skin = self._static_skin if cam == 0 else None
            for k in assignment.values():
                if index[k] < 0:  # a one-view pair: no blob of its own in this view
                    continue
                x, y, w, h = b.boxes[index[k]]
                around = slice(max(0, y - 4), y + h + 4), slice(max(0, x - 4), x + w + 4)
                sel = slice(None) if person_masks is None else person_masks[cam][around] > 0
                p[around][sel] = 0
                if bg_skin is not None:
                    bg_skin[around][sel] = False

    def step(self, index: int, t: float, left: np.ndarray, right: np.ndarray) -> FrameResult:
        """Track one frame pair."""
        for img, cam, side in ((left, self.rig.left, "left"), (right, self.rig.right, "right")):
            if (img.shape[1], img.shape[0]) != cam.size:
                raise FrameSizeError(
                    f"{side} frame {index} is {img.shape[1]}x{img.shape[0]}, "
                    f"the calibration says {cam.size[0]}x{cam.size[1]}"
                )
        fo = self.opts.filter
        hands_gone = min(self.missing_hand.values()) > fo.reinit_after // 3
        head_gone = self.missing_head > fo.reinit_after and (
            hands_gone or not fo.reinit_needs_hands_lost
        )
        if self.pf is not None and (head_gone or self._lost > fo.reinit_after):
            # the head (or everything) was gone too long: start again from the blobs
            self.pf = None
            self._anchor, self._anchor_n = None, 0
            self._skin = self.opts.skin
            self.prev_estimates = []
            self.ids = IdentityTracker(self.dt, self.opts.identity)
            self.missing_head = self._lost = 0
            self.missing_hand = dict.fromkeys(ARMS, 0)
            self._sleeve, self._yaw_measured = dict.fromkeys(ARMS), []
            self._sleeve_cue = dict.fromkeys(ARMS)
        t0 = _time.perf_counter()
        # the last estimate's body points, for the cues that look where the person was
        self._prev_points = (
            self.model_points(self.prev_estimates[-1][None]) if self.prev_estimates else None
        )
        (bl, br), masks, grads = self.cues(left, right)
        model_pred: dict[str, np.ndarray] = {}
        velocity = np.zeros(12)
        if self.pf is not None:
            est = self.prev_estimates[-1]
            if len(self.prev_estimates) > 1:
                velocity = fo.velocity_damping * (est - self.prev_estimates[-2])
                if not fo.torso_velocity:
                    velocity[:4] = 0.0
            pred = self.model_points((est + velocity)[None])
            model_pred = {
                "head": pred["head_blob"][0],
                "left": pred["left_hand"][0],
                "right": pred["right_hand"][0],
            }
        self.ids.predict()
        expected = np.array(list(model_pred.values())) if model_pred else None
        so = self.opts.stereo
        window = None
        if self.pf is not None and so.depth_window:
            window = self._depth_window(float(self.prev_estimates[-1][2]))
        obs = self._stereo(bl, br, self._greys, masks, expected, window)
        started_now = False
        if self.pf is None:
            self._edge_cut = dict.fromkeys(ARMS, False)
            first = obs
            obs, assignment, from_cut = self._initial_look(bl, br, masks, obs, (left, right))
            if "head" not in assignment:
                self.timers.add("cues", t0)
                return self._empty_result(index, t, (bl, br), obs, masks)
            origin = None
            if self.opts.identity.torso_fit_at_start:
                obs, assignment, from_cut, origin = self._fit_start(
                    bl, br, masks, grads, first, obs, assignment, from_cut
                )
            self._start(obs, assignment, origin)
            whole = {n: k for n, k in assignment.items() if n not in from_cut}
            person_masks = None
            if self.opts.skin.person:
                self._skin = self._learn_person_skin(left, masks[0])
                if self._skin is not self.opts.skin:
                    person_masks = tuple(
                        skin_mask(img, self.opts.skin, self._skin, self._face_box(k))
                        for k, img in enumerate((left, right))
                    )
            io = self.opts.identity
            released_in = person_masks if io.release_person_skin else None
            self._release_blobs((bl, br), obs, whole, released_in)
            # a speck taken for a hand at the first look (the real hands inside a
            # blob of clothes in IVT's range) is looked for again as a missing one
            speck = self._speck_m if io.person_look_specks else 0.0
            missing = [
                a for a in ARMS if a not in assignment or obs.radius_m[assignment[a]] < speck
            ]
            if person_masks is not None and missing and io.person_skin_look:
                more = self._hands_in_person_skin(person_masks, obs, assignment, missing)
                if more is not None:
                    obs, assignment = more
                    self._start(obs, assignment, origin)
            if io.edge_cut_at_start:
                more = self._hands_cut_by_edges(masks, obs, assignment)
                if more is not None:
                    obs, assignment = more
                    self._start(obs, assignment, origin)
            if self.start_doubt is None:  # the first start only, not a re-initialisation
                big = io.start_check_radius_h * self.body.height_m
                self.start_doubt = any(
                    obs.radius_m[assignment[a]] > big for a in ARMS if a in assignment
                )
            observed = {
                n: obs.points[k].copy() if n in assignment else None
                for n, k in [(n, assignment.get(n)) for n in ("head", "left", "right")]
            }
            started_now = True
        else:
            acquire = {}
            for arm in ARMS:
                if arm not in self.ids.tracks:
                    # a lost hand is looked for anywhere within reach (the allowed
                    # ball below), the nearest to where the model expects it first;
                    # a new track starts on its own side of the body and on a
                    # compact blob (not the edge of a skin-coloured poster)
                    own_side = self._own_side(obs.points, arm)
                    compact = obs.elongation <= self.opts.identity.max_hand_elongation
                    # the longer the arm went unseen, the less the model knows where it is
                    radius = min(self.opts.identity.acquire_m + 0.05 * self.missing_hand[arm], 1.2)
                    acquire[arm] = (
                        model_pred[arm],
                        radius,
                        own_side & compact,
                    )
            if "head" not in self.ids.tracks:
                # a lost head: the longer it is gone, the further the torso may have drifted
                radius = min(0.4 + 0.005 * self.missing_head, 0.5)
                acquire["head"] = (model_pred["head"], radius, None)
            reach = self.body.upper_arm + self.body.forearm + self.body.tcp_distance
            # hands are within reach of their shoulder and not behind the torso
            behind = self.opts.identity.max_behind_torso_m
            allowed = {
                a: (
                    self._est_points[f"{a}_shoulder"],
                    1.05 * reach + 0.05,
                    self._est_points[f"{a}_shoulder"][2] + behind,
                )
                for a in ARMS
            }
            allowed["head"] = (model_pred["head"], max(0.3, acquire.get("head", (0, 0))[1]), np.inf)
            H = self.body.height_m
            sizes = {a: (0.006 * H, 0.06 * H) for a in ARMS}
            sizes["head"] = (0.025 * H, 0.15 * H)
            candidates = None
            # (pieces, whether the blobs they were cut from are no hand's, their depth noise)
            pieces = []
            io = self.opts.identity
            layer = None
            if io.face_layer != "off":
                layer = self._hands_before_face(masks, pred)
            if io.split_head:
                split = self._hand_pairs_off_head(masks, self._greys, pred, window)
                if split is not None and layer is not None and io.face_layer == "replace":
                    apart = np.linalg.norm(split.points[:, None] - layer.points[None], axis=2)
                    split = split.subset(apart.min(axis=1) > io.split_near_m)
                pieces.append((split, False, io.face_piece_depth_noise_m))
            if layer is not None and io.face_layer_defer_m > 0:
                layer = self._layer_without_own_blobs(layer, obs)
            if layer is not None:
                pieces.append((layer, False, io.depth_noise_m))
            if io.split_touching:
                split = self._hand_pairs_split(masks, self._greys, pred, window)
                pieces.append((split, True, io.depth_noise_m))
            if any(self._edge_cut.values()):
                split = self._hand_pairs_edge_cut(masks, self._greys, pred, window)
                pieces.append((split, True, io.depth_noise_m))
            depth_noise = np.full(len(obs), io.depth_noise_m)
            n_whole = len(obs)
            for split, exclude, noise in pieces:
                n_before = len(obs)
                obs, candidates = self._add_pieces(
                    obs, split, candidates, acquire, model_pred, exclude, n_whole
                )
                depth_noise = np.concatenate([depth_noise, np.full(len(obs) - n_before, noise)])
            static = self._hands_before_static_skin(pred) if io.static_layer else None
            if static is not None:
                obs, candidates = self._add_static_pieces(
                    obs, *static, candidates, acquire, model_pred, n_whole
                )
                depth_noise = np.concatenate(
                    [depth_noise, np.full(len(obs) - len(depth_noise), io.depth_noise_m)]
                )
            observed = self.ids.update(
                obs,
                model_pred,
                acquire,
                allowed,
                sizes,
                candidates,
                depth_noise,
                self._speck_m,
            )
            if io.still_handover_s > 0:
                self._still_handover(obs, observed, allowed)
            observed["head"] = self._gated_head(observed["head"], model_pred["head"])
        lo = self.opts.likelihood
        regions = None
        region_views: dict[str, list[bool]] = {}
        if lo.region_sigma_px > 0:
            tracking = self.pf is not None and not started_now
            boxes = self._hand_boxes(pred if tracking else None)
            regions = [
                skin_closeness(m, lo.region_cap_px, b) for m, b in zip(masks, boxes, strict=True)
            ]
            if tracking and lo.region_skip_hidden:
                for arm in ARMS:
                    region_views[arm] = hand_on_skin(
                        self.views, regions, self._hand_ends(pred, arm)[0]
                    )
        sleeves = None
        if lo.sleeve_sigma_px > 0 and self.pf is not None and not started_now:
            # only for an arm whose hand is seen: the sleeve fixes the swivel round
            # the shoulder-hand line, and an arm without its hand, left to the sleeve
            # and the contour, was carried onto the shirt of the sleeve's colour
            seen = [a for a in ARMS if observed[a] is not None]
            sleeves = self._sleeve_regions((left, right), pred, seen)
        t1 = self.timers.add("cues", t0)

        pf = self.pf
        head_seen = observed["head"] is not None
        layers = max(1, fo.layers)
        betas = [1.0] if layers == 1 else list(np.geomspace(0.25, 1.0, layers))
        for layer in range(layers):
            if layer == 0 and not started_now:
                std = self._diffusion_std(velocity)
                if not fo.coast_velocity:
                    # an arm without its hand point is not extrapolated: nothing would
                    # stop a last, noisy velocity from carrying it away
                    for arm in ARMS:
                        if observed[arm] is None:
                            velocity[ARM_SLICE[arm]] = 0.0
                pf.predict(velocity, std)
                for arm in ARMS:
                    hand = observed[arm]
                    if hand is None:
                        self.missing_hand[arm] += 1
                        continue
                    recovering = self.missing_hand[arm] > 3
                    self.missing_hand[arm] = 0
                    hb = self._to_body(hand, self.prev_estimates[-1])
                    elbow = None if recovering else self._est_body[f"{arm}_elbow"]
                    ref = self._reference_swivel(arm, hb, elbow)
                    frac = 0.9 if recovering else fo.fusion_fraction
                    ratio = self._blob_ratio(arm)
                    self._fuse(
                        arm, hand, frac, ref, 0.6 if recovering else fo.fusion_swivel_std, ratio
                    )
                if observed["head"] is not None and fo.fusion_fraction > 0:
                    # a head found again after a while re-anchors most of the torsos
                    self._fuse_torso(observed["head"], 0.9 if self.missing_head > 3 else 0.3)
            elif layer > 0:
                pf.diffuse(self._diffusion_std(velocity) * (0.5**layer))
            t1 = self.timers.add("prediction", t1)
            parts, _, _ = self._likelihood(
                pf.particles, observed, grads, regions, region_views, sleeves
            )
            pf.weight(parts.sum(axis=1), betas[layer])
            t1 = self.timers.add("likelihood", t1)
            if layer < layers - 1:
                self._resample(parts, betas[layer])
                t1 = self.timers.add("resampling", t1)
        self.missing_head = 0 if head_seen else self.missing_head + 1
        self._lost = 0 if any(v is not None for v in observed.values()) else self._lost + 1
        estimate = self._estimate(parts)
        self._update_anchor(estimate)
        ess = pf.ess
        best = float(pf.log_lik.max())
        hands_particles = None
        if self.collect_debug:
            pts_p = self.model_points(pf.particles)
            hands_particles = {a: pts_p[f"{a}_hand"] for a in ARMS}
        self._resample(parts, 1.0)
        t1 = self.timers.add("resampling", t1)
        self.prev_ess = ess / pf.n
        self.prev_estimates = (self.prev_estimates + [estimate])[-2:]
        result = self._result(
            index, t, estimate, observed, grads, ess, best, (bl, br), obs, masks, hands_particles
        )
        if fo.shoulder_yaw:
            t1 = _time.perf_counter()  # the result's assembly is no stage's
            self._measure_shoulder_yaw((left, right), estimate)
            self.timers.add("cues", t1)
        return result

    def _learn_person_skin(self, left: np.ndarray, mask: np.ndarray) -> SkinOptions:
        """This person's skin ranges from the face (the model's head sphere in the left image)."""
        head = [lb for lb in self.spheres if lb.name == "head"]
        if not head:
            return self.opts.skin
        c = self.model_points(self.pf.estimate()[None])["head"][0]
        disc = self._image_disc(self.views[0], c, 0.8 * head[0].r_start)
        if disc is None:
            return self.opts.skin
        return person_skin(left, mask, disc[0], disc[1], self.opts.skin)

    def _depth_window(self, z: float) -> tuple[float, float]:
        """Depths (left camera z) where this person's head and hands can be."""
        so = self.opts.stereo
        reach = self.body.upper_arm + self.body.forearm + self.body.tcp_distance
        return z - reach - so.window_front_m, z + so.window_behind_m

    def _stereo(self, bl, br, greys, masks, expected, window, so=None) -> StereoBlobs:
        """Blob pairs, triangulated, with the refined depths (``so``: other stereo options)."""
        so = so or self.opts.stereo
        obs = match_stereo_blobs(self.track_rig, bl, br, so, expected, window)
        if so.refine_depth and len(obs):
            obs = refine_stereo_depth(self.track_rig, obs, bl, br, greys, masks, so)
        if so.one_view and window is not None:
            person_z = window[1] - so.window_behind_m  # the depth the window was made for
            depths = (window[0], person_z - so.one_view_front_m)
            radius = tuple(f * self.body.height_m for f in so.one_view_radius_h)
            obs = obs.concat(
                one_view_pairs(self.track_rig, bl, br, greys, masks, obs, depths, so, radius)
            )
        return obs

    def _resample(self, parts: np.ndarray, beta: float) -> None:
        """Resample whole particles by the full weights, then, if partitioned, each arm by its own.

        The log-likelihood is a sum over torso, left arm and right arm
        (:func:`partitioned_log_likelihood`); given the torso the arms are
        nearly independent, so drawing each arm from its own weights keeps
        good left arms and good right arms even where they were found in
        different particles (partitioned sampling, MacCormick & Isard 2000).
        """
        pf = self.pf
        idx = pf.resample()
        if not self.opts.filter.partitioned:
            return
        parts = parts[idx]
        for k, arm in ((1, "left"), (2, "right")):
            w = normalise_log_weights(beta * parts[:, k])
            j = systematic_resample(w, self.rng)
            pf.particles[:, ARM_SLICE[arm]] = pf.particles[j, ARM_SLICE[arm]]

    def _estimate(self, parts: np.ndarray) -> np.ndarray:
        """The weighted mean; with partitions, each arm's mean under its own weights."""
        pf = self.pf
        est = pf.estimate()
        if self.opts.filter.partitioned:
            for k, arm in ((1, "left"), (2, "right")):
                w = normalise_log_weights(parts[:, k] + parts[:, 0])
                est[ARM_SLICE[arm]] = w @ pf.particles[:, ARM_SLICE[arm]]
        return est

    def _blob_ratio(self, arm: str) -> float:
        """Where the last estimate's hand point lies on the hand's axis (wrist -> TCP units)."""
        p = self._est_points
        t = self.hand_point.distance(p[f"{arm}_wrist"][None], p[f"{arm}_hand"][None])
        return float(t[0])

    def _fuse_torso(self, head: np.ndarray, fraction: float) -> None:
        """Re-draw a fraction of torso positions from the head point (keeps their yaw)."""
        pf = self.pf
        n = int(round(fraction * pf.n))
        idx = self.rng.choice(pf.n, size=n, replace=False)
        R, _ = body_to_track(pf.particles[idx])
        noise = self.rng.standard_normal((n, 3)) * self.opts.filter.fusion_hand_std_m
        pf.particles[idx, :3] = head + noise - R @ self.head_body

    def _diffusion_std(self, velocity: np.ndarray) -> np.ndarray:
        fo = self.opts.filter
        base = np.array(
            [fo.diffusion_position_m] * 3 + [fo.diffusion_yaw] + [fo.diffusion_joint] * 8
        )
        scale = 1.0 + fo.adaptive_gain * np.abs(velocity) / base
        if not fo.torso_velocity:
            scale[:4] = 1.0
        if self.missing_head:  # no head blob: nothing anchors the torso, keep it still
            scale[:4] *= 0.3
        if self.prev_ess < 0.1:  # a collapsed cloud explores more
            scale = scale * 1.5
        return base * np.clip(scale, fo.min_diffusion_scale, fo.max_diffusion_scale)

    def _to_body(self, x_track: np.ndarray, state: np.ndarray) -> np.ndarray:
        R, o = body_to_track(state[None])
        return R[0].T @ (x_track - o[0])

    # ------------------------------------------------------------------ output
    def outputs_of_states(self, S: np.ndarray):
        """Per-frame outputs of states S (N,12): joints and body-frame TCP per arm, and
        the OUTPUT_POINTS in the tracking frame, each (N, .)."""
        pts = self.model_points(S)
        body = self._fk(self.state_to_q(S))
        joints = {a: S[:, ARM_SLICE[a]].copy() for a in ARMS}
        hands = {a: body[f"{a}_hand"].copy() for a in ARMS}
        return joints, hands, {n: pts[n] for n in OUTPUT_POINTS}

    def _result(
        self, index, t, estimate, observed, grads, ess, best, blobs, obs, masks, hands_particles
    ):
        s = estimate[None]
        pts = self.model_points(s)
        lg = self._limb_gradients(pts, grads)[0]
        per_arm = {a: lg[self.limb_part == k + 1].mean() for k, a in enumerate(ARMS)}
        body_pts = self._fk(self.state_to_q(s))
        self._est_points = {k: v[0] for k, v in pts.items()}
        self._est_body = {k: v[0] for k, v in body_pts.items()}
        valid = {}
        arm_grad = {a: float(per_arm[a]) for a in ARMS}
        for arm in ARMS:
            lost_blob = observed[arm] is None
            valid[arm] = not (lost_blob and arm_grad[arm] < self.opts.filter.lost_gradient)
        debug = None
        if self.collect_debug:
            debug = self._debug(
                index, t, blobs, obs, observed, hands_particles, pts, ess, best, masks
            )
        return FrameResult(
            state=estimate,
            joints={a: estimate[ARM_SLICE[a]].copy() for a in ARMS},
            hand_body={a: self._est_body[f"{a}_hand"].copy() for a in ARMS},
            points_track={n: self._est_points[n].copy() for n in OUTPUT_POINTS},
            valid=valid,
            observed=observed,
            ess=ess,
            best_loglik=best,
            arm_gradient=arm_grad,
            debug=debug,
        )

    def _empty_result(self, index, t, blobs, obs, masks) -> FrameResult:
        debug = None
        if self.collect_debug:
            debug = self._debug(
                index,
                t,
                blobs,
                obs,
                dict.fromkeys(("head", "left", "right")),
                None,
                None,
                0.0,
                -np.inf,
                masks,
            )
        return FrameResult(
            state=None,
            joints={},
            hand_body={},
            points_track={},
            valid=dict.fromkeys(ARMS, False),
            observed=dict.fromkeys(("head", "left", "right")),
            ess=0.0,
            best_loglik=-np.inf,
            arm_gradient=dict.fromkeys(ARMS, 0.0),
            debug=debug,
        )

    def to_world(self, X: np.ndarray) -> np.ndarray:
        R, t = self.track_to_world
        return np.asarray(X) @ R.T + t

    def _debug(
        self, index, t, blobs, obs, observed, hands_particles, pts, ess, best, masks
    ) -> FrameDebug:
        contours: list[list[np.ndarray]] = [[], []]
        pose = None
        w = self.to_world
        if pts is not None:
            S = self.opts.contour.samples_per_edge
            start = np.stack([pts[lb.start] for lb in self.cones], axis=1)
            end = np.stack([pts[lb.end] for lb in self.cones], axis=1)
            for c, v in enumerate(self.views):
                uv = contour_uv(v, start, end, *self.cone_r, S)[0]
                contours[c] = [
                    uv[k, e * S : (e + 1) * S] for k in range(len(self.cones)) for e in (0, 1)
                ]
            R, o = body_to_track(self.prev_estimates[-1][None])
            Rw, tw = self.track_to_world
            pose = np.eye(4)
            pose[:3, :3] = Rw @ R[0]
            pose[:3, 3] = Rw @ o[0] + tw
        bl, br = blobs

        def xyxy(b: Blobs) -> np.ndarray:
            bx = b.boxes.astype(np.float64)
            return (
                np.column_stack([bx[:, :2], bx[:, :2] + bx[:, 2:]]) if len(b) else np.zeros((0, 4))
            )

        hands = np.zeros((0, 2, 3))
        if hands_particles is not None:
            hands = np.stack([w(hands_particles["left"]), w(hands_particles["right"])], axis=1)
        return FrameDebug(
            frame=index,
            time=t,
            blobs_left=bl.centroids,
            blobs_right=br.centroids,
            blob_boxes_left=xyxy(bl),
            blob_boxes_right=xyxy(br),
            blob_areas_left=bl.areas,
            blob_areas_right=br.areas,
            points_3d=w(obs.points) if len(obs) else np.zeros((0, 3)),
            observed={k: None if v is None else w(v) for k, v in observed.items()},
            particle_hands=hands,
            estimate={} if pts is None else {n: w(pts[n][0]) for n in OUTPUT_POINTS},
            contour_left=contours[0],
            contour_right=contours[1],
            body_to_world=pose,
            ess=ess,
            best_loglik=best,
            masks=masks if self.collect_masks else None,
            torso_yaw=float(self.prev_estimates[-1][3]) if self.prev_estimates else float("nan"),
            yaw_shoulders=self._shoulder_yaw(),
        )


ProgressFn = Callable[[int], None]


@dataclass
class TrackingOutput:
    """A tracked recording: the demonstration, world-frame skeleton, debug and timings."""

    demo: object  # bimimic.demonstration.Demonstration
    positions: object  # bimimic.motion_csv.JointPositions, world frame
    debug: list[FrameDebug]
    timings_s: dict[str, float]
    frames_tracked: int
    frames_expected: int
    observed: dict[str, np.ndarray]  # entity -> (T, 3) c_i in the world frame, NaN where missing
    ended_early: str = ""  # the reader's message when the video ended before its frame count


def _second_seed(seed: int | np.random.Generator | None) -> int | np.random.Generator | None:
    """The second start's random source: the same seed, or a child of the generator."""
    return seed.spawn(1)[0] if isinstance(seed, np.random.Generator) else seed


def _recorded_build(recording, height: float) -> dict[str, float] | None:
    """recording.toml's ``[body]`` lengths as factors on Winter's ratios (None: none given)."""
    from bimimic.errors import InputError
    from bimimic.tracking.body.model import PROPORTION_RANGE, proportions_from_lengths

    lengths = (getattr(recording, "meta", None) or {}).get("body")
    if not lengths:
        return None
    factors = proportions_from_lengths(height, lengths)
    lo, hi = PROPORTION_RANGE
    odd = {k: round(v, 2) for k, v in factors.items() if not lo <= v <= hi}
    if odd:
        raise InputError(
            f"[body] lengths {dict(lengths)} are {odd} times Winter's for body_height_m "
            f"{height:.3f} (0.5-1.5 expected)",
            Path(str(getattr(recording, "source", ""))) / "recording.toml",
        )
    return factors


def track_recording(
    recording,
    options: TrackerOptions | None = None,
    seed: int | np.random.Generator | None = 0,
    max_frames: int | None = None,
    collect_debug: bool = False,
    progress: ProgressFn | None = None,
) -> TrackingOutput:
    """Track every frame of a :class:`~bimimic.capture.recording.Recording` (Sec. 4).

    Ground truth is never read.  Frames before the first detection of the
    head, frames where an arm lost both cues, and frames after a video ended
    early are invalid (NaN), never filled in.
    """
    from bimimic.demonstration import ArmStreams, Demonstration
    from bimimic.errors import InputError
    from bimimic.motion_csv import JointPositions

    meta = dict(getattr(recording, "meta", {}) or {})
    height = float(meta.get("body_height_m", 1.75))
    fps = float(getattr(recording, "fps", 30.0))
    proportions = _recorded_build(recording, height)
    tracker = BodyTracker(
        recording.rig, height, options, seed, fps, collect_debug, proportions=proportions
    )
    T = recording.n_frames if max_frames is None else min(recording.n_frames, max_frames)
    times = np.asarray(recording.timestamps[:T], np.float64)
    valid = {a: np.zeros(T, bool) for a in ARMS}
    observed = {n: np.full((T, 3), np.nan) for n in ("head", "left", "right")}
    conf = {
        k: np.full(T, np.nan) for k in ("ess", "best_loglik", "left_gradient", "right_gradient")
    }
    states = np.full((T, len(STATE_NAMES)), np.nan)
    debug: list[FrameDebug] = []
    done = 0
    ended = ""

    def record(i: int, res: FrameResult) -> None:
        for n, c in res.observed.items():
            if c is not None:
                observed[n][i] = tracker.to_world(c)
        if res.debug is not None:
            debug.append(res.debug)
        if res.state is None:
            return
        states[i] = res.state
        conf["ess"][i] = res.ess
        conf["best_loglik"][i] = res.best_loglik
        for a in ARMS:
            conf[f"{a}_gradient"][i] = res.arm_gradient[a]
            valid[a][i] = res.valid[a]

    # the first start_check_s s are kept for a second start (tracking.start_check)
    opts = tracker.options  # as given: the second tracker scales its pixel sizes itself
    check_n = int(round(opts.identity.start_check_s * fps))
    head: list[tuple[int, float, np.ndarray, np.ndarray]] = []
    first: list[FrameResult] = []
    start = "first"  # which start the recording was tracked from (demonstration meta)

    def settle() -> None:
        nonlocal tracker, start
        chosen = first
        if tracker.start_doubt:
            start = "first, checked against a second"
            alt = BodyTracker(
                recording.rig,
                height,
                second_start_options(opts),
                _second_seed(seed),
                fps,
                collect_debug,
                proportions=proportions,
            )
            second = [alt.step(*frame) for frame in head]
            if second_start_wins(first, second, opts.identity.start_check_margin):
                tracker, alt, chosen = alt, tracker, second
                start = "second, hands capped (a start hand was merged)"
            for stage, sec in alt.timers.total.items():  # both starts' time counts
                tracker.timers.total[stage] += sec
        for frame, res in zip(head, chosen, strict=True):
            record(frame[0], res)
        head.clear()
        first.clear()

    frames = recording.frames(0, T)
    while True:
        try:
            i, t, left, right = next(frames)
        except StopIteration:
            break
        except InputError as err:  # a video that ends early: the rest stays a marked gap
            ended = str(err)
            break
        try:
            res = tracker.step(i, t, left, right)
        except FrameSizeError as err:
            src = getattr(recording, "source", None)
            raise InputError(f"{err} (calibration and video sizes differ)", src) from err
        done = i + 1
        if progress is not None:
            progress(1)
        if len(head) < check_n:
            head.append((i, t, left, right))
            first.append(res)
            if len(head) == check_n:
                settle()
                check_n = 0
            continue
        record(i, res)
    if head:  # a recording shorter than the check
        settle()
    # the outputs, all frames at once, from the states: smoothed offline and
    # zero-phase (the filter's frame-to-frame jitter, without lag) unless off
    S = smooth_runs(states, tracker.opts.filter.smooth_s * fps)
    joints = {a: np.full((T, 4), np.nan) for a in ARMS}
    hands = {a: np.full((T, 3), np.nan) for a in ARMS}
    world = {n: np.full((T, 3), np.nan) for n in OUTPUT_POINTS}
    ok = np.isfinite(S).all(axis=1)
    if ok.any():
        rows = np.flatnonzero(ok)
        out_j, out_h, out_p = tracker.outputs_of_states(S[ok])
        for a in ARMS:
            v = valid[a][ok]
            joints[a][rows[v]] = out_j[a][v]
            hands[a][rows[v]] = out_h[a][v]
        for n in OUTPUT_POINTS:
            arm = n.split("_")[0]
            keep = valid[arm][ok] if arm in ARMS else np.ones(len(rows), bool)
            world[n][rows[keep]] = tracker.to_world(out_p[n][keep])
    arms = {
        a: ArmStreams(
            time=times,
            position=hands[a],
            orientation=None,  # theta7..theta9 are not observed: no hand orientation
            joints=joints[a],
            joint_names=ARM_STATE_JOINTS,
            valid=valid[a],
        )
        for a in ARMS
    }
    src = str(getattr(recording, "source", ""))
    opts = tracker.opts
    demo = Demonstration(
        left=arms["left"],
        right=arms["right"],
        task=str(meta.get("task", "")),
        source=src,
        rate_hz=fps,
        confidence=conf,
        meta={
            "producer": "bimimic track",
            "body_height_m": height,
            "estimated": list(STATE_NAMES),
            "fixed_zero": [
                "sc_elevation",
                "sc_protraction",
                "forearm_twist",
                "wrist_flexion",
                "wrist_deviation",
            ],
            "particles": opts.filter.particles,
            "layers": opts.filter.layers,
            "frames_tracked": done,
            "ended_early": ended,
            "start": start,
            # the person's own build, where recording.toml's [body] gave it
            **({"body_proportions": proportions} if proportions else {}),
        },
    )
    positions = JointPositions(time=times, points=world, frame="world", source=src)
    return TrackingOutput(
        demo=demo,
        positions=positions,
        debug=debug,
        timings_s=dict(tracker.timers.total),
        frames_tracked=done,
        frames_expected=T,
        observed=observed,
        ended_early=ended,
    )
