"""Skin-colour segmentation and connected components (Sec. 4, IVT's skin cue)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from bimimic.tracking.options import SkinOptions


@dataclass
class Blobs:
    """Skin blobs of one image, largest first."""

    centroids: np.ndarray  # (K, 2) px (u, v)
    areas: np.ndarray  # (K,) px
    boxes: np.ndarray  # (K, 4) x, y, w, h px

    def __len__(self) -> int:
        return len(self.areas)

    @classmethod
    def empty(cls) -> Blobs:
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 4), dtype=np.int32))


def _hsv_ranges(opts: SkinOptions) -> list[tuple[np.ndarray, np.ndarray]]:
    """The one or two hue intervals of the skin range (hue wraps at 180)."""
    lo, hi = opts.hue_centre - opts.hue_tolerance, opts.hue_centre + opts.hue_tolerance
    s, v = (opts.sat_min, opts.sat_max), (opts.val_min, opts.val_max)
    intervals = []
    if hi < 0:  # wholly below 0 (a person's narrowed range): the same hues at the top
        lo, hi = lo + 180, hi + 180
    if lo < 0:
        intervals += [(lo + 180, 179), (0, hi)]
    elif hi > 179:
        intervals += [(lo, 179), (0, hi - 180)]
    else:
        intervals.append((lo, hi))
    return [
        (np.array([a, s[0], v[0]], np.uint8), np.array([b, s[1], v[1]], np.uint8))
        for a, b in intervals
    ]


def _within(inner: SkinOptions, outer: SkinOptions) -> bool:
    """Whether every HSV interval of ``inner``'s range lies in one of ``outer``'s."""
    return all(
        any(np.all(lo >= olo) and np.all(hi <= ohi) for olo, ohi in _hsv_ranges(outer))
        for lo, hi in _hsv_ranges(inner)
    )


def _in_ranges(hsv: np.ndarray, opts: SkinOptions) -> np.ndarray:
    ranges = _hsv_ranges(opts)
    mask = cv2.inRange(hsv, ranges[0][0], ranges[0][1])
    for lo, hi in ranges[1:]:
        mask = cv2.bitwise_or(mask, cv2.inRange(hsv, lo, hi))
    return mask


def skin_mask(
    bgr: np.ndarray,
    opts: SkinOptions | None = None,
    person: SkinOptions | None = None,
    grow_box: tuple[int, int, int, int] | None = None,
) -> np.ndarray:
    """Binary (0/255) skin mask of a BGR image, cleaned morphologically.

    With ``person`` (a narrowed range, :func:`person_skin`) only the
    person's colours are skin.  Within ``grow_box`` (x0, y0, x1, y1: the
    face) a pixel in ``opts``' range is also kept within ``person_grow_px``
    of a person-coloured one (hysteresis): the face's rim, whose colour the
    camera mixes with the background's, differs between the two views, and
    without it the face's depth, and so the torso's, is biased by centimetres.
    """
    opts = opts or SkinOptions()
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    if person is None:
        mask = _in_ranges(hsv, opts)
    else:
        core = _in_ranges(hsv, person)
        box = None
        if grow_box is not None and opts.person_grow_px > 0:
            x0, y0, x1, y1 = grow_box
            h, w = core.shape
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
            if x1 > x0 and y1 > y0:
                box = (x0, y0, x1, y1)
                g = 2 * opts.person_grow_px + 1
                k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (g, g))
                core[y0:y1, x0:x1] = cv2.dilate(core[y0:y1, x0:x1], k)
        if _within(person, opts):
            # the person's range lies inside opts': only the grown box can hold
            # pixels outside opts' range, so opts' range is asked there alone
            mask = core
            if box is not None:
                x0, y0, x1, y1 = box
                mask[y0:y1, x0:x1] &= _in_ranges(hsv[y0:y1, x0:x1], opts)
        else:
            mask = cv2.bitwise_and(_in_ranges(hsv, opts), core)
    if opts.open_kernel > 1:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (opts.open_kernel,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, k)
    if opts.close_kernel > 1:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (opts.close_kernel,) * 2)
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, k)
    return mask


def components(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """8-connected components of a binary uint8 mask: (n, labels, stats, centroids), as OpenCV's.

    Grana's algorithm gives the same labels, stats and centroids as the
    default (checked on 3300 skin masks of the tuning recordings), and with
    stats it is 2-3x faster on one core (0.76 against 2.1 ms at 640x480;
    ``benchmarks/skin_components.py``).
    """
    return cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_GRANA)


def find_blobs(mask: np.ndarray, opts: SkinOptions | None = None) -> Blobs:
    """Connected components of a mask within the size limits, largest first.

    Labelled inside the bounding box of the mask's pixels (a fifth to two
    fifths of a 640x480 frame at the median once the static skin is gone:
    0.3-0.6 against 1.2-1.35 ms on the test set;
    ``benchmarks/skin_components.py``), the same components bit for bit.
    """
    opts = opts or SkinOptions()
    x0, y0, w, h = cv2.boundingRect(mask)
    if w == 0:  # no skin at all
        return Blobs(np.zeros((0, 2)), np.zeros(0), np.zeros((0, 4), np.int32))
    n, _, stats, cents = components(mask[y0 : y0 + h, x0 : x0 + w])
    stats[1:, cv2.CC_STAT_LEFT] += x0
    stats[1:, cv2.CC_STAT_TOP] += y0
    # OpenCV's centroid is (sum of coordinates) / area: the full image's sums,
    # recovered exactly, keep the centroids bit for bit those of the whole mask
    area = stats[1:, cv2.CC_STAT_AREA, None].astype(np.float64)
    cents[1:] = (np.rint(cents[1:] * area) + area * np.array([x0, y0], np.float64)) / area
    return blobs_of_components(stats, cents, opts)


def blobs_of_components(stats: np.ndarray, cents: np.ndarray, opts: SkinOptions) -> Blobs:
    """The components (OpenCV's stats and centroids, label 0 the background) within
    ``opts``' size limits, the ``max_blobs`` largest first."""
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero((areas >= opts.min_area) & (areas <= opts.max_area)) + 1
    keep = keep[np.argsort(-stats[keep, cv2.CC_STAT_AREA], kind="stable")][: opts.max_blobs]
    return Blobs(
        centroids=cents[keep].astype(np.float64),
        areas=stats[keep, cv2.CC_STAT_AREA].astype(np.float64),
        boxes=stats[keep, :4].astype(np.int32),
    )


def skin_blobs(bgr: np.ndarray, opts: SkinOptions | None = None) -> tuple[Blobs, np.ndarray]:
    """Skin blobs of a BGR image, and the mask they came from."""
    mask = skin_mask(bgr, opts)
    return find_blobs(mask, opts), mask


def person_skin(
    bgr: np.ndarray,
    mask: np.ndarray,
    centre_uv: np.ndarray,
    radius_px: float,
    opts: SkinOptions | None = None,
) -> SkinOptions:
    """Skin ranges narrowed to one person's face colour (IVT's range intersected).

    IVT's fixed range also takes greyish-pink or dark-red clothing, wooden
    furniture and cardboard; the face found at initialisation tells this
    person's hue and saturation.  The face's pixels are the skin-mask pixels
    within ``radius_px`` of ``centre_uv``; the new hue and saturation ranges
    are their medians +- ``person_sigmas`` robust standard deviations (with
    floors), kept inside the original range.  The face's shaded edge, whose
    colour the camera mixes with the background's, falls outside: use the
    result as ``person`` of :func:`skin_mask`, which keeps such pixels next
    to the person's colour.  Too few face pixels: the options are returned
    unchanged.
    """
    opts = opts or SkinOptions()
    h, w = mask.shape
    u0, v0 = float(centre_uv[0]), float(centre_uv[1])
    r = max(float(radius_px), 2.0)
    x0, x1 = max(int(u0 - r), 0), min(int(u0 + r) + 1, w)
    y0, y1 = max(int(v0 - r), 0), min(int(v0 + r) + 1, h)
    if x1 <= x0 or y1 <= y0:
        return opts
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = ((xx - u0) ** 2 + (yy - v0) ** 2 <= r * r) & (mask[y0:y1, x0:x1] > 0)
    if int(inside.sum()) < 30:
        return opts
    hsv = cv2.cvtColor(bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)[inside].astype(np.float64)
    hue = np.where(hsv[:, 0] >= 90, hsv[:, 0] - 180, hsv[:, 0])  # unwrapped around 0 (red)
    sat = hsv[:, 1]
    k = opts.person_sigmas

    def centre_and_half_width(x: np.ndarray, floor: float) -> tuple[float, float]:
        med = float(np.median(x))
        return med, max(floor, k * 1.4826 * float(np.median(np.abs(x - med))))

    hc, dh = centre_and_half_width(hue, opts.person_hue_floor)
    sc, ds = centre_and_half_width(sat, opts.person_sat_floor)
    lo = max(opts.hue_centre - opts.hue_tolerance, int(np.floor(hc - dh)))
    hi = min(opts.hue_centre + opts.hue_tolerance, int(np.ceil(hc + dh)))
    if hi < lo:
        return opts
    return replace(
        opts,
        hue_centre=int(round(0.5 * (lo + hi))),
        hue_tolerance=int(np.ceil(0.5 * (hi - lo))),
        sat_min=max(opts.sat_min, int(np.floor(sc - ds))),
        sat_max=min(opts.sat_max, int(np.ceil(sc + ds))),
    )
