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

from bimimic.calibration.rig import StereoRig, pixel_shift, triangulate

#: with the far layer the box's own (``far_depth=None``), the sweep goes out to this depth (m)
OWN_LAYER_FAR_M = 4.0


def local_ncc(a: np.ndarray, b: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel zero-mean NCC of float32 images a and b over window x window, and a's std."""
    k = (window, window)
    ma, mb = cv2.boxFilter(a, -1, k), cv2.boxFilter(b, -1, k)
    va = cv2.boxFilter(a * a, -1, k) - ma * ma
    vb = cv2.boxFilter(b * b, -1, k) - mb * mb
    cov = cv2.boxFilter(a * b, -1, k) - ma * mb
    sa = np.sqrt(np.maximum(va, 0.0))
    return cov / (sa * np.sqrt(np.maximum(vb, 0.0)) + 1e-3), sa


def _shifted_inside(shape: tuple[int, ...], box: tuple[int, int, int, int], shifts) -> bool:
    """Whether the box (x0, y0, x1, y1) moved by every shift (D, 2) stays inside the image."""
    x0, y0, x1, y1 = box
    (lu, lv), (hu, hv) = shifts.min(axis=0), shifts.max(axis=0)
    return x0 + lu >= 0 and y0 + lv >= 0 and x1 + hu <= shape[1] and y1 + hv <= shape[0]


def sweep_ncc(
    left: np.ndarray,
    right: np.ndarray,
    box: tuple[int, int, int, int],
    shifts: np.ndarray,
    window: int,
) -> np.ndarray | None:
    """(D, h, w) local NCC of the left box (x0, y0, x1, y1) with the right image at D shifts.

    The right image's region that every shifted box covers gets its local
    means and variances once, so a shift costs one box filter; it equals
    :func:`sweep_ncc_direct` away from the box's edge (there the windows see
    real neighbours in the right image, the mirrored edge in the left).
    None where a shifted box leaves the right image.
    """
    if not _shifted_inside(right.shape, box, shifts):
        return None
    x0, y0, x1, y1 = box
    lo, hi = shifts.min(axis=0), shifts.max(axis=0)
    k = (window, window)
    a = left[y0:y1, x0:x1].astype(np.float32)
    ma = cv2.boxFilter(a, -1, k)
    sa = np.sqrt(np.maximum(cv2.boxFilter(a * a, -1, k) - ma * ma, 0.0))
    b = right[y0 + lo[1] : y1 + hi[1], x0 + lo[0] : x1 + hi[0]].astype(np.float32)
    mb = cv2.boxFilter(b, -1, k)
    sb = np.sqrt(np.maximum(cv2.boxFilter(b * b, -1, k) - mb * mb, 0.0))
    h, w = y1 - y0, x1 - x0
    out = np.empty((len(shifts), h, w), np.float32)
    for j, (du, dv) in enumerate(shifts - lo):
        r = slice(dv, dv + h), slice(du, du + w)
        out[j] = (cv2.boxFilter(a * b[r], -1, k) - ma * mb[r]) / (sa * sb[r] + 1e-3)
    return out


def sweep_ncc_direct(
    left: np.ndarray,
    right: np.ndarray,
    box: tuple[int, int, int, int],
    shifts: np.ndarray,
    window: int,
) -> np.ndarray | None:
    """:func:`sweep_ncc` the direct way: :func:`local_ncc` on each shifted patch (the reference)."""
    if not _shifted_inside(right.shape, box, shifts):
        return None
    x0, y0, x1, y1 = box
    a = left[y0:y1, x0:x1].astype(np.float32)
    return np.stack(
        [
            local_ncc(a, right[y0 + dv : y1 + dv, x0 + du : x1 + du].astype(np.float32), window)[0]
            for du, dv in shifts
        ]
    )


def _shift_line(rig: StereoRig, uv: np.ndarray, depths: tuple[float, float]) -> np.ndarray:
    """(D, 2) the integer shifts of left pixel uv over depths (near, far), one per px of
    disparity, in order from near to far."""
    ends = pixel_shift(rig, uv, np.array([depths[0], depths[1]]))
    n = int(np.ceil(abs(ends[0, 0] - ends[1, 0]))) + 1
    shifts = np.round(ends[0][None] + np.linspace(0.0, 1.0, n)[:, None] * (ends[1] - ends[0])[None])
    _, first = np.unique(shifts.astype(int), axis=0, return_index=True)
    return shifts[np.sort(first)].astype(int)


def sweep_shifts(
    rig: StereoRig,
    uv: np.ndarray,
    depths: tuple[float, float],
    far_depth: float | tuple[float, float],
    min_gap_px: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Integer right-minus-left shifts of left pixel uv to score: the far layer's (F, 2) and (D, 2).

    The far layer is the face at one depth (its shift +-1 px along the rows:
    F = 3) or, for ``far_depth`` (near, far), anything over that range of
    depths (a skin-coloured box or poster behind the person); the second
    are one per pixel of disparity between the hand's ``depths`` (near,
    far), those within ``min_gap_px`` of the far layer's left out.
    """
    if isinstance(far_depth, tuple):
        far = _shift_line(rig, uv, far_depth)
        centres = far.astype(float)
    else:
        centres = pixel_shift(rig, uv, np.array([far_depth]))
        far = np.round(centres[0]).astype(int)[None] + np.array([[-1, 0], [0, 0], [1, 0]])
    shifts = _shift_line(rig, uv, depths)
    gap = np.linalg.norm(shifts[:, None] - centres[None], axis=2).min(axis=1)
    return far, shifts[gap >= min_gap_px]


def nearer_layer(
    rig: StereoRig,
    greys: tuple[np.ndarray, np.ndarray],
    mask: np.ndarray,
    box: tuple[int, int, int, int],
    depths: tuple[float, float],
    far_depth: float | tuple[float, float] | None,
    window: int = 7,
    min_ncc: float = 0.6,
    margin: float = 0.1,
    min_texture: float = 2.0,
    min_px: int = 20,
    min_gap_px: float = 2.0,
    seeds: np.ndarray | None = None,
):
    """The 3D point (left camera frame) of the skin in ``box`` that lies nearer than the far layer.

    ``rig`` is in the left camera's frame; ``greys`` are the raw grey images;
    ``mask`` the left skin mask; ``box`` (x0, y0, x1, y1) the left image
    region to look in; ``depths`` (near, far) the depths the hand may have,
    ``far_depth`` the face's, or a (near, far) range of depths for whatever
    lies behind (:func:`sweep_shifts`), or None: the depth most of the box's
    pixels match at, and behind (a skin-coloured box the hand is in front
    of; :func:`_own_layer_sweep`).  A skin pixel (or one within 2 px of skin: a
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
    a = L[y0:y1, x0:x1].astype(np.float32)
    # texture across the epipolar lines: rows of stripes match at every shift
    gx = np.abs(cv2.Sobel(a, cv2.CV_32F, 1, 0, ksize=3, scale=0.125))
    texture = cv2.boxFilter(gx, -1, (window, window))
    usable = cv2.dilate(mask[y0:y1, x0:x1], np.ones((5, 5), np.uint8)) > 0
    usable &= texture >= min_texture
    # the windows that reach past the look-up box see its edge mirrored in the
    # left image but real neighbours in the right one
    usable[:pad] = usable[-pad:] = False
    usable[:, :pad] = usable[:, -pad:] = False
    if far_depth is None:
        found = _own_layer_sweep(
            rig,
            (L, R),
            (x0, y0, x1, y1),
            centre,
            depths,
            usable,
            window,
            min_ncc,
            min_px,
            min_gap_px,
        )
        if found is None:
            return nothing
        at_face, stack, shifts = found
    else:
        far, shifts = sweep_shifts(rig, centre, depths, far_depth, min_gap_px)
        if not len(shifts):
            return nothing
        scores = sweep_ncc(L, R, (x0, y0, x1, y1), np.concatenate([far, shifts]), window)
        if scores is None:
            return nothing
        at_face = scores[: len(far)].max(axis=0)
        stack = scores[len(far) :]  # (D, h, w)
    best = stack.max(axis=0)
    sel = usable & (best >= min_ncc) & (best >= at_face + margin)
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


def _own_layer_sweep(rig, greys, box, centre, depths, usable, window, min_ncc, min_px, gap_px):
    """The far layer as the box's own: (NCC at it and behind, (D, h, w) NCC nearer, shifts).

    One sweep from the hand's nearest depth to ``OWN_LAYER_FAR_M``; the shift
    where most usable pixels match best is the region's layer (a skin-coloured
    box, most of the region), and the hand's hypotheses are those at least
    ``gap_px`` nearer and within the hand's ``depths``.  None where fewer
    than ``min_px`` pixels match anywhere or nothing is nearer.
    """
    line = _shift_line(rig, centre, (depths[0], max(OWN_LAYER_FAR_M, depths[1])))
    scores = sweep_ncc(*greys, box, line, window)
    if scores is None:
        return None
    ok = usable & (scores.max(axis=0) >= min_ncc)
    if ok.sum() < min_px:
        return None
    m = int(np.argmax(np.bincount(scores.argmax(axis=0)[ok], minlength=len(line))))
    hand_far = pixel_shift(rig, centre, np.array([depths[1]]))[0]
    k_far = int(np.argmin(np.linalg.norm(line - hand_far[None], axis=1)))
    gap = np.linalg.norm(line - line[m][None], axis=1)
    hand = np.flatnonzero((np.arange(len(line)) < min(m, k_far + 1)) & (gap >= gap_px))
    if not len(hand):
        return None
    return scores[max(m - 1, 0) :].max(axis=0), scores[hand], line[hand]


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
