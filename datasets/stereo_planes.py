"""A textured stereo pair with known depths: a far plane and a nearer square in front of it.

For the face layer's plane sweep (``tracking.depth_layers``): the far plane
stands for a face, the square for a hand in front of it.  Each plane is a
smoothed random texture; the right image is the left one moved by each
plane's disparity at the square's centre (a translation per plane: the
local geometry of the rig, distortion included, over a small region).
"""

from __future__ import annotations

import cv2
import numpy as np

from bimimic.calibration.rig import StereoRig, pixel_shift


def textured_planes(
    rig: StereoRig,
    square: tuple[int, int, int, int],
    z_far: float,
    z_near: float,
    rng: np.random.Generator,
    blur_px: float = 1.2,
) -> tuple[np.ndarray, np.ndarray]:
    """Left and right grey images (uint8): the square (x0, y0, x1, y1) at ``z_near``, the rest at ``z_far``."""
    w, h = rig.left.size
    x0, y0, x1, y1 = square
    centre = np.array([(x0 + x1 - 1) / 2.0, (y0 + y1 - 1) / 2.0])

    def moved(img: np.ndarray, s: np.ndarray) -> np.ndarray:
        M = np.float32([[1, 0, s[0]], [0, 1, s[1]]])
        return cv2.warpAffine(img, M, (w, h), flags=cv2.INTER_LINEAR)

    far, near = (
        cv2.GaussianBlur(rng.uniform(0, 255, (h, w)).astype(np.float32), (0, 0), blur_px)
        for _ in range(2)
    )
    inside = np.zeros((h, w), np.float32)
    inside[y0:y1, x0:x1] = 1
    left = np.where(inside > 0, near, far)
    s_far, s_near = pixel_shift(rig, centre, np.array([z_far, z_near]))
    right = np.where(moved(inside, s_near) > 0.5, moved(near, s_near), moved(far, s_far))
    return left.astype(np.uint8), right.astype(np.uint8)
