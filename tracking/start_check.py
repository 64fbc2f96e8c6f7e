"""The start checked against a second one, where a hand taken at the start may be merged.

A hand in front of a skin-coloured board or poster at the first frame is one
blob with it: too large for a hand, its centroid between the two and its
depth toward the board's (15-25 cm too far on the tuning renders).  Nothing
in one frame tells the two apart, and a track that starts on such a blob
follows it for seconds.  So where the first start took a hand larger than
``identity.start_check_radius_h``, the first ``start_check_s`` s are tracked
again with hands capped at that radius (the merged blob is then no hand, and
the arm finds its hand later, or by the static-skin layer), and the start
whose arms fit the image's edges better is kept.  The gradient cue is the
judge because it does not depend on which blob a hand took: an arm reaching
for the board's centroid lies off the arm's edges in the image.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Protocol

import numpy as np

from bimimic.demonstration import ARMS
from bimimic.tracking.options import TrackerOptions

#: frames after the start left out of the comparison (both filters settle)
SETTLE_FRAMES = 5


class _Result(Protocol):
    state: np.ndarray | None
    arm_gradient: dict[str, float]


def second_start_options(opts: TrackerOptions) -> TrackerOptions:
    """The options of the second start: hands at the start capped, no further check."""
    io = opts.identity
    return replace(
        opts,
        identity=replace(io, start_hand_radius_h=io.start_check_radius_h, start_check_s=0.0),
    )


def mean_arm_gradients(results: list[_Result], both: np.ndarray) -> dict[str, float]:
    """Each arm's mean gradient cue over the frames ``both`` (bool per result) marks."""
    return {
        a: float(np.mean([r.arm_gradient[a] for r, b in zip(results, both, strict=True) if b]))
        for a in ARMS
    }


def second_start_wins(first: list[_Result], second: list[_Result], margin: float) -> bool:
    """Whether the second start's arms fit the image better than the first's.

    Over the frames from ``SETTLE_FRAMES`` on where both have an estimate: an
    arm's mean gradient cue must rise by ``margin`` or more and neither arm's
    may fall by as much.
    """
    both = np.array(
        [a.state is not None and b.state is not None for a, b in zip(first, second, strict=True)]
    )
    both[:SETTLE_FRAMES] = False
    if not both.any():
        return False
    g1, g2 = mean_arm_gradients(first, both), mean_arm_gradients(second, both)
    gain = np.array([g2[a] - g1[a] for a in ARMS])
    return bool(gain.max() >= margin and gain.min() > -margin)
