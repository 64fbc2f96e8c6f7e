"""Project tracking-frame points into one camera and sample a uint8 image there, fused.

The likelihood projects ~10^4 contour points per camera and layer and reads
the gradient (or skin-closeness) image at each: in numpy that is a dozen
temporaries per call.  One numba loop does the camera transform, OpenCV's
distortion model (k1..k6, p1, p2, s1..s4), the intrinsics and the bilinear
look-up; it equals ``bilinear_lookup(image, project_points(view, X))``.
"""

from __future__ import annotations

import numpy as np

from bimimic.tracking.contour import ViewGeometry, bilinear_lookup, project_points

try:
    import numba
except ImportError:  # pragma: no cover - numba is a declared dependency
    numba = None


def _sample_kernel(X, R, t, K, d, image, out):  # pragma: no cover - compiled
    h, w = image.shape
    k1, k2, p1, p2, k3, k4, k5, k6, s1, s2, s3, s4 = d[:12]
    for n in range(X.shape[0]):
        x = R[0, 0] * X[n, 0] + R[0, 1] * X[n, 1] + R[0, 2] * X[n, 2] + t[0]
        y = R[1, 0] * X[n, 0] + R[1, 1] * X[n, 1] + R[1, 2] * X[n, 2] + t[1]
        z = R[2, 0] * X[n, 0] + R[2, 1] * X[n, 1] + R[2, 2] * X[n, 2] + t[2]
        if not z > 1e-9:  # behind the camera, or NaN
            out[n] = 0.0
            continue
        x /= z
        y /= z
        r2 = x * x + y * y
        r4 = r2 * r2
        r6 = r4 * r2
        radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6)
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x) + s1 * r2 + s2 * r4
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y + s3 * r2 + s4 * r4
        u = K[0, 0] * xd + K[0, 1] * yd + K[0, 2]
        v = K[1, 1] * yd + K[1, 2]
        if not (u >= 0.0 and v >= 0.0 and u <= w - 1.001 and v <= h - 1.001):
            out[n] = 0.0
            continue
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
        out[n] = (top + (bot - top) * fv) / 255.0


if numba is not None:
    _sample_kernel = numba.njit(cache=True, nogil=True)(_sample_kernel)


def sample_image(view: ViewGeometry, image: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Values in [0, 1] of a uint8 image at the projections of points X (..., 3); 0 outside."""
    d = np.zeros(14)
    dist = np.asarray(view.camera.dist, np.float64).ravel()
    d[: dist.size] = dist
    if numba is None or d[12] != 0.0 or d[13] != 0.0 or image.dtype != np.uint8:
        return bilinear_lookup(image, project_points(view, X))
    flat = np.ascontiguousarray(X.reshape(-1, 3), dtype=np.float64)
    out = np.empty(len(flat), np.float32)
    _sample_kernel(flat, view.R, view.t, view.camera.K, d, np.ascontiguousarray(image), out)
    return out.reshape(X.shape[:-1])
