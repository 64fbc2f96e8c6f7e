"""Clothes inside the skin range: one person-sized blob split back by colour.

IVT's skin range is wide: a taupe, beige or charcoal shirt lies inside it,
and the face, neck, sleeves, torso and hands are then one blob, too large
for any head, so the first look finds no head or takes a head-sized box.
Within that blob the person's skin and the cloth still differ in colour
(a taupe shirt at saturation 53 against skin at 84-97; a charcoal one far
darker).  Two-means in hue and saturation over the large blobs' pixels of both views
together (one clustering, so a cluster is the same colour in both) gives
one mask per colour; the skin's mask holds the face and hands as blobs of
their own.  Which cluster is skin is not decided here: the caller tries
each and keeps what explains a head with hands.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.cluster.vq import ClusterError, kmeans2

from bimimic.tracking.skin import components


def colour_split(
    images: tuple[np.ndarray, np.ndarray],
    masks: tuple[np.ndarray, np.ndarray],
    min_area: float,
    iterations: int = 12,
    max_samples: int = 20000,
    min_separation: float = 8.0,
) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """Both masks once per colour cluster of their large blobs (None: nothing to split).

    Blobs of ``min_area`` px or more are clustered in two by their pixels'
    hue and saturation (scipy's k-means, started deterministically at the 10th and
    90th percentile along the colours' principal axis); in the mask of cluster c
    such a blob keeps only its pixels of colour c, opened by 3 x 3 so that
    a thin bridge of mixed colour does not join the pieces.  Smaller blobs
    stay in every mask.  None where no blob is large, or where the two
    colours lie closer than ``min_separation`` (in units of one saturation
    level; a hue step is 4): one colour, shaded.
    """
    large, labs = [], []
    for img, mask in zip(images, masks, strict=True):
        n, labels, stats, _ = components(mask)
        big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_area) + 1
        sel = np.isin(labels, big)
        large.append(sel)
        labs.append(_chroma(img, sel))
    pixels = np.concatenate(labs)
    if len(pixels) < 2 * min_area:
        return None
    step = max(1, len(pixels) // max_samples)
    centres = _two_means(pixels[::step], iterations)
    if centres is None or np.linalg.norm(centres[0] - centres[1]) < min_separation:
        return None  # one colour: nothing to split
    colour = [
        np.argmin(np.linalg.norm(lab[:, None, :] - centres[None], axis=2), axis=1) for lab in labs
    ]
    kernel = np.ones((3, 3), np.uint8)
    out = []
    for c in range(2):
        pair = []
        for mask, sel, of in zip(masks, large, colour, strict=True):
            keep = mask.copy()
            piece = np.zeros(mask.shape, np.uint8)
            piece[sel] = np.where(of == c, 255, 0).astype(np.uint8)
            keep[sel] = 0
            pair.append(keep | cv2.morphologyEx(piece, cv2.MORPH_OPEN, kernel))
        out.append((pair[0], pair[1]))
    return out


def in_large_blob(labels: np.ndarray, stats: np.ndarray, uv: np.ndarray, min_area: float) -> bool:
    """Whether pixel uv (2,) lies on a blob of ``min_area`` px or more (``components``' output)."""
    u, v = np.round(uv).astype(int)
    h, w = labels.shape
    if not (0 <= u < w and 0 <= v < h):
        return False
    j = labels[v, u]  # 0: the background
    return bool(j > 0 and stats[j, cv2.CC_STAT_AREA] >= min_area)


def _chroma(bgr: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """(N, 2) hue (unwrapped around red, x4) and saturation of the selected pixels.

    Shading moves a rendered or real limb's brightness from its lit middle
    to its dark rim far more than its hue and saturation: brightness would
    split each limb into middle and rim, not cloth from skin.  Hue counts 4x,
    as in ``skin.person_skin``'s floors (+-6 hue against +-25 saturation).
    """
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[sel].astype(np.float32)
    hue = np.where(hsv[:, 0] >= 90, hsv[:, 0] - 180, hsv[:, 0])
    return np.stack([4.0 * hue, hsv[:, 1]], axis=1)


def _two_means(x: np.ndarray, iterations: int) -> np.ndarray | None:
    """(2, D) centres of scipy's k-means on x (N, D), started on the principal axis's 10/90 %.

    None where a cluster empties (all pixels one colour).
    """
    mean = x.mean(axis=0)
    _, _, vt = np.linalg.svd(x - mean, full_matrices=False)
    t = (x - mean) @ vt[0]
    start = np.stack([x[t <= np.percentile(t, 10)].mean(0), x[t >= np.percentile(t, 90)].mean(0)])
    try:
        centres, _ = kmeans2(
            x.astype(np.float64), start, iter=iterations, minit="matrix", missing="raise"
        )
    except ClusterError:
        return None
    return centres
