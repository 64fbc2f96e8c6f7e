"""The skin-region cue: a hand's projection must lie on skin (after Azad et al.'s region cue).

The distance cue needs a hand blob that was matched and identified; where a
hand merges with the face or a held object, or its pair was rejected, the
arm is left to the gradient cue alone and drifts.  The skin mask still shows
where skin is: each hand's TCP and fingertip end, projected into both
images, should fall on a skin pixel.  The cue is the distance to the
nearest skin pixel, capped so that a hand hidden behind an object (no skin
anywhere near any particle) costs every particle the same.
"""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.tracking.contour import ViewGeometry, sample_image


def skin_closeness(
    mask: np.ndarray, cap_px: float, box: tuple[int, int, int, int] | None = None
) -> np.ndarray:
    """uint8 image: 255 on skin, falling linearly to 0 at ``cap_px`` from the nearest skin pixel.

    ``box`` (x0, y0, x1, y1): computed there only (where the hands can be;
    skin outside it is not seen), 0 elsewhere.
    """
    if box is not None:
        h, w = mask.shape
        x0, y0, x1, y1 = max(box[0], 0), max(box[1], 0), min(box[2], w), min(box[3], h)
        out = np.zeros(mask.shape, np.uint8)
        if x1 > x0 and y1 > y0:
            out[y0:y1, x0:x1] = skin_closeness(mask[y0:y1, x0:x1], cap_px)
        return out
    if not mask.any():
        return np.zeros(mask.shape, np.uint8)
    d = cv2.distanceTransform(cv2.bitwise_not(mask), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    np.minimum(d, cap_px, out=d)
    # 255 - 255 d / cap, rounded to uint8 in one pass (it takes |.|: hence the cap first)
    return cv2.convertScaleAbs(d, alpha=-255.0 / cap_px, beta=255.0)


def region_term(
    views: list[ViewGeometry],
    closeness: list[np.ndarray],
    points: np.ndarray,
    cap_px: float,
    sigma_px: float,
    use: list[bool] | None = None,
) -> np.ndarray:
    """(P,) log-likelihood -1/2 mean (d/sigma)^2 of points (P, M, 3) over the views.

    d is each point's pixel distance to the nearest skin pixel, capped at
    ``cap_px`` (outside the image: the cap).  ``use``: which views count
    (default all; none: 0).
    """
    total = np.zeros(points.shape[0])
    used = 0
    for k, (view, c) in enumerate(zip(views, closeness, strict=True)):
        if use is not None and not use[k]:
            continue
        d = cap_px * (1.0 - sample_image(view, c, points))
        total += np.mean((d / sigma_px) ** 2, axis=1, dtype=np.float64)
        used += 1
    return -0.5 * total / max(used, 1)


def hand_on_skin(
    views: list[ViewGeometry], closeness: list[np.ndarray], points: np.ndarray
) -> list[bool]:
    """Per view, whether any of the points (M, 3) lies within the closeness image's cap of skin."""
    return [
        bool((sample_image(v, c, points[None]) > 0).any())
        for v, c in zip(views, closeness, strict=True)
    ]
