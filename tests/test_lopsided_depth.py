"""A pair whose blobs differ in size takes its depth from the smaller one (blobs.lopsided_depths)."""

from __future__ import annotations

import numpy as np
import pytest
from _stereo_scenes import hand_before_box

from bimimic.calibration.rig import pixel_shift
from bimimic.tracking.blobs import match_stereo_blobs, refine_stereo_depth
from bimimic.tracking.options import StereoMatchOptions
from bimimic.tracking.skin import find_blobs

HAND = (300, 200, 345, 245)  # the hand's square in the left image (x0, y0, x1, y1)
WINDOW = (1.0, 2.8)  # the person's depths (near, far), m


def _scene(z_box: float, merged: str, outward_px: int, z_hand: float = 1.9, seed: int = 5):
    """A textured hand square 1.9 m away before a textured box; in the view ``merged`` its
    blob is one with a 30-row strip of the box's skin above it, ``outward_px`` further
    from the other view (to the right in the right view, to the left in the left)."""
    rig, greys, (left, right), s, truth = hand_before_box(HAND, z_box, z_hand, seed)
    x0, y0, x1, y1 = HAND
    m, (dx, dy) = (right, s) if merged == "right" else (left, (0, 0))
    dx += outward_px if merged == "right" else -outward_px
    m[y0 + dy - 30 : y0 + dy, x0 + dx : x1 + dx] = 255
    return rig, greys, (left, right), truth


def _errors(scene, ratios):
    rig, greys, masks, truth = scene
    bl, br = find_blobs(masks[0]), find_blobs(masks[1])
    obs = match_stereo_blobs(rig, bl, br, StereoMatchOptions(), None, WINDOW)
    assert len(obs) == 1  # the merged blob still pairs (within the area ratio of 3)
    out = []
    for r in ratios:
        refined = refine_stereo_depth(
            rig, obs, bl, br, greys, masks, StereoMatchOptions(lopsided_ratio=r)
        )
        out.append(float(np.linalg.norm(refined.points[0] - truth)))
    return out


@pytest.mark.parametrize("z_box", [2.4, 3.2])
@pytest.mark.parametrize("merged", ["right", "left"])
def test_a_pair_merged_in_one_view_takes_the_smaller_blobs_depth(z_box, merged):
    """The strip moves the merged blob's centroid up and away from the other view (areas
    1.67 apart): the pair lies 9-20 cm too deep, and its point re-projected starts the NCC
    searches rows off, so the median of the three estimates misses too.  The smaller
    blob's own line gives the hand within 3 mm."""
    off, on = _errors(_scene(z_box, merged, 14), (0.0, 1.4))
    assert off > 0.05  # the control
    assert on < 0.01


@pytest.mark.parametrize("merged", ["right", "left"])
def test_a_merged_pair_is_only_ever_brought_nearer(merged):
    """A strip straight above puts the pair 4-6 cm too NEAR: background skin cannot do
    that to a hand before it, so the smaller blob's depth (deeper) is not taken."""
    off, on = _errors(_scene(2.4, merged, 0), (0.0, 1.4))
    assert off > 0.03
    assert on == off


def test_a_pair_of_like_blobs_keeps_the_median():
    """Blobs of one size (no merge) are left to the median of the three estimates."""
    rig, greys, masks, truth = _scene(2.4, "right", 14)
    x0, y0, x1, y1 = HAND
    masks[1][:] = 0
    s = np.round(pixel_shift(rig, np.array([322.0, 222.0]), np.array([1.9]))[0]).astype(int)
    masks[1][y0 + s[1] : y1 + s[1], x0 + s[0] : x1 + s[0]] = 255
    bl, br = find_blobs(masks[0]), find_blobs(masks[1])
    obs = match_stereo_blobs(rig, bl, br, StereoMatchOptions(), None, WINDOW)
    on, off = (
        refine_stereo_depth(rig, obs, bl, br, greys, masks, StereoMatchOptions(lopsided_ratio=r))
        for r in (1.4, 0.0)
    )
    assert np.array_equal(on.points, off.points)
    assert np.linalg.norm(on.points[0] - truth) < 0.03


def test_a_bad_lopsided_ratio_is_a_clear_error():
    with pytest.raises(ValueError, match="lopsided_ratio must be >= 1"):
        StereoMatchOptions(lopsided_ratio=0.5)
