"""Zero-phase smoothing of a tracked state sequence (offline, after the filter).

The particle filter's weighted mean jitters from frame to frame with the
particles' spread; a demonstration is recorded first and learnt later, so the
whole sequence is known and a symmetric (zero-phase) filter removes the jitter
without the lag a causal one would add.  Gaps (frames without a state) are
never bridged: each run of frames is smoothed on its own.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d


def finite_runs(ok: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a (T,) mask."""
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def smooth_runs(X: np.ndarray, sigma_frames: float) -> np.ndarray:
    """(T, D) rows smoothed with a Gaussian of ``sigma_frames`` within runs of finite rows.

    Rows with a NaN stay as they are and split the runs; a run is extended at
    its ends by its end values (``mode="nearest"``), so nothing is pulled
    toward the gap.
    """
    X = np.asarray(X, np.float64)
    out = X.copy()
    if sigma_frames <= 0 or len(X) == 0:
        return out
    ok = np.isfinite(X).all(axis=1)
    for a, b in finite_runs(ok):
        if b - a > 1:
            out[a:b] = gaussian_filter1d(X[a:b], sigma_frames, axis=0, mode="nearest")
    return out
