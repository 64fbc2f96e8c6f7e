"""The torso's yaw from the shoulders' stereo depth (beyond the paper; measured).

The body model's torso, neck and head are rotationally symmetric, so only the
shoulders show which way a person is turned: a turn of 18 deg puts one
shoulder 6 cm nearer the cameras and the other 6 cm further, about one pixel
of disparity each at 2.2 m with the ARMAR-III head's baseline, which the
blurred gradient cue hardly feels.  The sleeve's outer edge just below each
shoulder is a sharp, near-vertical step between the sleeve and whatever lies
behind it.  Found in both views by the sleeve's colour, row by row with
sub-pixel crossings, and triangulated, it gives each upper arm's depth near
its shoulder to about a centimetre; the depth difference of the two shoulders
against the model's is the yaw the model lacks (docs/TRACKING.md, "The
torso's yaw from the shoulders' depth").
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from bimimic.calibration.rig import StereoRig, triangulate

#: the fractions of the upper arm, from the shoulder toward the elbow, whose rows are scanned
ROW_FRACTIONS = np.linspace(0.0, 0.15, 8)
#: the row whose patch across the arm gives the sleeve's colour (6 % of the way down)
COLOUR_ROW = 3


def sleeve_colour(
    image: np.ndarray, uv: np.ndarray, half_width: float, half_height: int = 2
) -> np.ndarray | None:
    """(3,) median Lab colour (OpenCV's 8-bit Lab) of the patch round uv (2,), ``half_width``
    px to each side (across the arm); None off the image."""
    h, w = image.shape[:2]
    u, v = int(round(float(uv[0]))), int(round(float(uv[1])))
    hw = max(int(round(half_width)), 1)
    if not (hw <= u < w - hw and half_height <= v < h - half_height):
        return None
    patch = image[v - half_height : v + half_height + 1, u - hw : u + hw + 1]
    lab = cv2.cvtColor(patch, cv2.COLOR_BGR2LAB).reshape(-1, 3).astype(np.float32)
    return np.median(lab, axis=0)


def sleeve_bgr(lab: np.ndarray) -> np.ndarray:
    """(3,) the BGR colour of a (3,) OpenCV 8-bit Lab colour (:func:`sleeve_colour`'s)."""
    px = np.clip(np.round(np.asarray(lab, np.float64)), 0, 255).astype(np.uint8)
    return cv2.cvtColor(px.reshape(1, 1, 3), cv2.COLOR_LAB2BGR)[0, 0].astype(np.float64)


def outer_edges(
    image: np.ndarray,
    uv: np.ndarray,
    outward: np.ndarray,
    colour: np.ndarray,
    threshold: float,
    out_px: np.ndarray,
    in_px: np.ndarray,
) -> np.ndarray:
    """(N, 2) where the run of ``colour`` round each uv (N, 2) ends on its row, toward ``outward``.

    ``outward`` (N,) is +1 (toward larger u) or -1.  A pixel is the colour
    where its Lab colour lies within ``threshold`` of ``colour``.  On each
    row, the run starts at uv or, where uv is not the colour (the model's
    arm lies beside the real one), at the colour's nearest pixel within
    ``in_px`` (N,) inward or outward; where the run ends outward, the edge
    is the sub-pixel point half-way in colour distance to what lies
    beyond.  NaN where no pixel of the colour is that near, the run does
    not end within ``out_px`` (N,) of uv, or the scan leaves the image.
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    out = np.full((len(uv), 2), np.nan)
    if not len(uv) or not np.isfinite(uv).all():
        return out
    h, w = image.shape[:2]
    n_in = np.ceil(np.asarray(in_px, float)).astype(int)
    n_out = np.ceil(np.asarray(out_px, float)).astype(int)
    k = np.arange(-int(n_in.max()), int(n_out.max()) + 1)
    sign = np.where(np.asarray(outward) >= 0, 1, -1)
    x0 = np.round(uv[:, 0]).astype(int)
    y = np.round(uv[:, 1]).astype(int)
    xs = x0[:, None] + sign[:, None] * k[None]
    valid = (y >= 0) & (y < h) & (xs.min(axis=1) >= 0) & (xs.max(axis=1) < w)
    if not valid.any():
        return out
    X, Y, K = xs[valid], y[valid], k[None]
    bx0, by0 = int(X.min()), int(Y.min())
    # only the scanned box is converted: a few thousand pixels, not the frame
    lab = cv2.cvtColor(image[by0 : Y.max() + 1, bx0 : X.max() + 1], cv2.COLOR_BGR2LAB)
    d = np.linalg.norm(lab[Y[:, None] - by0, X - bx0].astype(np.float32) - colour, axis=2)
    inside = d < threshold
    reach_in, reach_out = n_in[valid][:, None], n_out[valid][:, None]
    # the run's start: the colour's pixel nearest uv, within in_px either way
    near = inside & (np.abs(K) <= reach_in)
    start = np.argmin(np.where(near, np.abs(K), np.iinfo(np.int32).max), axis=1)
    leave = ~inside & (np.arange(len(k))[None] > start[:, None]) & (K <= reach_out)
    j = np.argmax(leave, axis=1)
    ok = near.any(axis=1) & leave.any(axis=1)
    r = np.arange(len(X))
    # the edge is where the colour is half-way to what lies beyond it: a fixed
    # threshold would move it with the contrast, which differs between the
    # views where different background shows behind the edge
    jm, jp = np.maximum(j - 1, 0), np.minimum(j + 1, len(k) - 1)
    half = 0.5 * np.maximum(d[r, j], d[r, jp])
    lo = np.where(d[r, j] >= half, jm, j)  # the crossing lies after sample lo
    a, b = d[r, lo], d[r, np.minimum(lo + 1, len(k) - 1)]
    frac = np.clip((half - a) / np.maximum(b - a, 1e-6), 0.0, 1.0)
    xe = X[r, lo] + sign[valid] * frac
    out[np.flatnonzero(valid)[ok]] = np.column_stack([xe[ok], Y[ok].astype(float)])
    return out


@dataclass(frozen=True)
class ShoulderDepth:
    """One upper arm's measured depth near its shoulder against the model's (m)."""

    offset_m: float  # median of (edge depth - model axis depth): + = the arm lies further
    samples: int  # rows seen in both views


def shoulder_depth_offset(
    rig: StereoRig,
    images: tuple[np.ndarray, np.ndarray],
    uv: tuple[np.ndarray, np.ndarray],
    outward: tuple[float, float],
    axis_depth: np.ndarray,
    radius_px: np.ndarray,
    colour: np.ndarray,
    threshold: float,
    min_samples: int = 4,
    max_spread_m: float = 0.03,
    max_shift_px: float = 2.5,
) -> ShoulderDepth | None:
    """The sleeve's outer edge, in both views, against the body model's upper arm.

    ``rig`` in the left camera's frame; ``uv`` the model's axis points (N, 2)
    near the shoulder projected into each view, ``outward`` the side away
    from the body in each view (+-1), ``axis_depth`` (N,) their depths,
    ``radius_px`` (N,) the arm's radius in the left image.  A row counts
    where both views find the edge (the end of the sleeve's run that
    starts within a radius of the axis, at most 2.5 radii out) at distances
    from the axis that differ by at most ``max_shift_px``.  None with fewer
    than ``min_samples`` rows, or where their depths differ by more than
    ``max_spread_m`` from their median (median absolute deviation).
    """
    n = len(uv[0])
    left, right = (
        outer_edges(im, q, np.full(n, side), colour, threshold, 2.5 * radius_px, radius_px)
        for im, q, side in zip(images, uv, outward, strict=True)
    )
    # one edge seen in both views lies as far from the model's axis in each, up to
    # the disparity of the model's depth error: a pixel or two, not the 3-5 px of an
    # edge of the sleeve's shading bands or of the background in one view only
    shift = (left[:, 0] - uv[0][:, 0]) - (right[:, 0] - uv[1][:, 0])
    ok = np.abs(np.nan_to_num(shift, nan=np.inf)) <= max_shift_px  # NaN: not found in a view
    if ok.sum() < min_samples:
        return None
    z = triangulate(rig, left[ok], right[ok])[:, 2]
    off = z - axis_depth[ok]
    med = float(np.median(off))
    if not np.isfinite(med) or float(np.median(np.abs(off - med))) > max_spread_m:
        return None
    return ShoulderDepth(med, int(ok.sum()))


def yaw_correction(offset_left_m: float, offset_right_m: float, dz_dyaw: float) -> float:
    """The yaw change (rad) that moves the model's shoulders by the measured depth offsets.

    ``dz_dyaw``: d(z_left - z_right) / d yaw of the model's shoulders (m/rad);
    only the difference of the two offsets turns the body (their mean is the
    torso's own depth, which the head measures).
    """
    return (offset_left_m - offset_right_m) / dz_dyaw
