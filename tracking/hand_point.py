"""Where on a hand its skin blob's stereo point lies (f_i of a hand, Sec. 4's distance cue).

A blob centres on the whole hand, so the middle of the hand, not the TCP,
is what stereo measures (``hand_blob_ratio``).  A hand that points at the
camera is different: its near end (the fingertips) hides the rest, both
silhouettes are that end's disc, and the mask and grey-level correlations
lock onto it, so the point is measured at the near end, up to half a hand
length in front of the middle.  The far end shows again once the hand's
projected length exceeds a fraction of its radius.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def end_on_weight(
    wrist: np.ndarray,
    tip: np.ndarray,
    radius: float,
    scale: float,
    centre: np.ndarray | None = None,
) -> np.ndarray:
    """(P,) how far the blob point moves to the near fingertip end, in [0, 1].

    ``wrist`` and ``tip`` (P, 3) are the ends of the hand's axis (the tip is
    the centre of the fingertip sphere) in a camera frame whose centre is
    ``centre`` (the origin by default).  With l the axis' length across the
    viewing ray, the weight is exp(-(l / (scale radius))^2) where the tip is
    nearer the camera than the wrist, else 0 (the forearm is in front).
    """
    c = np.zeros(3) if centre is None else np.asarray(centre, float)
    d = tip - wrist
    length = np.linalg.norm(d, axis=-1)
    mid = 0.5 * (wrist + tip) - c
    ray = mid / np.maximum(np.linalg.norm(mid, axis=-1, keepdims=True), 1e-9)
    along = np.einsum("...k,...k->...", d, ray)
    across = np.sqrt(np.maximum(length**2 - along**2, 0.0))
    w = np.exp(-((across / (scale * radius)) ** 2))
    return np.where(along < 0.0, w, 0.0)


@dataclass(frozen=True)
class HandPoint:
    """Where on a hand's axis its blob is measured (in units of wrist -> TCP).

    ``blob_ratio`` is the middle of the hand, ``end_ratio`` its fingertip
    sphere's centre, ``radius`` the hand's; between the two by
    :func:`end_on_weight` with ``end_on_scale`` (<= 0: always the middle).
    """

    blob_ratio: float
    end_ratio: float
    radius: float
    end_on_scale: float

    def distance(self, wrist: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """(P,) the blob point's place on the axis of hands (P, 3) (camera frame)."""
        if self.end_on_scale <= 0:
            return np.full(np.shape(wrist)[:-1], float(self.blob_ratio))
        tip = wrist + self.end_ratio * (tcp - wrist)
        w = end_on_weight(wrist, tip, self.radius, self.end_on_scale)
        return (1.0 - w) * self.blob_ratio + w * self.end_ratio

    def point(self, wrist: np.ndarray, tcp: np.ndarray) -> np.ndarray:
        """(P, 3) where stereo measures the hands' skin blobs (camera frame, centre at 0)."""
        return wrist + self.distance(wrist, tcp)[..., None] * (tcp - wrist)
