"""A hand in front of the face, found by its disparity (the distance cue per pixel).

A hand at the face merges with the face's skin blob, and cutting the
model's head out of the masks (``tracker._hand_pairs_off_head``) leaves
pieces whose two views cover different parts of the hand.  The hand is
nearer the cameras than the face by its own depth and more, so its pixels
match the right image at a larger disparity: a plane sweep over the
hand's possible depths, with a local zero-mean NCC per pixel
(``cv2.boxFilter``), keeps the skin pixels that match better at a
hand's depth than at the face's.  The hand's point is their centroid, at
their common disparity.
"""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.calibration.rig import StereoRig, project, triangulate, undistort_points


def local_ncc(a: np.ndarray, b: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel zero-mean NCC of float32 images a and b over window x window, and a's std."""
    k = (window, window)
    ma, mb = cv2.boxFilter(a, -1, k), cv2.boxFilter(b, -1, k)
    va = cv2.boxFilter(a * a, -1, k) - ma * ma
    vb = cv2.boxFilter(b * b, -1, k) - mb * mb
    cov = cv2.boxFilter(a * b, -1, k) - ma * mb
    sa = np.sqrt(np.maximum(va, 0.0))
    return cov / (sa * np.sqrt(np.maximum(vb, 0.0)) + 1e-3), sa


def _shift_at(rig: StereoRig, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """(D, 2) right-minus-left pixel shift of left pixel uv (2,) seen at depths (D,)."""
    xy = undistort_points(rig.left, uv[None])[0]
    X = np.column_stack(
        [np.full(len(depth), xy[0]), np.full(len(depth), xy[1]), np.ones(len(depth))]
    )
    X = X * depth[:, None]
    # the rig is in the left camera's frame (R = I, t = 0)
    return project(rig.right, X) - uv[None]


def nearer_layer(
    rig: StereoRig,
    greys: tuple[np.ndarray, np.ndarray],
    mask: np.ndarray,
    box: tuple[int, int, int, int],
    depths: tuple[float, float],
    far_depth: float,
    window: int = 7,
    min_ncc: float = 0.6,
    margin: float = 0.1,
    min_texture: float = 2.0,
    min_px: int = 20,
    min_gap_px: float = 2.0,
    seeds: np.ndarray | None = None,
):
    """The 3D point (left camera frame) of the skin in ``box`` that lies nearer than the face.

    ``rig`` is in the left camera's frame; ``greys`` are the raw grey images;
    ``mask`` the left skin mask; ``box`` (x0, y0, x1, y1) the left image
    region to look in; ``depths`` (near, far) the depths the hand may have,
    ``far_depth`` the face's.  A skin pixel (or one within 2 px of skin: a
    hand's edge against the face is its own) is the hand's where it is
    textured across the rows (mean |d grey / du| >= ``min_texture`` per
    px in the window: horizontal stripes match at every shift), its best NCC over
    the hand's depths is at least ``min_ncc`` and beats its NCC at the face's
    depth by ``margin``.  Returns the point and the number of such pixels,
    or None with fewer than ``min_px``.  With ``seeds`` (S, 2), the image
    positions where S hands are expected in the box, the pixels are split
    between them (each to its nearest centre, the centres moved to their
    pixels' mean) and a list of S such results comes back.
    """
    L, R = greys
    H, W = L.shape[:2]
    pad = window // 2 + 1
    x0, y0 = max(int(box[0]) - pad, 0), max(int(box[1]) - pad, 0)
    x1, y1 = min(int(box[2]) + pad, W), min(int(box[3]) + pad, H)
    nothing = None if seeds is None else [None] * len(seeds)
    if x1 - x0 < 2 * window or y1 - y0 < 2 * window:
        return nothing
    centre = np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])
    ends = _shift_at(rig, centre, np.array([depths[0], depths[1]]))
    face = _shift_at(rig, centre, np.array([far_depth]))[0]
    # one hypothesis per pixel of disparity between the hand's nearest and farthest depth
    n = int(np.ceil(abs(ends[0, 0] - ends[1, 0]))) + 1
    shifts = np.round(ends[0][None] + np.linspace(0.0, 1.0, n)[:, None] * (ends[1] - ends[0])[None])
    shifts = np.unique(shifts.astype(int), axis=0)
    shifts = shifts[np.linalg.norm(shifts - face[None], axis=1) >= min_gap_px]
    face_i = np.round(face).astype(int)
    if not len(shifts):
        return nothing
    hyps = np.concatenate([face_i[None] + [[-1, 0], [0, 0], [1, 0]], shifts])
    # the right image's region that every shifted box covers, with its local
    # means and variances computed once; each hypothesis then costs one box filter
    lo, hi = hyps.min(axis=0), hyps.max(axis=0)
    X0, Y0 = x0 + lo[0], y0 + lo[1]
    X1, Y1 = x1 + hi[0], y1 + hi[1]
    if X0 < 0 or Y0 < 0 or X1 > W or Y1 > H:
        return nothing
    k = (window, window)
    a = L[y0:y1, x0:x1].astype(np.float32)
    ma = cv2.boxFilter(a, -1, k)
    sa = np.sqrt(np.maximum(cv2.boxFilter(a * a, -1, k) - ma * ma, 0.0))
    b = R[Y0:Y1, X0:X1].astype(np.float32)
    mb = cv2.boxFilter(b, -1, k)
    sb = np.sqrt(np.maximum(cv2.boxFilter(b * b, -1, k) - mb * mb, 0.0))
    h, w = y1 - y0, x1 - x0

    def ncc(s: np.ndarray) -> np.ndarray:
        r = slice(s[1] - lo[1], s[1] - lo[1] + h), slice(s[0] - lo[0], s[0] - lo[0] + w)
        cov = cv2.boxFilter(a * b[r], -1, k) - ma * mb[r]
        return cov / (sa * sb[r] + 1e-3)

    if not len(shifts):
        return nothing
    near_face = [ncc(v) for v in hyps[:3]]
    stack = np.stack([ncc(v) for v in shifts])  # (D, h, w)
    at_face = np.max(near_face, axis=0)
    best = stack.max(axis=0)
    # texture across the epipolar lines: rows of stripes match at every shift
    gx = np.abs(cv2.Sobel(a, cv2.CV_32F, 1, 0, ksize=3, scale=0.125))
    texture = cv2.boxFilter(gx, -1, k)
    skin = cv2.dilate(mask[y0:y1, x0:x1], np.ones((5, 5), np.uint8)) > 0
    sel = skin & (texture >= min_texture) & (best >= min_ncc) & (best >= at_face + margin)
    # the windows that reach past the look-up box see its edge mirrored in the
    # left image but real neighbours in the right one
    sel[:pad] = sel[-pad:] = False
    sel[:, :pad] = sel[:, -pad:] = False
    if seeds is None:
        return _layer_point(rig, sel, stack, shifts, (x0, y0), min_px)
    # two hands in the box: their pixels go to the nearer of two centres that
    # start at the seeds and follow the pixels (Lloyd's iterations)
    ys, xs = np.nonzero(sel)
    if len(xs) < min_px:
        return [None] * len(seeds)
    P = np.column_stack([xs + x0, ys + y0]).astype(float)
    C = np.asarray(seeds, float).copy()
    for _ in range(10):
        lab = np.argmin(((P[:, None] - C[None]) ** 2).sum(axis=2), axis=1)
        new = np.array(
            [P[lab == j].mean(axis=0) if np.any(lab == j) else C[j] for j in range(len(C))]
        )
        if np.allclose(new, C, atol=0.1):
            break
        C = new
    out = []
    for j in range(len(C)):
        part = np.zeros_like(sel)
        part[ys[lab == j], xs[lab == j]] = True
        out.append(_layer_point(rig, part, stack, shifts, (x0, y0), min_px))
    return out


def _layer_point(rig, sel, stack, shifts, origin, min_px):
    """The selected pixels' centroid at the shift that maximises their mean NCC (or None)."""
    count = int(sel.sum())
    if count < min_px:
        return None
    x0, y0 = origin
    ys, xs = np.nonzero(sel)
    uv = np.array([xs.mean() + x0, ys.mean() + y0])
    # the common shift: the peak of the selected pixels' mean NCC, with a parabola
    mean = stack[:, sel].mean(axis=1)
    i = int(np.argmax(mean))
    s = shifts[i].astype(float)
    if 0 < i < len(mean) - 1:
        a_, b_, c_ = mean[i - 1], mean[i], mean[i + 1]
        den = a_ - 2 * b_ + c_
        if den < 0:
            s = s + 0.5 * (a_ - c_) / den * (shifts[i + 1] - shifts[i - 1]) / 2.0
    X = triangulate(rig, uv[None], (uv + s)[None])[0]
    if not np.isfinite(X).all():
        return None
    return X, count
