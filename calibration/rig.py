"""The calibrated stereo rig: cameras, projection, triangulation, epipolar geometry.

Conventions (docs/ARCHITECTURE.md): a :class:`Camera` holds the pinhole matrix
``K``, OpenCV distortion coefficients ``dist`` (k1, k2, p1, p2[, k3[, k4, k5, k6
[, s1..s4[, tau_x, tau_y]]]]), and the world -> camera pose ``x_cam = R x_world +
t`` in metres.  A :class:`StereoRig` is two such cameras in one world frame;
without a world pose the world frame is the left camera's.

The stereo measurements of the tracker (Sec. 4 of the paper: the hands and head
found as skin-colour blobs in both images) are turned into 3D points by
:func:`triangulate`; :func:`epipolar_distance` tells whether two blobs can be
the same point.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

try:
    import numba
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None

DATA_DIR = Path(__file__).parent / "data"

#: Distortion vector lengths OpenCV accepts.
DIST_LENGTHS = (0, 4, 5, 8, 12, 14)

#: Convergence for the iterative undistortion: OpenCV's default is a fixed 5
#: iterations, which leaves visible errors towards the corners of a strongly
#: distorted image (e.g. the 4 mm ARMAR-III lenses).
_UNDISTORT_CRITERIA = (3, 100, 1e-12)  # cv2.TERM_CRITERIA_COUNT | EPS


def _frozen_array(value: object, shape: tuple[int, ...] | None, name: str) -> np.ndarray:
    arr = np.array(value, dtype=np.float64)
    if shape is not None:
        if arr.size != int(np.prod(shape)):
            raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        arr = arr.reshape(shape)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """One calibrated camera: intrinsics, distortion, world -> camera pose (m), image size."""

    K: np.ndarray
    dist: np.ndarray
    R: np.ndarray
    t: np.ndarray
    size: tuple[int, int]

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _frozen_array(self.K, (3, 3), "K"))
        dist = _frozen_array(self.dist, None, "dist").ravel()
        if dist.size not in DIST_LENGTHS:
            raise ValueError(f"dist must have one of {DIST_LENGTHS} elements, got {dist.size}")
        dist.setflags(write=False)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "R", _frozen_array(self.R, (3, 3), "R"))
        object.__setattr__(self, "t", _frozen_array(self.t, (3,), "t"))
        w, h = self.size
        object.__setattr__(self, "size", (int(w), int(h)))

    @property
    def width(self) -> int:
        """Image width in px."""
        return self.size[0]

    @property
    def height(self) -> int:
        """Image height in px."""
        return self.size[1]

    @property
    def center(self) -> np.ndarray:
        """Optical centre in world coordinates (m): ``-R^T t``."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """3x4 projection matrix ``K [R | t]`` (no distortion)."""
        return self.K @ np.hstack([self.R, self.t[:, None]])

    @functools.cached_property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return bool(np.any(self.dist != 0.0))

    @functools.cached_property
    def dist14(self) -> np.ndarray:
        """``dist`` padded with zeros to OpenCV's 14 coefficients (read-only)."""
        d = np.zeros(14)
        d[: self.dist.size] = self.dist
        d.setflags(write=False)
        return d

    def with_pose(self, R: np.ndarray, t: np.ndarray) -> Camera:
        """The same camera with another world -> camera pose."""
        return Camera(self.K, self.dist, R, t, self.size)

    def scaled(self, factor: float) -> Camera:
        """The camera for images resized by ``factor`` (pixel-centre convention of cv2.resize)."""
        S = np.diag([factor, factor, 1.0])
        K = S @ self.K
        # cv2.resize maps pixel centres: u' + 0.5 = factor * (u + 0.5)
        K[0, 2] += 0.5 * factor - 0.5
        K[1, 2] += 0.5 * factor - 0.5
        size = (round(self.size[0] * factor), round(self.size[1] * factor))
        return Camera(K, self.dist, self.R, self.t, size)

    def allclose(self, other: Camera, rtol: float = 1e-9, atol: float = 1e-9) -> bool:
        """Element-wise equality within tolerances (dataclass ``==`` is identity for arrays)."""
        n = max(self.dist.size, other.dist.size)
        d1 = np.pad(self.dist, (0, n - self.dist.size))
        d2 = np.pad(other.dist, (0, n - other.dist.size))
        return (
            self.size == other.size
            and np.allclose(self.K, other.K, rtol, atol)
            and np.allclose(d1, d2, rtol, atol)
            and np.allclose(self.R, other.R, rtol, atol)
            and np.allclose(self.t, other.t, rtol, atol)
        )


@dataclass(frozen=True, eq=False)
class StereoRig:
    """Two calibrated cameras in one world frame (world = left camera unless posed)."""

    left: Camera
    right: Camera

    @property
    def relative_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R, T)`` of the right camera relative to the left: ``x_right = R x_left + T`` (m)."""
        R = self.right.R @ self.left.R.T
        T = self.right.t - R @ self.left.t
        return R, T

    @property
    def baseline_m(self) -> float:
        """Distance between the two optical centres (m)."""
        return float(np.linalg.norm(self.right.center - self.left.center))

    @property
    def world_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """``(world_R, world_t)``: ``x_left = world_R x_world + world_t``."""
        return self.left.R, self.left.t

    @property
    def size(self) -> tuple[int, int]:
        """Image size (w, h) of the left camera."""
        return self.left.size

    @classmethod
    def from_relative(
        cls,
        K1: np.ndarray,
        D1: np.ndarray,
        K2: np.ndarray,
        D2: np.ndarray,
        R: np.ndarray,
        T: np.ndarray,
        size: tuple[int, int],
        world_R: np.ndarray | None = None,
        world_t: np.ndarray | None = None,
        size_right: tuple[int, int] | None = None,
    ) -> StereoRig:
        """Build from OpenCV stereo parameters (x_right = R x_left + T, metres) and a world pose."""
        wR = np.eye(3) if world_R is None else np.asarray(world_R, float).reshape(3, 3)
        wt = np.zeros(3) if world_t is None else np.asarray(world_t, float).reshape(3)
        R = np.asarray(R, float).reshape(3, 3)
        T = np.asarray(T, float).reshape(3)
        left = Camera(K1, D1, wR, wt, size)
        right = Camera(K2, D2, R @ wR, R @ wt + T, size_right or size)
        return cls(left, right)

    def with_world_pose(self, world_R: np.ndarray, world_t: np.ndarray) -> StereoRig:
        """The same rig with a new world frame: ``x_left = world_R x_world + world_t``."""
        R, T = self.relative_pose
        return StereoRig.from_relative(
            self.left.K,
            self.left.dist,
            self.right.K,
            self.right.dist,
            R,
            T,
            self.left.size,
            world_R,
            world_t,
            self.right.size,
        )

    def in_left_frame(self) -> StereoRig:
        """The same rig with the world frame moved to the left camera."""
        return self.with_world_pose(np.eye(3), np.zeros(3))

    def scaled(self, factor: float) -> StereoRig:
        """The rig for images resized by ``factor``."""
        return StereoRig(self.left.scaled(factor), self.right.scaled(factor))

    def allclose(self, other: StereoRig, rtol: float = 1e-9, atol: float = 1e-9) -> bool:
        """Both cameras equal within tolerances."""
        return self.left.allclose(other.left, rtol, atol) and self.right.allclose(
            other.right, rtol, atol
        )


# --------------------------------------------------------------------------- projection


def _as_points(X: np.ndarray, dim: int, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim == 1 and X.size == dim:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != dim:
        raise ValueError(f"{name} must have shape (N, {dim}), got {X.shape}")
    return X


def to_camera(camera: Camera, X_world: np.ndarray) -> np.ndarray:
    """World points (N,3) -> camera-frame points (N,3)."""
    X = _as_points(X_world, 3, "X_world")
    return X @ camera.R.T + camera.t


def brown_conrady(x, y, k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4):
    """OpenCV's distortion (Brown-Conrady, rational, thin prism) of normalized x, y.

    Plain arithmetic, so it takes numpy arrays or floats, and numba compiles
    it as it is (``tracking.contour``'s fused sampling loop calls it).
    """
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4
    return xd, yd


def plumb_bob(x, y, k1, k2, p1, p2):
    """:func:`brown_conrady` with k3..k6 and s1..s4 zero, equal to it bit for bit.

    The terms left out add +0.0 and the denominator is exactly 1.0; that
    division was a third of the tracker's contour loops' time.
    """
    r2 = x * x + y * y
    radial = 1.0 + k1 * r2 + k2 * (r2 * r2)
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return xd, yd


def only_plumb_bob(d) -> bool:
    """Whether of OpenCV's 14 coefficients ``d`` only k1, k2, p1, p2 may be non-zero."""
    for k in range(4, 12):
        if d[k] != 0.0:
            return False
    return True


def distort_point(x, y, d, plain):  # pragma: no cover - compiled
    """One normalized point through OpenCV's model, ``d`` its first 12 coefficients (an
    array or a tuple), ``plain`` = :func:`only_plumb_bob` of them: the compiled loops' one
    distortion (``project_camera_points`` here, ``tracking.contour``'s look-ups)."""
    if plain:
        return _plumb_bob_jit(x, y, d[0], d[1], d[2], d[3])
    return _brown_conrady_jit(
        x, y, d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11]
    )


def _project_kernel(X, K, d, distorted, out):  # pragma: no cover - compiled
    """:func:`project_camera_points`' numpy arithmetic per point, in the same order."""
    plain = only_plumb_bob_jit(d)
    for n in range(X.shape[0]):
        z = X[n, 2]
        x = X[n, 0] / z
        y = X[n, 1] / z
        if distorted:
            x, y = distort_point_jit(x, y, d, plain)
        if z <= 1e-9:
            out[n, 0] = np.nan
            out[n, 1] = np.nan
        else:
            out[n, 0] = K[0, 0] * x + K[0, 1] * y + K[0, 2]
            out[n, 1] = K[1, 1] * y + K[1, 2]


#: the compiled forms, for the loops of other modules too (None without numba)
only_plumb_bob_jit = distort_point_jit = None
if numba is not None:
    # error_model numpy: x / 0 is inf or NaN, as numpy gives, not ZeroDivisionError
    _jit = functools.partial(numba.njit, cache=True, nogil=True, error_model="numpy")
    _plumb_bob_jit = _jit(inline="always")(plumb_bob)
    _brown_conrady_jit = _jit(inline="always")(brown_conrady)
    only_plumb_bob_jit = _jit(inline="always")(only_plumb_bob)
    distort_point_jit = _jit(inline="always")(distort_point)
    _project_kernel = _jit(_project_kernel)


def distort_normalized(xy: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """Apply OpenCV's Brown-Conrady (+ rational, thin-prism) model to normalized coords (N,2)."""
    d = np.zeros(14)
    d[: dist.size] = dist
    tx, ty = d[12], d[13]
    xd, yd = brown_conrady(xy[:, 0], xy[:, 1], *d[:12])
    out = np.stack([xd, yd], axis=1)
    if tx != 0.0 or ty != 0.0:
        # the tilted-sensor model is rare; OpenCV is the reference for it
        import cv2

        pts = np.column_stack([xy, np.ones(len(xy))])
        uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), np.eye(3), d)
        out = uv.reshape(-1, 2)
    return out


def project_camera_points(camera: Camera, X_cam: np.ndarray) -> np.ndarray:
    """Camera-frame points (N,3) -> distorted pixels (N,2); NaN for points at or behind z=0."""
    X = _as_points(X_cam, 3, "X_cam")
    d = camera.dist14
    if numba is not None and d[12] == 0.0 and d[13] == 0.0:
        # numpy's two dozen temporaries cost ~130 us even for a few points
        out = np.empty((len(X), 2))
        _project_kernel(np.ascontiguousarray(X), camera.K, d, camera.has_distortion, out)
        return out
    z = X[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = X[:, :2] / z[:, None]
    if camera.has_distortion:
        xy = distort_normalized(xy, camera.dist)
    K = camera.K
    uv = np.empty_like(xy)
    uv[:, 0] = K[0, 0] * xy[:, 0] + K[0, 1] * xy[:, 1] + K[0, 2]
    uv[:, 1] = K[1, 1] * xy[:, 1] + K[1, 2]
    uv[z <= 1e-9] = np.nan
    return uv


def project(camera: Camera, X_world: np.ndarray) -> np.ndarray:
    """World points (N,3) -> pixels (N,2) with distortion (vectorized, = cv2.projectPoints).

    Points at or behind the camera's z = 0 plane give NaN rather than a
    mirrored, meaningless pixel.
    """
    return project_camera_points(camera, to_camera(camera, X_world))


def project_stereo(rig: StereoRig, X_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (N,3) -> (left pixels (N,2), right pixels (N,2))."""
    return project(rig.left, X_world), project(rig.right, X_world)


def in_image(camera: Camera, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """(N,) bool: the pixel lies inside the image (minus ``margin`` px)."""
    uv = _as_points(uv, 2, "uv")
    w, h = camera.size
    with np.errstate(invalid="ignore"):
        return (
            (uv[:, 0] >= -0.5 + margin)
            & (uv[:, 0] <= w - 0.5 - margin)
            & (uv[:, 1] >= -0.5 + margin)
            & (uv[:, 1] <= h - 0.5 - margin)
        )


# --------------------------------------------------------------------------- undistortion


def undistort_points(camera: Camera, uv: np.ndarray, pixels: bool = False) -> np.ndarray:
    """Distorted pixels (N,2) -> normalized coords (or undistorted pixels with the same K)."""
    uv = _as_points(uv, 2, "uv")
    if len(uv) == 0:
        return np.zeros((0, 2))
    if not camera.has_distortion:
        if pixels:
            return uv.copy()
        Kinv = np.linalg.inv(camera.K)
        return uv @ Kinv[:2, :2].T + Kinv[:2, 2]
    import cv2

    P = camera.K if pixels else None
    out = cv2.undistortPoints(
        uv.reshape(-1, 1, 2), camera.K, camera.dist, None, None, P, _UNDISTORT_CRITERIA
    )
    return out.reshape(-1, 2).astype(np.float64)


# --------------------------------------------------------------------------- triangulation


def _rays(camera: Camera, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins (3,) and unit directions (N,3) in world coordinates."""
    xy = undistort_points(camera, uv)
    d = np.column_stack([xy, np.ones(len(xy))]) @ camera.R  # R^T [x y 1]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return camera.center, d


def pixel_shift(rig: StereoRig, uv: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """(D, 2) where the right camera sees left pixel uv (2,) at left-camera depths z (D,), minus uv."""
    uv = np.asarray(uv, np.float64).reshape(2)
    z = np.atleast_1d(np.asarray(depths, np.float64))
    x, y = undistort_points(rig.left, uv[None])[0]
    X_left = np.column_stack([x * z, y * z, z])
    X = (X_left - rig.left.t) @ rig.left.R  # R^T (x - t): the world frame
    return project(rig.right, X) - uv[None]


def triangulate(
    rig: StereoRig,
    uv_left: np.ndarray,
    uv_right: np.ndarray,
    method: Literal["dlt", "midpoint"] = "dlt",
) -> np.ndarray:
    """Pixel pairs (N,2),(N,2) -> world points (N,3).

    ``"dlt"`` is OpenCV's linear triangulation (cv2.triangulatePoints) on the
    undistorted normalized coordinates; ``"midpoint"`` is the midpoint of the
    shortest segment between the two viewing rays, as IVT's stereo calibration
    computes it.  Pixels are undistorted first; NaN input gives NaN output.
    """
    uvL = _as_points(uv_left, 2, "uv_left")
    uvR = _as_points(uv_right, 2, "uv_right")
    if len(uvL) != len(uvR):
        raise ValueError(f"uv_left has {len(uvL)} points, uv_right {len(uvR)}")
    out = np.full((len(uvL), 3), np.nan)
    ok = np.all(np.isfinite(uvL), axis=1) & np.all(np.isfinite(uvR), axis=1)
    if not ok.any():
        return out
    if method == "dlt":
        import cv2

        xl = undistort_points(rig.left, uvL[ok])
        xr = undistort_points(rig.right, uvR[ok])
        P1 = np.hstack([rig.left.R, rig.left.t[:, None]])
        P2 = np.hstack([rig.right.R, rig.right.t[:, None]])
        Xh = cv2.triangulatePoints(P1, P2, xl.T.copy(), xr.T.copy())
        with np.errstate(divide="ignore", invalid="ignore"):
            out[ok] = (Xh[:3] / Xh[3]).T
    elif method == "midpoint":
        cL, dL = _rays(rig.left, uvL[ok])
        cR, dR = _rays(rig.right, uvR[ok])
        # minimise |cL + s dL - cR - u dR| over s, u (unit directions)
        w0 = cL - cR
        b = np.einsum("ij,ij->i", dL, dR)
        d = dL @ w0
        e = dR @ w0
        denom = 1.0 - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (b * e - d) / denom
            u = (e - b * d) / denom
        out[ok] = 0.5 * ((cL + s[:, None] * dL) + (cR + u[:, None] * dR))
    else:
        raise ValueError(f"unknown triangulation method {method!r}: use 'dlt' or 'midpoint'")
    return out


# --------------------------------------------------------------------------- epipolar geometry


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def essential_matrix(rig: StereoRig) -> np.ndarray:
    """E = [T]x R for normalized coordinates: x_right^T E x_left = 0."""
    R, T = rig.relative_pose
    return _skew(T) @ R


def fundamental_matrix(rig: StereoRig) -> np.ndarray:
    """F for undistorted pixel coordinates: u_right^T F u_left = 0 (scaled to ||F|| = 1)."""
    F = np.linalg.inv(rig.right.K).T @ essential_matrix(rig) @ np.linalg.inv(rig.left.K)
    return F / np.linalg.norm(F)


def epipolar_distance(rig: StereoRig, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
    """(N,) symmetric epipolar distance in px of pixel pairs, after undistortion.

    The mean of the right point's distance to the left point's epipolar line
    and the left point's distance to the right point's line.
    """
    uvL = _as_points(uv_left, 2, "uv_left")
    uvR = _as_points(uv_right, 2, "uv_right")
    if len(uvL) != len(uvR):
        raise ValueError(f"uv_left has {len(uvL)} points, uv_right {len(uvR)}")
    F = fundamental_matrix(rig)
    xl = np.column_stack([undistort_points(rig.left, uvL, pixels=True), np.ones(len(uvL))])
    xr = np.column_stack([undistort_points(rig.right, uvR, pixels=True), np.ones(len(uvR))])
    lr = xl @ F.T  # lines in the right image
    ll = xr @ F  # lines in the left image
    alg = np.abs(np.einsum("ij,ij->i", xr, lr))
    with np.errstate(divide="ignore", invalid="ignore"):
        d_r = alg / np.hypot(lr[:, 0], lr[:, 1])
        d_l = alg / np.hypot(ll[:, 0], ll[:, 1])
    return 0.5 * (d_r + d_l)


def reprojection_error(
    rig: StereoRig, X: np.ndarray, uv_left: np.ndarray, uv_right: np.ndarray
) -> np.ndarray:
    """(N,) mean of the left and right reprojection errors (px) of world points."""
    pl, pr = project_stereo(rig, X)
    return 0.5 * (np.linalg.norm(pl - uv_left, axis=1) + np.linalg.norm(pr - uv_right, axis=1))


# --------------------------------------------------------------------------- shipped rigs


@functools.cache
def default_rig() -> StereoRig:
    """The real ARMAR-III stereo head, 640x480 (IVT ``camera_armar_640x480.txt``).

    Its world frame is the calibration pattern, about 1.7 m in front of the
    cameras; use ``rig.in_left_frame()`` for a left-camera world.
    """
    from bimimic.calibration.formats import read_ivt

    return read_ivt(DATA_DIR / "camera_armar_640x480.txt")


@functools.cache
def armar_wide_rig() -> StereoRig:
    """The ARMAR-III head with its 4 mm wide-angle lenses, 640x480 (strong distortion)."""
    from bimimic.calibration.formats import read_ivt

    return read_ivt(DATA_DIR / "camera_armar_640x480_4mm.txt")
