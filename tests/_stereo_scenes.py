"""A textured hand square before a textured box, seen by the default rig (not a test module)."""

from __future__ import annotations

import numpy as np

from bimimic.calibration.rig import default_rig, pixel_shift, triangulate
from bimimic.datasets.stereo_planes import textured_planes


def hand_before_box(square: tuple[int, int, int, int], z_box: float, z_hand: float, seed: int):
    """Rig (left camera frame), grey images, skin masks holding the square in each view
    (uint8, the right one shifted by the square's disparity), that shift (px, int) and the
    square centre's 3D point."""
    rig = default_rig().in_left_frame()
    greys = textured_planes(rig, square, z_box, z_hand, np.random.default_rng(seed))
    x0, y0, x1, y1 = square
    centre = np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])
    s = np.round(pixel_shift(rig, centre, np.array([z_hand]))[0]).astype(int)
    left = np.zeros((480, 640), np.uint8)
    left[y0:y1, x0:x1] = 255
    right = np.zeros_like(left)
    right[y0 + s[1] : y1 + s[1], x0 + s[0] : x1 + s[0]] = 255
    truth = triangulate(rig, centre[None], (centre + pixel_shift(rig, centre, [z_hand])[0])[None])
    return rig, greys, (left, right), s, truth[0]
