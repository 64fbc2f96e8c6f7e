"""A hand merged with skin-coloured background in one view gets its point (blobs.one_view_pairs)."""

from __future__ import annotations

import numpy as np
import pytest
from _stereo_scenes import hand_before_box

from bimimic.tracking.blobs import match_stereo_blobs, one_view_pairs
from bimimic.tracking.options import StereoMatchOptions
from bimimic.tracking.skin import find_blobs

HAND = (300, 200, 345, 245)  # the hand's square in the left image (x0, y0, x1, y1)
WINDOW = (1.3, 2.8)  # the person's depths (near, far), m


def _scene(z_box: float, z_hand: float, merged: str | None, seed: int = 5):
    """Grey images and skin masks of a hand square before a textured box: in the view
    ``merged`` ("left", "right" or None) the hand is one blob with the box's skin
    region beside it, in the other it is a blob alone."""
    rig, greys, (left, right), s, truth = hand_before_box(HAND, z_box, z_hand, seed)
    x0, y0, x1, y1 = HAND
    # the box's skin, touching the hand on its right, larger than the hand
    if merged == "right":
        right[y0 + s[1] - 60 : y1 + s[1] + 60, x1 + s[0] : x1 + s[0] + 120] = 255
    elif merged == "left":
        left[y0 - 60 : y1 + 60, x1 : x1 + 120] = 255
    return rig, greys, (left, right), truth


def _pairs(rig, greys, masks):
    bl, br = find_blobs(masks[0]), find_blobs(masks[1])
    obs = match_stereo_blobs(rig, bl, br, StereoMatchOptions(), None, WINDOW)
    return obs, one_view_pairs(rig, bl, br, greys, masks, obs, WINDOW, StereoMatchOptions())


@pytest.mark.parametrize("z_box", [2.4, 3.2])
@pytest.mark.parametrize("merged", ["right", "left"])
def test_a_hand_merged_with_a_box_in_one_view_gets_its_point_and_depth(z_box, merged):
    rig, greys, masks, truth = _scene(z_box, 1.9, merged)
    obs, one = _pairs(rig, greys, masks)
    assert len(obs) == 0  # the control: the blobs do not pair (2025 against 16425 px)
    assert len(one) == 1
    assert np.linalg.norm(one.points[0] - truth) < 0.03
    # the blob is its view's own; the merged view has none of its own
    own = one.left_index[0] if merged == "right" else one.right_index[0]
    none = one.right_index[0] if merged == "right" else one.left_index[0]
    assert own == 0 and none == -1


def test_a_blob_whose_other_view_is_not_merged_gets_no_one_view_point():
    """Only a merge explains a missing pair: an unpaired blob whose other view holds no
    larger skin there (the hand hidden in that view) gets no point."""
    rig, greys, masks, _ = _scene(2.4, 1.9, merged=None)
    masks = (masks[0], np.zeros_like(masks[1]))
    obs, one = _pairs(rig, greys, masks)
    assert len(obs) == 0 and len(one) == 0


def test_skin_of_a_box_behind_the_person_gets_no_point():
    """A patch of the box seen alone in one view, merged in the other, matches at the box's
    depth, behind the person's depths: the search runs out there, so it is no hand."""
    rig, greys, masks, _ = _scene(3.6, 3.6, "right")  # the "hand" square is box too
    obs, one = _pairs(rig, greys, masks)
    assert len(one) == 0
    # the control: the same patch in front of the box (at a hand's depth) is found
    rig, greys, masks, truth = _scene(3.6, 2.0, "right")
    _, one = _pairs(rig, greys, masks)
    assert len(one) == 1 and np.linalg.norm(one.points[0] - truth) < 0.03
