"""Touching hands: one skin blob split back into two hands by its distance transform.

Two hands that touch (unscrewing a lid, handing over an object) form one
skin blob whose centroid lies between them, so neither hand has a point.
Where the two hands meet the blob is narrower than either hand: the cores
left after thresholding the distance transform at a fraction of its maximum
are the hands, and every pixel of the blob goes to its nearest core.  The
split uses the image alone, never the predicted hands, so it cannot simply
confirm the prediction.
"""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.tracking.skin import components


def split_touching(
    mask: np.ndarray,
    box: tuple[int, int, int, int],
    min_area: float,
    core_fractions: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8),
    min_core_share: float = 0.15,
    max_parts: int = 2,
    min_core_px: int = 0,
) -> np.ndarray | None:
    """The mask with each large blob inside ``box`` cut into its two hands, or None.

    ``box`` (x0, y0, x1, y1) is where the touching hands are expected;
    ``min_area`` the area (px) a blob needs to be two hands.  A blob is cut
    where the cores of its distance transform above one of ``core_fractions``
    of the maximum (tried in turn: a gradual erosion) form exactly two
    components (up to ``max_parts``), each with at least ``min_core_share``
    of the cores' area; cores under ``min_core_px`` pixels (specks left by a
    thin part of the blob) are not counted.  The parts are separated by a
    thin seam so that connected components see separate blobs.  A single hand, an even capsule, keeps one
    connected ridge at every fraction and is never cut.  None where no blob
    was cut.
    """
    h, w = mask.shape
    x0, y0 = max(0, int(box[0])), max(0, int(box[1]))
    x1, y1 = min(w, int(box[2])), min(h, int(box[3]))
    if x1 - x0 < 3 or y1 - y0 < 3:
        return None
    crop = (mask[y0:y1, x0:x1] > 0).astype(np.uint8)
    n, labels, stats, _ = components(crop)
    out = None
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        blob = (labels == k).astype(np.uint8)
        dist = cv2.distanceTransform(blob, cv2.DIST_L2, 5)
        cores = None
        for fraction in core_fractions:
            c = (dist >= fraction * float(dist.max())).astype(np.uint8)
            nc, c_labels, c_stats, _ = components(c)
            big = np.flatnonzero(c_stats[1:, cv2.CC_STAT_AREA] >= max(min_core_px, 1)) + 1
            if len(big) > max_parts:  # more cores than parts: not touching hands
                break
            a = c_stats[big, cv2.CC_STAT_AREA].astype(np.float64)
            if len(big) >= 2 and a.min() >= min_core_share * a.sum():
                keep = np.zeros(nc, bool)
                keep[big] = True
                c_labels = np.where(keep[c_labels], c_labels, 0)
                cores, core_labels = (c_labels > 0).astype(np.uint8), c_labels
                break
        if cores is None:
            continue
        # each blob pixel goes to the core nearest to it
        _, nearest = cv2.distanceTransformWithLabels(
            1 - cores, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_CCOMP
        )
        core_of_label = np.zeros(int(nearest.max()) + 1, np.int32)
        on_core = cores > 0
        core_of_label[nearest[on_core]] = core_labels[on_core]
        part = np.where(blob > 0, core_of_label[nearest], 0).astype(np.uint8)
        # a one-pixel gap where the two parts meet
        edge = cv2.dilate(part, np.ones((3, 3), np.uint8)) != cv2.erode(
            np.where(blob > 0, part, 255).astype(np.uint8), np.ones((3, 3), np.uint8)
        )
        if out is None:
            out = mask.copy()
        sub = out[y0:y1, x0:x1]
        sub[(blob > 0) & edge] = 0
    return out


def inscribed_discs(mask: np.ndarray, min_area: float) -> np.ndarray:
    """The mask with each blob of ``min_area`` px or more cut to its largest inscribed disc.

    A face merged with a skin-coloured box behind or beside it is one blob
    whose centroid, and so depth, lies between the two; the face is the
    roundest part of such a blob, so the disc at the maximum of the blob's
    distance transform is the face wherever the box is narrower than the
    face.  Smaller blobs are kept as they are.
    """
    out = mask.copy()
    n, labels, stats, _ = components((mask > 0).astype(np.uint8))
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        x, y, w, h = (int(v) for v in stats[k, :4])
        blob = (labels[y : y + h, x : x + w] == k).astype(np.uint8)
        dist = cv2.distanceTransform(np.pad(blob, 1), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[
            1:-1, 1:-1
        ]
        cy, cx = np.unravel_index(int(np.argmax(dist)), dist.shape)
        r = float(dist[cy, cx])
        yy, xx = np.ogrid[:h, :w]
        disc = (xx - cx) ** 2 + (yy - cy) ** 2 <= r * r
        sub = out[y : y + h, x : x + w]
        sub[(blob > 0) & ~disc] = 0
    return out


def cut_along_edges(
    mask: np.ndarray, grey: np.ndarray, min_area: float, edge_step: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The mask with each blob of ``min_area`` px or more cut along the grey edges inside it.

    A hand in front of a skin-coloured board is one skin blob with it, but
    the hand's outline against the board is an edge in the grey image (the
    two differ in shade, and the hand's rim is darker).  Pixels where the
    3x3 Sobel's magnitude reaches that of a straight step of ``edge_step``
    grey levels leave the blob, and an opening by 3 x 3 removes the threads left
    between the parts.  Returns the cut mask and where the cut blobs lay
    (bool); None where no blob is that large.
    """
    n, labels, stats, _ = components((mask > 0).astype(np.uint8))
    out, region = None, None
    H, W = mask.shape
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        x, y, w, h = (int(v) for v in stats[k, :4])
        # one pixel of margin, so the Sobel sees the blob's outer rim
        x0, y0, x1, y1 = max(x - 1, 0), max(y - 1, 0), min(x + w + 1, W), min(y + h + 1, H)
        g = grey[y0:y1, x0:x1]
        gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
        gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
        # the magnitude, not IVT's max(|gx|, |gy|), so that a diagonal outline counts alike
        strong = cv2.magnitude(gx, gy) >= 4.0 * edge_step
        blob = labels[y0:y1, x0:x1] == k
        part = (blob & ~strong).astype(np.uint8)
        part = cv2.morphologyEx(part, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        if out is None:
            out, region = mask.copy(), np.zeros(mask.shape, bool)
        sub = out[y0:y1, x0:x1]
        sub[blob] = 0
        sub[part > 0] = 255
        region[y0:y1, x0:x1] |= blob
    return None if out is None else (out, region)
