"""Stereo matching of skin blobs and head/hand identities (Sec. 4: the c_i).

Blobs of the left and right image are paired under the epipolar constraint,
similar size and shape and a plausible depth; each pair is triangulated.  A
constant-velocity Kalman filter per entity (head, left hand, right hand)
keeps the identities: assignment is Hungarian on the predicted positions,
blended with the body model's predicted hands, so crossing or touching hands
do not swap.  All positions are in the tracking frame (the left camera's).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from bimimic.calibration.rig import (
    StereoRig,
    epipolar_distance,
    pixel_shift,
    project,
    triangulate,
)
from bimimic.tracking.options import IdentityOptions, StereoMatchOptions
from bimimic.tracking.skin import Blobs

ENTITIES: tuple[str, str, str] = ("head", "left", "right")
_INFEASIBLE = 1e6


@dataclass
class StereoBlobs:
    """Triangulated blob pairs of one frame."""

    points: np.ndarray  # (K, 3) tracking frame, m
    left_index: np.ndarray  # (K,) index into the left image's Blobs
    right_index: np.ndarray  # (K,) index into the right image's Blobs
    areas: np.ndarray  # (K,) mean blob area, px
    epipolar_px: np.ndarray  # (K,)
    radius_m: np.ndarray  # (K,) metric radius of a disc of that area at that depth
    elongation: np.ndarray  # (K,) long / short side of the bounding boxes (the larger of the two)

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, keep: np.ndarray) -> StereoBlobs:
        """The pairs where ``keep`` (K,) is True."""
        return StereoBlobs(*(getattr(self, f.name)[keep] for f in dataclasses.fields(self)))

    def concat(self, other: StereoBlobs) -> StereoBlobs:
        """Both sets of pairs (the indices then refer to two different blob lists)."""
        return StereoBlobs(
            *(
                np.concatenate([getattr(self, f.name), getattr(other, f.name)])
                for f in dataclasses.fields(self)
            )
        )

    @classmethod
    def empty(cls) -> StereoBlobs:
        z = np.zeros(0, dtype=np.intp)
        return cls(
            np.zeros((0, 3)), z, z.copy(), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
        )


def match_stereo_blobs(
    rig: StereoRig,
    left: Blobs,
    right: Blobs,
    opts: StereoMatchOptions | None = None,
    expected: np.ndarray | None = None,
    depth_window: tuple[float, float] | None = None,
) -> StereoBlobs:
    """Pair left/right blobs (epipolar, size, shape, depth) and triangulate them.

    ``rig`` must have the left camera as its world frame.  ``expected`` (E,3)
    are predicted entity positions: among pairings that all satisfy the
    epipolar constraint (two hands at one image row) the one whose 3D point
    lies closest to a prediction wins.  ``depth_window`` (z_min, z_max)
    narrows the depth range to where the person is: two hands at one image
    row otherwise pair crosswise (the left hand's left blob with the right
    hand's right blob) into a point a metre in front of the person.
    """
    opts = opts or StereoMatchOptions()
    nl, nr = len(left), len(right)
    if nl == 0 or nr == 0:
        return StereoBlobs.empty()
    il, ir = np.meshgrid(np.arange(nl), np.arange(nr), indexing="ij")
    il, ir = il.ravel(), ir.ravel()
    uvl, uvr = left.centroids[il], right.centroids[ir]
    epi = epipolar_distance(rig, uvl, uvr)
    X = triangulate(rig, uvl, uvr)
    al, ar = left.areas[il], right.areas[ir]
    area_ratio = np.maximum(al, ar) / np.maximum(np.minimum(al, ar), 1.0)
    asp_l = left.boxes[il, 2] / np.maximum(left.boxes[il, 3], 1)
    asp_r = right.boxes[ir, 2] / np.maximum(right.boxes[ir, 3], 1)
    aspect_ratio = np.maximum(asp_l, asp_r) / np.maximum(np.minimum(asp_l, asp_r), 1e-6)
    depth = X[:, 2]
    feasible = (
        (epi <= opts.max_epipolar_px)
        & (area_ratio <= opts.max_area_ratio)
        & (aspect_ratio <= opts.max_aspect_ratio)
        & (depth >= opts.min_depth_m)
        & (depth <= opts.max_depth_m)
        & np.isfinite(X).all(axis=1)
    )
    if depth_window is not None:
        feasible &= (depth >= depth_window[0]) & (depth <= depth_window[1])
    cost = epi / opts.max_epipolar_px + np.log(area_ratio) + 0.5 * np.log(aspect_ratio)
    if expected is not None and len(expected):
        d = np.linalg.norm(X[:, None, :] - np.asarray(expected)[None], axis=2).min(axis=1)
        cost = cost + np.minimum(d, 1.0) / 0.1
    # greedy on ascending cost (measured better here than a Hungarian assignment
    # with "unmatched" options): the best-looking pair is never broken up to
    # make two poor ones out of clutter
    order = np.flatnonzero(feasible)
    order = order[np.argsort(cost[order], kind="stable")]
    used_l = np.zeros(nl, bool)
    used_r = np.zeros(nr, bool)
    chosen = []
    for f in order:
        a, b = il[f], ir[f]
        if not (used_l[a] or used_r[b]):
            used_l[a] = used_r[b] = True
            chosen.append(f)
    flat = np.array(chosen, dtype=np.intp)
    rows, cols = il[flat], ir[flat]
    areas = 0.5 * (al[flat] + ar[flat])
    focal = float(np.sqrt(rig.left.K[0, 0] * rig.left.K[1, 1]))
    return StereoBlobs(
        points=X[flat],
        left_index=rows.astype(np.intp),
        right_index=cols.astype(np.intp),
        areas=areas,
        epipolar_px=epi[flat],
        radius_m=np.sqrt(areas / np.pi) * X[flat, 2] / focal,
        elongation=np.maximum(_elongation(left.boxes[rows]), _elongation(right.boxes[cols])),
    )


def _elongation(boxes: np.ndarray) -> np.ndarray:
    w, h = boxes[:, 2].astype(np.float64), boxes[:, 3].astype(np.float64)
    return np.maximum(w, h) / np.maximum(np.minimum(w, h), 1.0)


def _make_kalman(dt: float, opts: IdentityOptions, x0: np.ndarray):  # -> KalmanFilter
    """Constant-velocity 3D Kalman filter (filterpy, imported lazily: it pulls scipy.stats)."""
    from filterpy.kalman import KalmanFilter

    kf = KalmanFilter(dim_x=6, dim_z=3)
    kf.F = np.eye(6)
    kf.F[:3, 3:] = np.eye(3) * dt
    kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
    q = opts.process_noise**2
    # white-acceleration process noise, per axis
    block = np.array([[dt**4 / 4, dt**3 / 2], [dt**3 / 2, dt**2]]) * q
    Q = np.zeros((6, 6))
    for a in range(3):
        idx = [a, a + 3]
        Q[np.ix_(idx, idx)] = block
    kf.Q = Q
    # the tracking frame is the left camera's: z is depth, ~5x noisier than x, y
    kf.R = np.diag([opts.measurement_noise_m**2] * 2 + [opts.depth_noise_m**2])
    kf.P = np.diag([opts.measurement_noise_m**2] * 3 + [0.5**2] * 3)
    kf.x = np.concatenate([x0, np.zeros(3)])[:, None]
    return kf


@dataclass
class _Track:
    kf: object
    area: float
    missed: int = 0


@dataclass
class IdentityTracker:
    """Keeps head / left hand / right hand identities over frames (Kalman + Hungarian)."""

    dt: float
    opts: IdentityOptions = field(default_factory=IdentityOptions)
    tracks: dict[str, _Track] = field(default_factory=dict)

    def predicted(self) -> dict[str, np.ndarray]:
        """The Kalman-predicted positions of the tracked entities (call after :meth:`predict`)."""
        return {k: np.asarray(t.kf.x[:3, 0]).copy() for k, t in self.tracks.items()}

    def start(self, obs: StereoBlobs, assignment: dict[str, int]) -> None:
        """Start tracks from an initial assignment (entity -> point index)."""
        for name, k in assignment.items():
            self.restart(name, obs.points[k], obs.areas[k])

    def restart(self, name: str, point: np.ndarray, area: float) -> None:
        """Start the entity's track again at a point (its old track is dropped)."""
        self.tracks[name] = _Track(_make_kalman(self.dt, self.opts, point), float(area))

    def predict(self) -> None:
        for t in self.tracks.values():
            t.kf.predict()

    def update(
        self,
        obs: StereoBlobs,
        model: dict[str, np.ndarray] | None = None,
        acquire: dict[str, tuple[np.ndarray, float, np.ndarray | None]] | None = None,
        allowed: dict[str, tuple[np.ndarray, float, float]] | None = None,
        radius_limits: dict[str, tuple[float, float]] | None = None,
        candidates: dict[str, np.ndarray] | None = None,
        depth_noise: np.ndarray | None = None,
        speck_radius_m: float = 0.0,
    ) -> dict[str, np.ndarray | None]:
        """Assign this frame's points to the entities; returns c_i (None when missing).

        ``model`` holds the body model's predicted head/hand positions; it is
        blended with the Kalman prediction.  ``acquire`` maps an untracked
        entity to (centre, radius, mask): a free point within the radius (and
        where ``mask`` (K,) is True, if given) starts it, unless it lies within
        ``acquire_apart_m`` of a point a tracked hand took this frame.
        ``allowed`` maps an entity to (centre, radius, max_depth): its point
        must lie within the ball and nearer to the cameras than max_depth (z),
        e.g. a hand within arm's reach of its shoulder and not behind the
        torso: a skin-coloured object in the background is then never taken
        for a hand.  ``radius_limits``: the metric blob radius an entity's
        point may have (a hand is not the size of a head or a poster).
        ``candidates`` maps an entity to a (K,) mask of the points it may take.
        ``depth_noise`` (K,): each point's depth (z) measurement noise in m
        (default ``opts.depth_noise_m``), for points whose depth is poor.
        ``speck_radius_m``: a tracked hand takes a point of a smaller radius
        only within ``opts.speck_near_m`` of its prediction (0: any).
        """
        o = self.opts
        model = model or {}
        pred: dict[str, np.ndarray] = {}
        gate: dict[str, float] = {}
        for name in ENTITIES:
            if name in self.tracks:
                p = np.asarray(self.tracks[name].kf.x[:3, 0])
                if name in model and name != "head":
                    p = (1 - o.model_weight) * p + o.model_weight * model[name]
                pred[name] = p
                gate[name] = o.gate_m * min(o.gate_growth_max, 1.0 + 0.1 * self.tracks[name].missed)
            elif acquire and name in acquire:
                pred[name], gate[name] = acquire[name][0], acquire[name][1]
        names = [n for n in ENTITIES if n in pred]
        out: dict[str, np.ndarray | None] = {n: None for n in ENTITIES}
        assigned: dict[str, int] = {}
        if names and len(obs):
            P = np.stack([pred[n] for n in names])
            D = np.linalg.norm(P[:, None, :] - obs.points[None], axis=2)
            G = np.array([gate[n] for n in names])[:, None]
            ok = D <= G
            for r, n in enumerate(names):
                if allowed and n in allowed:
                    c, rad, zmax = allowed[n]
                    ok[r] &= np.linalg.norm(obs.points - c, axis=1) <= rad
                    ok[r] &= obs.points[:, 2] <= zmax
                if n not in self.tracks and acquire and n in acquire and acquire[n][2] is not None:
                    ok[r] &= acquire[n][2]
                if candidates and n in candidates:
                    ok[r] &= candidates[n]
                if radius_limits and n in radius_limits:
                    lo, hi = radius_limits[n]
                    ok[r] &= (obs.radius_m >= lo) & (obs.radius_m <= hi)
                if speck_radius_m > 0 and n != "head" and n in self.tracks:
                    ok[r] &= (obs.radius_m >= speck_radius_m) | (D[r] <= o.speck_near_m)
            cost = np.where(ok, D, _INFEASIBLE)
            # tracked entities first; a track being (re)started only gets a point
            # that no tracked entity wanted, so it can never steal the other hand
            tracked = np.array([n in self.tracks for n in names])
            for restarting, stage in ((False, tracked), (True, ~tracked)):
                rows_s = np.flatnonzero(stage)
                if len(rows_s) == 0:
                    continue
                free = np.setdiff1d(np.arange(len(obs)), list(assigned.values()))
                if len(free) == 0:
                    break
                sub = cost[np.ix_(rows_s, free)]
                taken = [k for n, k in assigned.items() if n != "head"]
                if restarting and taken and o.acquire_apart_m > 0:
                    # a piece of a tracked hand (its forearm, a cut-off part) lies
                    # near it: a hand being (re)started never takes such a point
                    near = np.linalg.norm(
                        obs.points[free][:, None] - obs.points[taken][None], axis=2
                    ).min(axis=1)
                    hand_rows = np.array([names[r] != "head" for r in rows_s])
                    sub[np.ix_(hand_rows, near < o.acquire_apart_m)] = _INFEASIBLE
                if o.unmatched_option:
                    # each entity may also stay unmatched at the cost of its gate: a
                    # complete matching would otherwise hand a tracked hand the other
                    # hand's point so that the other can take a far one (a swap)
                    miss = np.full((len(rows_s), len(rows_s)), _INFEASIBLE)
                    np.fill_diagonal(miss, G[rows_s, 0])
                    sub = np.hstack([sub, miss])
                rr, cc = linear_sum_assignment(sub)
                for r, c in zip(rr, cc, strict=True):
                    if c < len(free) and sub[r, c] < _INFEASIBLE:
                        assigned[names[rows_s[r]]] = int(free[c])
        # touching hands form one blob: it serves both if it is large enough for two
        for a, b in (("left", "right"), ("right", "left")):
            if a in self.tracks and a not in assigned and b in assigned:
                k = assigned[b]
                # touching: both hands are expected at that blob, not a hand's gate apart
                near = np.linalg.norm(pred[a] - obs.points[k]) <= min(gate[a], o.touch_m)
                near &= np.linalg.norm(pred[a] - pred[b]) <= 2.0 * o.touch_m
                big = obs.areas[k] >= o.merge_area_ratio * self.tracks[a].area
                if allowed and a in allowed:
                    c, rad, zmax = allowed[a]
                    near &= np.linalg.norm(obs.points[k] - c) <= rad and obs.points[k, 2] <= zmax
                if near and big:
                    assigned[a] = k
        # a head blob that grew (a hand in front of the face) has a biased
        # centroid: the head's c_i is then treated as missing
        if "head" in assigned and "head" in self.tracks:
            if obs.areas[assigned["head"]] > o.head_merge_ratio * self.tracks["head"].area:
                del assigned["head"]
        shared = len(set(assigned.values())) < len(assigned)
        for name in ENTITIES:
            if name in assigned:
                k = assigned[name]
                z = obs.points[k]
                if shared and o.shared_blob == "drop" and name in self.tracks:
                    # two touching hands' centroid lies between them: it is neither
                    # hand's c_i; the tracks coast, seen, and the region cue holds them
                    self.tracks[name].missed = 0
                    continue
                if name in self.tracks:
                    t = self.tracks[name]
                    R = None
                    if depth_noise is not None:
                        R = t.kf.R.copy()
                        R[2, 2] = float(depth_noise[k]) ** 2
                    t.kf.update(z[:, None], R=R)
                    t.missed = 0
                    if not shared:
                        t.area = 0.8 * t.area + 0.2 * float(obs.areas[k])
                    if o.filtered_points and name != "head":
                        # the hand's c_i is its filtered position: the depth's
                        # frame-to-frame noise (~1.5 cm) averaged out
                        z = np.asarray(t.kf.x[:3, 0])
                else:
                    self.tracks[name] = _Track(_make_kalman(self.dt, o, z), float(obs.areas[k]))
                out[name] = z.copy()
            elif name in self.tracks:
                t = self.tracks[name]
                t.missed += 1
                if t.missed > o.lost_after:
                    del self.tracks[name]
        return out


#: the metric radius (a disc of the blob's area) of a hand found with no history, / H
HAND_RADIUS_H: tuple[float, float] = (0.008, 0.05)
#: the metric radii / H a point may have to be tried as the head with no history
HEAD_CANDIDATE_RADIUS_H: tuple[float, float] = (0.02, 0.12)


def initial_assignment(
    obs: StereoBlobs,
    body_height_m: float,
    max_elongation: float = 3.5,
    max_hand_radius_h: float = HAND_RADIUS_H[1],
) -> dict[str, int]:
    """Head and hands from a frame's points with no history (automatic initialisation).

    Blobs are told apart by their metric size (the radius of a disc of the
    blob's area at its depth): a face with neck, under hair, is ~0.06 H
    (0.057-0.075 H at the first frame of the tuning renders), a hand
    ~0.02-0.035 H, specks and posters are outside.  Each large-enough
    point is tried as the head; hands are compact hand-sized points within
    reach of its shoulders on their own side (the person faces the cameras,
    so their left is at larger x) and not behind the body, the largest one
    per side.  The head that explains the most hands wins, the highest among
    equals (a skin-coloured poster far behind the person explains none).
    ``max_hand_radius_h``: the largest hand radius / H (a smaller one leaves
    a hand merged with skin-coloured background unassigned).  Returns {}
    when no head is seen: the tracker then waits.
    """
    H = body_height_m
    lo, hi = HEAD_CANDIDATE_RADIUS_H
    heads = np.flatnonzero((obs.radius_m >= lo * H) & (obs.radius_m <= hi * H))
    if len(heads) == 0:
        return {}
    best: tuple[float, dict[str, int]] | None = None
    for head in heads:
        found = hands_for_head(obs, int(head), H, max_elongation, max_hand_radius_h)
        # the head that explains the most hands; among equals the highest (y is down)
        score = len(found) - 0.1 * obs.points[head, 1]
        if best is None or score > best[0]:
            best = (score, found)
    return best[1]


def hands_for_head(
    obs: StereoBlobs,
    head: int,
    H: float,
    max_elongation: float,
    max_radius_h: float = HAND_RADIUS_H[1],
) -> dict[str, int]:
    """The head plus the hands that fit it (within reach on their own side, not behind).

    A hand's radius lies within ``HAND_RADIUS_H``, capped at ``max_radius_h``.
    """
    hp = obs.points[head]
    lo, hi = HAND_RADIUS_H[0], min(HAND_RADIUS_H[1], max_radius_h)
    result = {"head": head}
    taken = {head}
    for name, sign in (("left", 1.0), ("right", -1.0)):
        # shoulder ~0.15 H below the head's blob, 0.13 H to the side (Winter's ratios)
        shoulder = hp + np.array([sign * 0.13 * H, 0.15 * H, 0.0])
        reach = 0.47 * H
        best, best_area = -1, 0.0
        for k in range(len(obs)):
            p = obs.points[k]
            if k in taken or not (lo * H <= obs.radius_m[k] <= hi * H):
                continue
            if obs.elongation[k] > max_elongation or p[2] > hp[2] + 0.25:
                continue
            if np.linalg.norm(p - shoulder) > reach or sign * (p[0] - hp[0]) < 0.0:
                continue
            if obs.areas[k] > best_area:
                best, best_area = k, obs.areas[k]
        if best >= 0:
            result[name] = int(best)
            taken.add(best)
    return result


# --------------------------------------------------------------------------- sub-pixel depth


def _parabola_peak(a: float, b: float, c: float) -> float:
    """Offset (-0.5..0.5) of the vertex of the parabola through three samples around a peak."""
    den = a - 2.0 * b + c
    return 0.0 if den >= 0.0 else float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))


def ncc_peak(
    left: np.ndarray,
    right: np.ndarray,
    box: np.ndarray,
    start: np.ndarray,
    search_px: int = 12,
    rows_px: int = 4,
    pad: int = 3,
    clip: bool = False,
    mask: np.ndarray | None = None,
) -> tuple[np.ndarray, float] | None:
    """Sub-pixel shift (du, dv) of a left image patch in the right image, and its NCC.

    The patch is the blob's bounding box ``box`` (x, y, w, h) widened by ``pad``;
    it is searched within +-``search_px`` along the rows and +-``rows_px``
    across them around the shift ``start`` (the blob centroids' difference:
    the rig is nearly row-aligned, so the epipolar line stays inside the
    strip); the peak is refined by a parabola.  None where the strip leaves
    the image or the patch is flat.  ``clip``: a strip that leaves the image
    along the rows is cut to it instead (None only where nothing is left).
    ``mask`` (H, W) of the left image: only its pixels, widened by ``pad``,
    are compared.
    """
    import cv2

    x, y, w, h = (int(v) for v in box)
    H, W = left.shape[:2]
    x0, y0, x1, y1 = max(x - pad, 0), max(y - pad, 0), min(x + w + pad, W), min(y + h + pad, H)
    su, sv = int(round(start[0])), int(round(start[1]))
    X0, Y0, X1, Y1 = x0 + su - search_px, y0 + sv - rows_px, x1 + su + search_px, y1 + sv + rows_px
    lo = 0
    if clip:
        lo, X0, X1 = max(0, -X0), max(X0, 0), min(X1, W)
        if X1 - X0 < x1 - x0:
            return None
    if X0 < 0 or Y0 < 0 or X1 > W or Y1 > H or x1 - x0 < 3 or y1 - y0 < 3:
        return None
    T = left[y0:y1, x0:x1]
    if float(T.std()) < 1.0:
        return None
    if mask is None:
        res = cv2.matchTemplate(right[Y0:Y1, X0:X1], T, cv2.TM_CCOEFF_NORMED)
    else:
        M = (mask[y0:y1, x0:x1] > 0).astype(np.uint8)
        M = cv2.dilate(M, np.ones((2 * pad + 1, 2 * pad + 1), np.uint8))
        if float(T[M > 0].std()) < 1.0:
            return None
        res = cv2.matchTemplate(right[Y0:Y1, X0:X1], T, cv2.TM_CCOEFF_NORMED, mask=M)
    res[~np.isfinite(res)] = -1.0  # a flat window: no match there
    j, i = np.unravel_index(int(np.argmax(res)), res.shape)
    du = _parabola_peak(*res[j, i - 1 : i + 2]) if 0 < i < res.shape[1] - 1 else 0.0
    dv = _parabola_peak(*res[j - 1 : j + 2, i]) if 0 < j < res.shape[0] - 1 else 0.0
    return np.array([su - search_px + lo + i + du, sv - rows_px + j + dv]), float(res[j, i])


def refine_stereo_depth(
    rig: StereoRig,
    obs: StereoBlobs,
    left: Blobs,
    right: Blobs,
    images: tuple[np.ndarray, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray],
    opts: StereoMatchOptions | None = None,
) -> StereoBlobs:
    """Robust depth per blob pair: the median of three disparity estimates.

    The estimates are (1) the centroids' disparity, (2) the NCC shift of the
    left blob's skin-mask patch in the right mask and (3) that of its grey
    patch in the right grey image (``images``: grey, (H, W) uint8), each
    triangulated at the left centroid.  On the tuning renders each alone has
    a median depth error of ~3 cm, but they fail in different cases
    (centroids: partial occlusion and merges shift one view's centroid;
    mask: a merge changes the silhouette; grey: shading and background in
    the patch), so their median cuts the tail (p90 15 -> 10 cm,
    docs/TRACKING.md).  ``obs`` comes from :func:`match_stereo_blobs` on the
    same blobs; the pairs and every other field are kept.
    """
    opts = opts or StereoMatchOptions()
    if not len(obs):
        return obs
    uvl = left.centroids[obs.left_index]
    # search around the epipolar line: the centroids' pair re-projected
    starts = project(rig.right, obs.points) - uvl
    shifts = np.full((2, len(obs), 2), np.nan)
    for k in range(len(obs)):
        box = left.boxes[obs.left_index[k]]
        for m, (L, R) in enumerate((masks, images)):
            found = ncc_peak(L, R, box, starts[k], opts.refine_search_px, opts.refine_rows_px)
            if found is not None:
                shifts[m, k] = found[0]
    # NaN shifts triangulate to NaN: that pair keeps its centroids' point
    refined = triangulate(rig, np.tile(uvl, (2, 1)), (uvl[None] + shifts).reshape(-1, 2))
    cands = np.stack([obs.points, *refined.reshape(2, len(obs), 3)])  # (3, K, 3)
    ok = np.isfinite(cands).all(axis=(0, 2))
    median = np.argsort(cands[:, :, 2], axis=0)[1]
    X = cands[median, np.arange(len(obs))]
    if opts.lopsided_ratio > 0:
        X = np.where(ok[:, None], X, obs.points)
        lop = lopsided_depths(rig, obs, left, right, images, masks, X[:, 2], opts)
        # the skin a hand merges with is background, behind it: the merge can only
        # have pushed the pair's depth back (a piece of a board cut by the arm would
        # otherwise jump between the two depths as its areas change)
        has = np.isfinite(lop).all(axis=1) & (lop[:, 2] < X[:, 2])
        X[has], ok = lop[has], ok | has
    ok &= (X[:, 2] >= opts.min_depth_m) & (X[:, 2] <= opts.max_depth_m)
    points = np.where(ok[:, None], X, obs.points)
    focal = float(np.sqrt(rig.left.K[0, 0] * rig.left.K[1, 1]))
    return dataclasses.replace(
        obs, points=points, radius_m=np.sqrt(obs.areas / np.pi) * points[:, 2] / focal
    )


def _peak_on_own_line(
    rig: StereoRig,
    images: tuple[np.ndarray, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray],
    side: int,
    uv: np.ndarray,
    box: np.ndarray,
    depths: np.ndarray,
    half_px: int,
    rows_px: int,
) -> tuple[np.ndarray, float] | None:
    """NCC peak of view ``side``'s blob (its skin pixels) along its own epipolar line in the other.

    The search is centred between the shifts of ``uv`` at ``depths`` and runs
    +-``half_px`` along the rows; the rig is nearly row-aligned, so a right
    pixel's shifts are the left's, negated.
    """
    sign = 1.0 if side == 0 else -1.0
    centre = sign * pixel_shift(rig, uv, depths).mean(axis=0)
    src, dst = (images[0], images[1]) if side == 0 else (images[1], images[0])
    return ncc_peak(src, dst, box, centre, half_px, rows_px, clip=True, mask=masks[side])


def lopsided_depths(
    rig: StereoRig,
    obs: StereoBlobs,
    left: Blobs,
    right: Blobs,
    images: tuple[np.ndarray, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray],
    depths: np.ndarray,
    opts: StereoMatchOptions,
) -> np.ndarray:
    """(K, 3) points of the pairs whose blobs differ in area by ``lopsided_ratio`` (NaN: others).

    A hand before a skin-coloured board is one blob with it in the view where
    they overlap: its centroid moves, and the pair's point re-projected (where
    the refinement's NCC search starts) splits the error between the views,
    so all three estimates miss.  The smaller blob is the hand alone (or its
    visible part, where a nearer object hides the rest in that view).  Its
    skin pixels' grey patch is searched for along its own epipolar line in
    the other view, round the pair's depth (``depths``; as far as the
    refinement's own search), and a peak of at least ``one_view_min_ncc``
    gives the point.
    """
    out = np.full((len(obs), 3), np.nan)
    al, ar = left.areas[obs.left_index], right.areas[obs.right_index]
    for k in np.flatnonzero(np.maximum(al, ar) >= opts.lopsided_ratio * np.minimum(al, ar)):
        side = 0 if al[k] < ar[k] else 1  # the smaller blob's view
        own = left if side == 0 else right
        b = obs.left_index[k] if side == 0 else obs.right_index[k]
        uv = own.centroids[b]
        peak = _peak_on_own_line(
            rig,
            images,
            masks,
            side,
            uv,
            own.boxes[b],
            np.array([depths[k]]),
            opts.refine_search_px,
            opts.refine_rows_px,
        )
        if peak is None or peak[1] < opts.one_view_min_ncc:
            continue
        uvl, uvr = (uv, uv + peak[0]) if side == 0 else (uv + peak[0], uv)
        out[k] = triangulate(rig, uvl[None], uvr[None])[0]
    return out


def one_view_pairs(
    rig: StereoRig,
    left: Blobs,
    right: Blobs,
    images: tuple[np.ndarray, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray],
    obs: StereoBlobs,
    depths: tuple[float, float],
    opts: StereoMatchOptions | None = None,
    radius_m: tuple[float, float] = (0.0, np.inf),
) -> StereoBlobs:
    """Points for blobs whose other view merged them with skin-coloured background.

    A hand before a skin-coloured box is one blob with the box in the view
    where they overlap and a blob of its own in the other, so no pair of
    blobs has similar sizes and the hand has no point.  Each compact blob
    that no pair took is searched for along its epipolar line by the NCC
    of its skin pixels' grey patch (``images``), from the near end of
    ``depths`` (near, far) out to ``max_depth_m``.  It is kept where the
    peak is high and lies within ``depths``, the patch's skin pixels land
    on skin there, that skin belongs to a blob ``one_view_min_growth``
    times as large or larger (the merge), and the blob's metric radius is
    within ``radius_m`` (a hand's).  The other view's index is -1: no blob
    there is this point's own.

    The far end is the caller's to choose: on the tuning renders, pieces
    of skin-coloured background cut by the person's outline pass every
    other test, but lie at the head's depth or behind it, while hands
    merged with the background lie 0.08-0.41 m in front of it.
    """
    opts = opts or StereoMatchOptions()
    found: list[tuple[int, int, np.ndarray, np.ndarray, float, np.ndarray]] = []
    near, far = min(depths), max(depths)
    focal = float(np.sqrt(rig.left.K[0, 0] * rig.left.K[1, 1]))
    for side, (own, other) in enumerate(((left, right), (right, left))):
        taken = np.isin(np.arange(len(own)), obs.left_index if side == 0 else obs.right_index)
        # the point will lie within (near, far): a blob whose radius there cannot be
        # a hand's is not searched for
        r_px = np.sqrt(own.areas / np.pi)
        candidate = (
            ~taken
            & (own.areas >= opts.one_view_min_area_px)
            & (_elongation(own.boxes) <= opts.one_view_max_elongation)
            & (r_px * far / focal >= radius_m[0])
            & (r_px * near / focal <= radius_m[1])
        )
        msrc, mdst = (masks[0], masks[1]) if side == 0 else (masks[1], masks[0])
        for k in np.flatnonzero(candidate):
            uv = own.centroids[k]
            # searched out to the farthest depth, so that skin of the background,
            # whose true match lies behind the person, is not taken at a
            # spurious peak inside the person's depths
            ends = pixel_shift(rig, uv, np.array([near, opts.max_depth_m]))
            half = int(np.ceil(0.5 * abs(ends[0, 0] - ends[1, 0]))) + 2
            peak = _peak_on_own_line(
                rig,
                images,
                masks,
                side,
                uv,
                own.boxes[k],
                np.array([near, opts.max_depth_m]),
                half,
                opts.refine_rows_px,
            )
            if peak is None or peak[1] < opts.one_view_min_ncc:
                continue
            shift = peak[0]
            x, y, w, h = (int(v) for v in own.boxes[k])
            su, sv = int(round(shift[0])), int(round(shift[1]))
            if not (
                0 <= x + su
                and x + w + su <= mdst.shape[1]
                and 0 <= y + sv
                and y + h + sv <= mdst.shape[0]
            ):
                continue
            skin = msrc[y : y + h, x : x + w] > 0
            there = mdst[y + sv : y + h + sv, x + su : x + w + su] > 0
            if skin.sum() == 0 or (skin & there).sum() < opts.one_view_min_overlap * skin.sum():
                continue
            c = uv + shift
            inside = (
                (other.boxes[:, 0] <= c[0])
                & (c[0] < other.boxes[:, 0] + other.boxes[:, 2])
                & (other.boxes[:, 1] <= c[1])
                & (c[1] < other.boxes[:, 1] + other.boxes[:, 3])
                & (other.areas >= opts.one_view_min_growth * own.areas[k])
            )
            if not inside.any():
                continue
            uvl, uvr = (uv, c) if side == 0 else (c, uv)
            found.append((side, int(k), uvl, uvr, float(own.areas[k]), own.boxes[k]))
    if not found:
        return StereoBlobs.empty()
    X = triangulate(rig, np.array([f[2] for f in found]), np.array([f[3] for f in found]))
    keep = np.isfinite(X).all(axis=1) & (X[:, 2] >= near) & (X[:, 2] <= far)
    sides = np.array([f[0] for f in found])
    ks = np.array([f[1] for f in found], dtype=np.intp)
    areas = np.array([f[4] for f in found])
    boxes = np.stack([f[5] for f in found])
    out = StereoBlobs(
        points=X,
        left_index=np.where(sides == 0, ks, -1).astype(np.intp),
        right_index=np.where(sides == 1, ks, -1).astype(np.intp),
        areas=areas,
        epipolar_px=np.zeros(len(found)),
        radius_m=np.sqrt(areas / np.pi) * X[:, 2] / focal,
        elongation=_elongation(boxes),
    )
    keep &= (out.radius_m >= radius_m[0]) & (out.radius_m <= radius_m[1])
    return out.subset(keep)
