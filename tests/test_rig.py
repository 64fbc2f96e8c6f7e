"""Geometry of the stereo rig: projection vs OpenCV, triangulation, epipolar distance."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from bimimic.calibration.rectification import rectify_pair, rectify_points, stereo_rectify
from bimimic.calibration.rig import (
    Camera,
    StereoRig,
    armar_wide_rig,
    default_rig,
    epipolar_distance,
    fundamental_matrix,
    in_image,
    pixel_shift,
    project,
    project_stereo,
    triangulate,
    undistort_points,
)


def _visible_points(rig: StereoRig, n: int, rng: np.random.Generator) -> np.ndarray:
    """Points 1-3 m in front of the left camera that both cameras see."""
    X = rng.uniform([-0.6, -0.45, 1.0], [0.6, 0.45, 3.0], (4 * n, 3))
    Xw = (X - rig.left.t) @ rig.left.R  # left-camera points -> world
    uL, uR = project_stereo(rig, Xw)
    ok = in_image(rig.left, uL) & in_image(rig.right, uR)
    return Xw[ok][:n]


@pytest.mark.parametrize("rig_fn", [default_rig, armar_wide_rig])
def test_project_matches_opencv(rig_fn) -> None:
    rig = rig_fn()
    X = _visible_points(rig, 500, np.random.default_rng(1))
    for cam in (rig.left, rig.right):
        rvec, _ = cv2.Rodrigues(cam.R)
        ref, _ = cv2.projectPoints(X, rvec, cam.t, cam.K, cam.dist)
        np.testing.assert_allclose(project(cam, X), ref.reshape(-1, 2), atol=1e-8)


def _camera_at_origin(fx: float, fy: float, cx: float, cy: float, dist) -> Camera:
    """A 640x480 camera at the world origin, looking along +z."""
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    return Camera(K, np.asarray(dist, float), np.eye(3), np.zeros(3), (640, 480))


def test_project_rational_model_matches_opencv() -> None:
    cam = _camera_at_origin(500, 505, 320, 240, [-0.3, 0.1, 1e-3, -2e-3, 0.02, 0.05, -0.01, 0.003])
    X = np.random.default_rng(2).uniform([-0.5, -0.4, 1], [0.5, 0.4, 2], (200, 3))
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, cam.dist)
    np.testing.assert_allclose(project(cam, X), ref.reshape(-1, 2), atol=1e-8)


def test_project_thin_prism_model_matches_opencv() -> None:
    dist = [-0.2, 0.05, 1e-3, 5e-4, 0.0, 0.0, 0.0, 0.0, 2e-3, -1e-3, 1.5e-3, 5e-4]
    cam = _camera_at_origin(700, 690, 330, 250, dist)
    X = np.random.default_rng(3).uniform([-0.4, -0.3, 1], [0.4, 0.3, 2], (200, 3))
    ref, _ = cv2.projectPoints(X, np.zeros(3), np.zeros(3), cam.K, cam.dist)
    np.testing.assert_allclose(project(cam, X), ref.reshape(-1, 2), atol=1e-8)


@pytest.mark.parametrize(
    "dist",
    [
        [],
        [-0.21, 0.37, 5e-4, 1.8e-3],  # the plumb bob: the short formula
        [-0.21, 0.37, 5e-4, 1.8e-3, 0.01],
        [-0.3, 0.1, 1e-3, -2e-3, 0.02, 0.05, -0.01, 0.003],
        [-0.2, 0.05, 1e-3, 5e-4, 0.0, 0.0, 0.0, 0.0, 2e-3, -1e-3, 1.5e-3, 5e-4],
    ],
)
def test_compiled_projection_equals_numpy_bit_for_bit(dist, monkeypatch) -> None:
    """The numba loop is numpy's arithmetic in numpy's order: the tracker's results do not move.

    Points behind, on and just in front of z = 0 and NaN points included.
    """
    import bimimic.calibration.rig as rig_module

    cam = _camera_at_origin(500, 505, 320, 240, dist)
    X = np.random.default_rng(4).normal([0.0, 0.0, 1.0], 1.0, (3000, 3))
    X[:5, 2], X[5:10, 2], X[10, 0] = 0.0, 1e-12, np.nan
    compiled = rig_module.project_camera_points(cam, X)
    monkeypatch.setattr(rig_module, "numba", None)
    with np.errstate(all="ignore"):
        reference = rig_module.project_camera_points(cam, X)
    assert np.isnan(compiled[:11]).all()
    np.testing.assert_array_equal(compiled, reference)


def test_points_behind_camera_are_nan() -> None:
    cam = default_rig().in_left_frame().left
    uv = project(cam, np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 2.0]]))
    assert np.isnan(uv[0]).all() and np.isfinite(uv[1]).all()


def test_armar_rig_figures() -> None:
    rig = default_rig()
    assert rig.baseline_m == pytest.approx(0.1115, abs=5e-4)
    assert rig.left.K[0, 0] == pytest.approx(865, abs=1)
    # its world frame is the calibration pattern about 1.7 m in front of the cameras
    assert np.linalg.norm(rig.left.t) == pytest.approx(1.73, abs=0.05)
    assert armar_wide_rig().baseline_m == pytest.approx(0.0838, abs=5e-4)


@pytest.mark.parametrize("method", ["dlt", "midpoint"])
@pytest.mark.parametrize("rig_fn", [default_rig, armar_wide_rig])
def test_triangulate_recovers_points(rig_fn, method) -> None:
    rig = rig_fn()
    X = _visible_points(rig, 300, np.random.default_rng(3))
    uL, uR = project_stereo(rig, X)
    np.testing.assert_allclose(triangulate(rig, uL, uR, method=method), X, atol=1e-6)


@pytest.mark.parametrize("rig_fn", [default_rig, armar_wide_rig])
def test_pixel_shift_lands_where_triangulation_finds_the_depth(rig_fn) -> None:
    """The right pixel of a left pixel at depth z: triangulating the pair gives back depth z,
    in the rig's own (pattern) world frame and in the left camera's frame."""
    for rig in (rig_fn(), rig_fn().in_left_frame()):
        uv = np.array([250.0, 300.0])
        z = np.array([1.2, 2.0, 3.5])
        shift = pixel_shift(rig, uv, z)
        X = triangulate(rig, np.tile(uv, (3, 1)), uv + shift)
        depth = (X @ rig.left.R.T + rig.left.t)[:, 2]
        np.testing.assert_allclose(depth, z, rtol=1e-6)
        assert np.all(shift[:, 0] < 0) and np.all(np.diff(shift[:, 0]) > 0)  # nearer: larger


def test_triangulate_noise_and_nan() -> None:
    rig = default_rig().in_left_frame()
    rng = np.random.default_rng(4)
    X = _visible_points(rig, 200, rng)
    uL, uR = project_stereo(rig, X)
    uL = uL + rng.normal(0, 0.5, uL.shape)
    uR = uR + rng.normal(0, 0.5, uR.shape)
    uL[0] = np.nan
    d = triangulate(rig, uL, uR, "dlt")
    m = triangulate(rig, uL, uR, "midpoint")
    assert np.isnan(d[0]).all() and np.isnan(m[0]).all()
    # with half-pixel noise the two methods differ far less than either differs from the truth:
    # depth error ~ z^2 / (f b) * disparity error = 9 / (865 * 0.11) * 0.7 px ~ 6 cm at 3 m
    gap = np.linalg.norm(d[1:] - m[1:], axis=1)
    assert np.median(gap) < 1e-3 and gap.max() < 0.02
    err = np.linalg.norm(d[1:] - X[1:], axis=1)
    assert np.median(err) < 0.03


def test_epipolar_distance_true_and_wrong_pairs() -> None:
    rig = armar_wide_rig()
    X = _visible_points(rig, 300, np.random.default_rng(5))
    uL, uR = project_stereo(rig, X)
    assert epipolar_distance(rig, uL, uR).max() < 1e-6
    wrong = epipolar_distance(rig, uL, np.roll(uR, 1, axis=0))
    assert np.median(wrong) > 20
    # a 3 px shift perpendicular to the (nearly horizontal) epipolar lines shows as ~3 px
    d = epipolar_distance(rig, uL, uR + [0.0, 3.0])
    assert np.median(d) == pytest.approx(3.0, rel=0.15)


def test_fundamental_matrix_matches_opencv_estimate() -> None:
    rig = default_rig()
    X = _visible_points(rig, 200, np.random.default_rng(6))
    uL, uR = project_stereo(rig, X)
    pl = undistort_points(rig.left, uL, pixels=True)
    pr = undistort_points(rig.right, uR, pixels=True)
    F_cv, _ = cv2.findFundamentalMat(pl, pr, cv2.FM_8POINT)
    F = fundamental_matrix(rig)
    F_cv = F_cv / np.linalg.norm(F_cv) * np.sign(F_cv.ravel() @ F.ravel())
    np.testing.assert_allclose(F, F_cv, atol=1e-6)


def test_relative_pose_and_world_pose() -> None:
    rig = default_rig()
    R, T = rig.relative_pose
    X = _visible_points(rig, 50, np.random.default_rng(7))
    xl = X @ rig.left.R.T + rig.left.t
    xr = X @ rig.right.R.T + rig.right.t
    np.testing.assert_allclose(xl @ R.T + T, xr, atol=1e-12)
    left_world = rig.in_left_frame()
    np.testing.assert_allclose(left_world.relative_pose[1], T, atol=1e-12)
    np.testing.assert_allclose(triangulate(left_world, *project_stereo(rig, X)), xl, atol=1e-6)


def test_scaled_camera_matches_resized_projection() -> None:
    cam = default_rig().left
    half = cam.scaled(0.5)
    assert half.size == (320, 240)
    X = _visible_points(default_rig(), 20, np.random.default_rng(8))
    # cv2.resize pixel-centre mapping: u_half = (u + 0.5) / 2 - 0.5
    np.testing.assert_allclose(project(half, X), (project(cam, X) + 0.5) * 0.5 - 0.5, atol=1e-9)


def test_rectified_rows_agree() -> None:
    rig = default_rig()
    X = _visible_points(rig, 100, np.random.default_rng(9))
    uL, uR = project_stereo(rig, X)
    rect = stereo_rectify(rig)
    rl = rectify_points(rig, uL, "left", rect)
    rr = rectify_points(rig, uR, "right", rect)
    np.testing.assert_allclose(rl[:, 1], rr[:, 1], atol=1e-6)
    img = np.zeros((480, 640, 3), np.uint8)
    outL, outR = rectify_pair(rig, img, img)
    assert outL.shape == img.shape and outR.shape == img.shape


def test_camera_rejects_bad_shapes() -> None:
    with pytest.raises(ValueError, match="dist"):
        Camera(np.eye(3), np.zeros(3), np.eye(3), np.zeros(3), (10, 10))
    with pytest.raises(ValueError, match="K"):
        Camera(np.eye(2), np.zeros(4), np.eye(3), np.zeros(3), (10, 10))
