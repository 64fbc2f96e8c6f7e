"""Projected model contour and its gradient look-up (Sec. 4: the g_m, m = 1..M_g).

Each limb of the body model is a truncated cone (capsule) from a start to an
end point with two radii.  Seen from a camera centre C, its silhouette edges
at axis point p(t) lie at p(t) +- r(t) n with n = unit(axis x (p(t) - C)):
the two lines where the view rays graze the cone (exact for a cylinder).
Everything is vectorized over particles x limbs x samples.

The likelihood projects ~10^4 contour points per camera and layer and reads
the gradient (or skin-closeness) image at each: :func:`sample_image` does the
camera transform, OpenCV's distortion model (k1..k6, p1, p2, s1..s4), the
intrinsics and the bilinear look-up in one numba loop; it equals
``bilinear_lookup(image, project_points(view, X))`` without its dozen
temporaries.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bimimic.calibration.rig import (
    Camera,
    distort_point_jit,
    only_plumb_bob_jit,
    project_camera_points,
)

try:
    import numba
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None


def _camera(R, t, K, d):  # pragma: no cover - compiled
    """The camera as one tuple: R (9), t (3), fx, skew, cx, fy, cy, k1..s4 (12), plumb bob.

    Unpacked once per kernel call: reading R, K and the distortion out of
    their arrays at every sample cost the loops half their time.  "Plumb
    bob": only k1, k2, p1, p2 are non-zero (the ARMAR-III rig's model).
    """
    return (
        (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1], R[2, 2]),
        (t[0], t[1], t[2]),
        (K[0, 0], K[0, 1], K[0, 2], K[1, 1], K[1, 2]),
        (d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11]),
        only_plumb_bob_jit(d),
    )


def _sample_at(x0, x1, x2, cam, image):  # pragma: no cover - compiled
    """One tracking-frame point's bilinear image value in [0, 1]; 0 behind or outside."""
    h, w = image.shape
    R, t, K, d, plumb_bob = cam
    x = R[0] * x0 + R[1] * x1 + R[2] * x2 + t[0]
    y = R[3] * x0 + R[4] * x1 + R[5] * x2 + t[1]
    z = R[6] * x0 + R[7] * x1 + R[8] * x2 + t[2]
    if not z > 1e-9:  # behind the camera, or NaN
        return 0.0
    xd, yd = distort_point_jit(x / z, y / z, d, plumb_bob)
    u = K[0] * xd + K[1] * yd + K[2]
    v = K[3] * yd + K[4]
    if not (u >= 0.0 and v >= 0.0 and u <= w - 1.001 and v <= h - 1.001):
        return 0.0
    u0 = int(u)
    v0 = int(v)
    fu = u - u0
    fv = v - v0
    a = float(image[v0, u0])
    b = float(image[v0, u0 + 1])
    c = float(image[v0 + 1, u0])
    e = float(image[v0 + 1, u0 + 1])
    top = a + (b - a) * fu
    bot = c + (e - c) * fu
    return (top + (bot - top) * fv) / 255.0


def _sample_kernel(X, R, t, K, d, image, out):  # pragma: no cover - compiled
    cam = _camera(R, t, K, d)
    for n in range(X.shape[0]):
        out[n] = _sample_at(X[n, 0], X[n, 1], X[n, 2], cam, image)


def _cone_means_kernel(
    start, end, r_start, r_end, centre, ts, R, t, K, d, image, out
):  # pragma: no cover - compiled
    """out[p, l] += mean image value on limb l's two silhouette lines (silhouette_points')."""
    cam = _camera(R, t, K, d)
    for p in range(start.shape[0]):
        for j in range(start.shape[1]):
            a0 = end[p, j, 0] - start[p, j, 0]
            a1 = end[p, j, 1] - start[p, j, 1]
            a2 = end[p, j, 2] - start[p, j, 2]
            w0 = start[p, j, 0] - centre[0]
            w1 = start[p, j, 1] - centre[1]
            w2 = start[p, j, 2] - centre[2]
            n0 = a1 * w2 - a2 * w1
            n1 = a2 * w0 - a0 * w2
            n2 = a0 * w1 - a1 * w0
            norm = max(np.sqrt(n0 * n0 + n1 * n1 + n2 * n2), 1e-12)
            n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
            acc = 0.0
            for side in (1.0, -1.0):
                for k in range(ts.shape[0]):
                    f = ts[k]
                    r = side * (r_start[j] + f * (r_end[j] - r_start[j]))
                    acc += np.float32(
                        _sample_at(
                            start[p, j, 0] + f * a0 + r * n0,
                            start[p, j, 1] + f * a1 + r * n1,
                            start[p, j, 2] + f * a2 + r * n2,
                            cam,
                            image,
                        )
                    )
            out[p, j] += acc / (2 * ts.shape[0])


def _sphere_means_kernel(
    c, radius, centre, cos, sin, R, t, K, d, image, out
):  # pragma: no cover - compiled
    """out[p, j] += mean image value on the outline circle of sphere j of particle p."""
    cam = _camera(R, t, K, d)
    for p in range(c.shape[0]):
        for j in range(c.shape[1]):
            v0, v1, v2 = c[p, j, 0] - centre[0], c[p, j, 1] - centre[1], c[p, j, 2] - centre[2]
            nv = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            v0, v1, v2 = v0 / nv, v1 / nv, v2 / nv
            a0, a2 = -v2, v0  # v x (0, 1, 0)
            na = max(np.sqrt(a0 * a0 + a2 * a2), 1e-12)
            a0, a2 = a0 / na, a2 / na
            b0, b1, b2 = v1 * a2, v2 * a0 - v0 * a2, -v1 * a0  # v x a
            r = radius[j]
            acc = 0.0
            for k in range(cos.shape[0]):
                acc += np.float32(
                    _sample_at(
                        c[p, j, 0] + r * (cos[k] * a0 + sin[k] * b0),
                        c[p, j, 1] + r * (sin[k] * b1),
                        c[p, j, 2] + r * (cos[k] * a2 + sin[k] * b2),
                        cam,
                        image,
                    )
                )
            out[p, j] += acc / cos.shape[0]


if numba is not None:
    _camera = numba.njit(cache=True, nogil=True, inline="always")(_camera)
    _sample_at = numba.njit(cache=True, nogil=True, inline="always")(_sample_at)
    _sample_kernel = numba.njit(cache=True, nogil=True)(_sample_kernel)
    _cone_means_kernel = numba.njit(cache=True, nogil=True)(_cone_means_kernel)
    _sphere_means_kernel = numba.njit(cache=True, nogil=True)(_sphere_means_kernel)


@dataclass(frozen=True)
class ViewGeometry:
    """A camera seen from the tracking frame: x_cam = R x + t, centre C."""

    camera: Camera
    R: np.ndarray  # (3,3) tracking frame -> camera
    t: np.ndarray  # (3,)
    centre: np.ndarray  # (3,) camera centre in the tracking frame

    @classmethod
    def of(cls, camera: Camera, R_track: np.ndarray, t_track: np.ndarray) -> ViewGeometry:
        """``R_track, t_track``: the tracking frame -> world transform."""
        # x_cam = Rc (R_track x + t_track) + tc
        R = camera.R @ R_track
        t = camera.R @ t_track + camera.t
        return cls(camera, R, t, -R.T @ t)


def silhouette_points(
    start: np.ndarray,
    end: np.ndarray,
    r_start: np.ndarray,
    r_end: np.ndarray,
    centre: np.ndarray,
    samples: int,
) -> np.ndarray:
    """(P, L, 2*samples, 3) points on the two silhouette lines of each limb.

    ``start, end``: (P, L, 3) axis end points; ``r_start, r_end``: (L,) radii.
    The offset direction at a sample p is axis x (p - centre); with p = start
    + t axis that is axis x (start - centre) for every t, one per limb.
    """
    t = (np.arange(samples) + 0.5) / samples
    axis = end - start
    p = start[:, :, None, :] + t[None, None, :, None] * axis[:, :, None, :]
    r = r_start[:, None] + t[None, :] * (r_end - r_start)[:, None]  # (L, S)
    n = np.cross(axis, start - centre)  # (P, L, 3)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    off = r[None, :, :, None] * n[:, :, None, :]
    return np.concatenate([p + off, p - off], axis=2)


def project_points(view: ViewGeometry, X: np.ndarray) -> np.ndarray:
    """Tracking-frame points (..., 3) -> distorted pixels (..., 2), NaN behind the camera."""
    shape = X.shape[:-1]
    Xc = X.reshape(-1, 3) @ view.R.T + view.t
    return project_camera_points(view.camera, Xc).reshape(*shape, 2)


def bilinear_lookup(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples of a 2D image at pixels uv (..., 2) in [0,1] (uint8/255); 0 outside."""
    h, w = image.shape
    u = uv[..., 0].ravel()
    v = uv[..., 1].ravel()
    inside = (u >= 0) & (v >= 0) & (u <= w - 1.001) & (v <= h - 1.001)  # NaN is False
    u = np.where(inside, u, 0.0)
    v = np.where(inside, v, 0.0)
    u0 = u.astype(np.intp)
    v0 = v.astype(np.intp)
    fu = u - u0
    fv = v - v0
    flat = image.ravel()
    i = v0 * w + u0
    a = flat[i].astype(np.float32)
    b = flat[i + 1].astype(np.float32)
    c = flat[i + w].astype(np.float32)
    d = flat[i + w + 1].astype(np.float32)
    top = a + (b - a) * fu
    bot = c + (d - c) * fu
    val = (top + (bot - top) * fv) * inside
    scale = np.float32(1.0 / 255.0) if image.dtype == np.uint8 else np.float32(1.0)
    return (val * scale).reshape(uv.shape[:-1])


def _kernel_args(view: ViewGeometry, image: np.ndarray) -> tuple | None:
    """(R, t, K, distortion[14], image) for the numba kernels; None where numpy must do it."""
    d = view.camera.dist14
    if numba is None or d[12] != 0.0 or d[13] != 0.0 or image.dtype != np.uint8:
        return None  # no numba, a tilted sensor (tau_x, tau_y) or a float image
    return view.R, view.t, view.camera.K, d, np.ascontiguousarray(image)


def sample_image(view: ViewGeometry, image: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Values in [0, 1] of a uint8 image at the projections of points X (..., 3); 0 outside."""
    args = _kernel_args(view, image)
    if args is None:
        return bilinear_lookup(image, project_points(view, X))
    flat = np.ascontiguousarray(X.reshape(-1, 3), dtype=np.float64)
    out = np.empty(len(flat), np.float32)
    _sample_kernel(flat, *args, out)
    return out.reshape(X.shape[:-1])


def sphere_outline(c: np.ndarray, r: float, centre: np.ndarray, n: int) -> np.ndarray:
    """(P, n, 3) points on the outline circle of spheres (P,3) of radius r seen from ``centre``."""
    v = c - centre
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    a = np.cross(v, np.array([0.0, 1.0, 0.0]))
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    b = np.cross(v, a)
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return c[:, None, :] + r * (
        np.cos(ang)[None, :, None] * a[:, None, :] + np.sin(ang)[None, :, None] * b[:, None, :]
    )


def cone_contour_means(
    view: ViewGeometry,
    image: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    r_start: np.ndarray,
    r_end: np.ndarray,
    samples: int,
) -> np.ndarray:
    """(P, L) mean of ``image`` (uint8, as [0, 1]) on each limb's projected silhouette lines.

    ``sample_image`` of :func:`silhouette_points`, averaged per limb, in one
    numba loop that never builds the (P, L, 2 samples, 3) points.
    """
    args = _kernel_args(view, image)
    if args is None:
        X = silhouette_points(start, end, r_start, r_end, view.centre, samples)
        return sample_image(view, image, X).mean(axis=2, dtype=np.float64)
    out = np.zeros(start.shape[:2])
    ts = (np.arange(samples) + 0.5) / samples
    f64 = np.float64
    _cone_means_kernel(
        np.ascontiguousarray(start, f64),
        np.ascontiguousarray(end, f64),
        np.ascontiguousarray(r_start, f64),
        np.ascontiguousarray(r_end, f64),
        np.ascontiguousarray(view.centre, f64),
        ts,
        *args,
        out,
    )
    return out


def sphere_contour_means(
    view: ViewGeometry, image: np.ndarray, c: np.ndarray, r: np.ndarray, n: int
) -> np.ndarray:
    """(P, S) mean of ``image`` (uint8, as [0, 1]) on each sphere's projected :func:`sphere_outline`.

    ``c`` (P, S, 3): the S spheres' centres per particle, ``r`` (S,) their
    radii; one numba loop that never builds the outline points.
    """
    r = np.asarray(r, np.float64)
    args = _kernel_args(view, image)
    if args is None:
        return np.stack(
            [
                sample_image(view, image, sphere_outline(c[:, j], r[j], view.centre, n)).mean(
                    axis=1, dtype=np.float64
                )
                for j in range(c.shape[1])
            ],
            axis=1,
        )
    out = np.zeros(c.shape[:2])
    _sphere_means_kernel(
        np.ascontiguousarray(c, np.float64),
        np.ascontiguousarray(r),
        np.ascontiguousarray(view.centre, np.float64),
        *_circle(n),
        *args,
        out,
    )
    return out


@functools.lru_cache(maxsize=8)
def _circle(n: int) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of n angles round the circle (read-only: shared by every call)."""
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    cos, sin = np.cos(ang), np.sin(ang)
    cos.setflags(write=False)
    sin.setflags(write=False)
    return cos, sin


def contour_uv(
    view: ViewGeometry,
    start: np.ndarray,
    end: np.ndarray,
    r_start: np.ndarray,
    r_end: np.ndarray,
    samples: int,
) -> np.ndarray:
    """(P, L, 2*samples, 2) pixels of the projected limb silhouettes in one camera."""
    pts = silhouette_points(start, end, r_start, r_end, view.centre, samples)
    return project_points(view, pts)


def mean_over_views(
    contour_means: Callable[..., np.ndarray],
    views: list[ViewGeometry],
    images: list[np.ndarray],
    *limbs: object,
) -> np.ndarray:
    """``contour_means(view, image, *limbs)`` averaged over the cameras (Sec. 4's (1/M_g) sum g_m).

    ``contour_means`` is :func:`cone_contour_means` or :func:`sphere_contour_means`.
    """
    total = contour_means(views[0], images[0], *limbs)
    for view, image in zip(views[1:], images[1:], strict=True):
        total = total + contour_means(view, image, *limbs)
    return total / len(views)


def limb_contour_means(
    views: list[ViewGeometry],
    images: list[np.ndarray],
    cone_start: np.ndarray,
    cone_end: np.ndarray,
    cone_r: tuple[np.ndarray, np.ndarray],
    sphere_centre: np.ndarray,
    sphere_r: np.ndarray,
    samples: int,
) -> np.ndarray:
    """(P, C+S) each cone's then each sphere's contour mean, averaged over the cameras.

    ``cone_start``/``cone_end`` (P, C, 3) with radii ``cone_r`` ((C,), (C,)),
    ``sphere_centre`` (P, S, 3) with radii ``sphere_r`` (S,); ``samples`` per
    silhouette line of a cone, twice that round a sphere.
    """
    cones = mean_over_views(
        cone_contour_means, views, images, cone_start, cone_end, *cone_r, samples
    )
    spheres = mean_over_views(
        sphere_contour_means, views, images, sphere_centre, sphere_r, 2 * samples
    )
    return np.concatenate([cones, spheres], axis=1)


def render_limbs(
    image: np.ndarray,
    view: ViewGeometry,
    limbs: list[tuple[np.ndarray, np.ndarray, float, float, tuple[int, int, int]]],
) -> np.ndarray:
    """Paint capsules (start, end, r_start, r_end, BGR colour) into ``image``, far to near.

    A plain painter's-algorithm raster of the model's volumes: used to make
    test images and to draw the estimate; not part of the likelihood.
    """
    import cv2

    f = float(view.camera.K[0, 0])
    order = []
    for k, (a, b, _, _, _) in enumerate(limbs):
        z = ((np.asarray(a) + np.asarray(b)) / 2 @ view.R.T + view.t)[2]
        order.append((z, k))
    for _, k in sorted(order, reverse=True):
        a, b, ra, rb, colour = limbs[k]
        a, b = np.asarray(a, float), np.asarray(b, float)
        for c, r in ((a, ra), (b, rb)):
            uv = project_points(view, c[None])[0]
            z = (c @ view.R.T + view.t)[2]
            if np.isfinite(uv).all() and z > 0:
                cv2.circle(
                    image,
                    tuple(np.round(uv).astype(int)),
                    max(1, round(f * r / z)),
                    colour,
                    -1,
                    cv2.LINE_AA,
                )
        if np.linalg.norm(b - a) > 1e-9:
            sil = silhouette_points(
                a[None, None], b[None, None], np.array([ra]), np.array([rb]), view.centre, 8
            )[0, 0]
            uv = project_points(view, sil)
            if np.isfinite(uv).all():
                poly = np.concatenate([uv[:8], uv[8:][::-1]])
                cv2.fillPoly(image, [np.round(poly).astype(np.int32)], colour, cv2.LINE_AA)
    return image
