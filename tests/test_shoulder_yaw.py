"""The torso's yaw from the shoulders' stereo depth: sleeve edges, their depth, the yaw."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bimimic.calibration.rig import default_rig, project
from bimimic.datasets.render import Capsule, Scene, StereoRenderer
from bimimic.datasets.scene import load_backgrounds
from bimimic.tracking.shoulder_yaw import (
    ROW_FRACTIONS,
    outer_edges,
    shoulder_depth_offset,
    sleeve_colour,
    yaw_correction,
)

SLEEVE = (150, 60, 90)  # BGR: a purple sleeve


def _bar(x_edge: float, width: int = 40) -> np.ndarray:
    """A grey image with a sleeve-coloured bar whose right edge lies at x_edge (anti-aliased)."""
    img = np.full((60, 120, 3), 200, np.uint8)
    shift = 4
    pts = np.array([[x_edge - width, 0], [x_edge, 0], [x_edge, 59.999], [x_edge - width, 59.999]])
    cv2.fillConvexPoly(
        img, np.round(pts * (1 << shift)).astype(np.int32), SLEEVE, cv2.LINE_AA, shift
    )
    return img


@pytest.mark.parametrize("x_edge", [70.0, 70.25, 70.5, 70.75])
def test_the_sleeves_edge_is_found_to_a_fraction_of_a_pixel(x_edge: float) -> None:
    img = _bar(x_edge)
    colour = sleeve_colour(img, np.array([50.0, 30.0]), 5)
    uv = np.array([[50.0, 10.0], [50.0, 30.0], [50.0, 50.0]])
    e = outer_edges(img, uv, np.ones(3), colour, 25.0, np.full(3, 40.0), np.full(3, 10.0))
    # the reference: the bar's covered area along the row (the pixel centred at x covers
    # x - 0.5 .. x + 0.5), from its blue channel: 150 on the sleeve, 200 beside it
    coverage = (200.0 - img[30, 50:90, 0]) / 50.0
    assert np.abs(e[:, 0] - (49.5 + coverage.sum())).max() < 0.15
    assert np.array_equal(e[:, 1], uv[:, 1])


def test_a_scan_that_starts_beside_the_sleeve_finds_its_run_or_nothing() -> None:
    img = _bar(70.0)  # the sleeve spans x 30-70
    colour = sleeve_colour(img, np.array([50.0, 30.0]), 5)
    # the model's arm 6 px outside the real one: the run is found inward
    e = outer_edges(img, np.array([[76.5, 30.0]]), np.ones(1), colour, 25.0, [20.0], [10.0])
    start = outer_edges(img, np.array([[50.0, 30.0]]), np.ones(1), colour, 25.0, [40.0], [10.0])
    assert abs(e[0, 0] - start[0, 0]) < 1e-9 and 70.0 < e[0, 0] < 71.0
    # nothing of the colour within reach, no edge within reach, off the image
    far = outer_edges(img, np.array([[95.0, 30.0]]), np.ones(1), colour, 25.0, [20.0], [10.0])
    long = outer_edges(img, np.array([[35.0, 30.0]]), np.ones(1), colour, 25.0, [10.0], [5.0])
    off = outer_edges(img, np.array([[115.0, 30.0]]), np.ones(1), colour, 25.0, [20.0], [5.0])
    assert np.isnan(far).all() and np.isnan(long).all() and np.isnan(off).all()


def _rendered_arm(depth_m: float):
    """An upper arm (4.5 cm radius, hanging, 30 cm) at ``depth_m`` in front of the
    ARMAR-III head, over its real kitchen background; world = left camera frame."""
    rig = default_rig().in_left_frame()
    top = np.array([0.25, -0.15, depth_m])
    bottom = top + np.array([0.02, 0.30, 0.0])
    scene = Scene([Capsule(top, bottom, 0.045, 0.038, SLEEVE)])
    images = StereoRenderer(rig, load_backgrounds(), np.random.default_rng(0)).render(scene)
    return rig, images, top, bottom


@pytest.mark.parametrize("depth_m", [1.8, 2.3])
@pytest.mark.parametrize("model_off_m", [0.0, 0.06, -0.06])
def test_the_upper_arms_depth_near_the_shoulder_against_the_models(
    depth_m: float, model_off_m: float
) -> None:
    """A model arm 6 cm too near or too far (one pixel of disparity and a bit) is told so."""
    rig, images, top, bottom = _rendered_arm(depth_m)
    model = np.array([0.0, 0.0, model_off_m])
    A = (top + model)[None] + ROW_FRACTIONS[:, None] * (bottom - top)[None]
    uv = (project(rig.left, A), project(rig.right, A))
    radius = 0.045 + ROW_FRACTIONS * (0.038 - 0.045)
    colour = sleeve_colour(images[0], uv[0][3], 5)
    found = shoulder_depth_offset(
        rig, images, uv, (1.0, 1.0), A[:, 2], rig.left.K[0, 0] * radius / A[:, 2], colour, 25.0
    )
    assert found is not None and found.samples >= 6
    assert abs(found.offset_m - (-model_off_m)) < 0.02


def test_no_depth_where_the_sleeve_is_not_there() -> None:
    rig, images, top, bottom = _rendered_arm(2.0)
    A = (top + [0.3, 0.0, 0.0])[None] + ROW_FRACTIONS[:, None] * (bottom - top)[None]
    uv = (project(rig.left, A), project(rig.right, A))
    colour = sleeve_colour(images[0], project(rig.left, (0.5 * (top + bottom))[None])[0], 5)
    r_px = rig.left.K[0, 0] * 0.045 / A[:, 2]
    assert shoulder_depth_offset(rig, images, uv, (1.0, 1.0), A[:, 2], r_px, colour, 25.0) is None


def test_the_yaw_correction_turns_the_shoulders_by_their_depth_difference() -> None:
    """Shoulders 0.38 m apart at yaw psi: z_left - z_right = 0.38 sin(psi) (analytic)."""
    w, psi, change = 0.38, np.radians(5.0), np.radians(12.0)
    slope = w * np.cos(psi)  # d(z_l - z_r) / d psi
    dz = w * np.sin(psi + change) - w * np.sin(psi)
    # the common part of the offsets is the torso's depth, not its yaw
    got = yaw_correction(0.5 * dz + 0.03, -0.5 * dz + 0.03, slope)
    assert abs(got - change) < np.radians(0.5)
