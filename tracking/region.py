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
    mask: np.ndarray,
    cap_px: float,
    box: tuple[int, int, int, int] | None = None,
    precise: bool = True,
) -> np.ndarray:
    """uint8 image: 255 on skin, falling linearly to 0 at ``cap_px`` from the nearest skin pixel.

    ``box`` (x0, y0, x1, y1): computed there only (where the hands can be;
    skin outside it is not seen), 0 elsewhere.  The exact transform runs
    only round the box's skin (its bounding box widened by the cap): every
    pixel further than the cap from all skin is 0 anyway, and a pixel
    within it has its nearest skin pixel inside, so the values are those of
    the whole box bit for bit (test set: 2.2-2.5 -> 1.4-1.8 ms per call).
    ``precise=False``: OpenCV's 5x5 distance mask (~1 % off the Euclidean
    distance, 4 x faster).
    """
    h, w = mask.shape
    x0, y0, x1, y1 = (0, 0, w, h) if box is None else box
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
    out = np.zeros(mask.shape, np.uint8)
    if x1 <= x0 or y1 <= y0:
        return out
    sub = mask[y0:y1, x0:x1]
    bx, by, bw, bh = cv2.boundingRect(sub)
    if bw == 0:  # no skin
        return out
    m = int(np.ceil(cap_px)) + 1
    sx0, sy0 = max(bx - m, 0), max(by - m, 0)
    sx1, sy1 = min(bx + bw + m, x1 - x0), min(by + bh + m, y1 - y0)
    out[y0 + sy0 : y0 + sy1, x0 + sx0 : x0 + sx1] = _capped_closeness(
        sub[sy0:sy1, sx0:sx1], cap_px, precise
    )
    return out


def _capped_closeness(mask: np.ndarray, cap_px: float, precise: bool = True) -> np.ndarray:
    """:func:`skin_closeness` of a mask holding skin, computed over all of it."""
    kind = cv2.DIST_MASK_PRECISE if precise else cv2.DIST_MASK_5
    d = cv2.distanceTransform(cv2.bitwise_not(mask), cv2.DIST_L2, kind)
    np.minimum(d, cap_px, out=d)
    # 255 - 255 d / cap, rounded to uint8 in one pass (it takes |.|: hence the cap first)
    return cv2.convertScaleAbs(d, alpha=-255.0 / cap_px, beta=255.0)


def colour_mask(
    image: np.ndarray, colour_bgr: np.ndarray, threshold: float, box: tuple[int, int, int, int]
) -> np.ndarray:
    """uint8 mask, 255 where a BGR image lies within ``threshold`` of ``colour_bgr`` in each
    channel, inside ``box`` (x0, y0, x1, y1) only.

    A box in BGR, not a distance in Lab: the Lab conversion alone took ~1 ms
    per 240 x 240 box, three times the rest of the sleeve cue.
    """
    h, w = image.shape[:2]
    x0, y0, x1, y1 = max(box[0], 0), max(box[1], 0), min(box[2], w), min(box[3], h)
    out = np.zeros((h, w), np.uint8)
    if x1 <= x0 or y1 <= y0:
        return out
    c = np.asarray(colour_bgr, np.float64)
    lo = np.clip(np.ceil(c - threshold), 0, 255)
    hi = np.clip(np.floor(c + threshold), 0, 255)
    out[y0:y1, x0:x1] = cv2.inRange(image[y0:y1, x0:x1], lo, hi)
    return out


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
