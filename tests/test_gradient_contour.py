"""The gradient cue, the projected limb contour and its look-up (Sec. 4's g_m)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest
from _tracker_data import body_pose, make_recording, truth
from scipy import ndimage

from bimimic.calibration.rig import default_rig, project
from bimimic.tracking.contour import (
    ViewGeometry,
    bilinear_lookup,
    cone_contour_means,
    project_points,
    silhouette_points,
    sphere_contour_means,
    sphere_outline,
)
from bimimic.tracking.gradient import gradient_image
from bimimic.tracking.options import GradientOptions


def test_gradient_is_max_abs_sobel() -> None:
    """Unwidened, the cue is max(|gx|, |gy|) of the 3x3 Sobel, scaled (scipy reference)."""
    rng = np.random.default_rng(1)
    gray = cv2.GaussianBlur(rng.integers(0, 256, (60, 80), dtype=np.uint8), (5, 5), 1.5)
    opts = GradientOptions(dilate=0, blur=0, saturation=60.0)
    g = gradient_image(gray, opts).astype(np.float64)
    f = gray.astype(np.float64)
    gx = ndimage.sobel(f, axis=1, mode="reflect")
    gy = ndimage.sobel(f, axis=0, mode="reflect")
    ref = np.clip(np.maximum(np.abs(gx), np.abs(gy)) * 255.0 / (4.0 * 60.0), 0, 255)
    inner = (slice(1, -1), slice(1, -1))  # borders: OpenCV reflects 101, scipy 'reflect' mirrors
    assert np.abs(g[inner] - ref[inner]).max() <= 1.0


def test_gradient_widening_spreads_edges() -> None:
    img = np.zeros((50, 50), np.uint8)
    img[:, 25:] = 200
    narrow = gradient_image(img, GradientOptions(dilate=0, blur=0))
    wide = gradient_image(img, GradientOptions(dilate=3, blur=5))
    assert (narrow[25] > 0).sum() < (wide[25] > 0).sum()
    assert narrow.max() == 255  # a strong edge saturates at 1.0
    assert wide.max() > 200  # and stays near it after widening


def test_bilinear_lookup_matches_cv2_remap() -> None:
    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, (40, 50), dtype=np.uint8)
    uv = rng.uniform([0, 0], [48.9, 38.9], size=(500, 2))
    ours = bilinear_lookup(img, uv)
    ref = (
        cv2.remap(
            img.astype(np.float32),
            uv[:, 0].astype(np.float32).reshape(-1, 1),
            uv[:, 1].astype(np.float32).reshape(-1, 1),
            cv2.INTER_LINEAR,
        ).ravel()
        / 255.0
    )
    np.testing.assert_allclose(ours, ref, atol=2e-3)  # cv2.remap uses 5-bit sub-pixel weights
    outside = bilinear_lookup(img, np.array([[-1.0, 5.0], [5.0, 45.0], [np.nan, 1.0]]))
    np.testing.assert_array_equal(outside, 0.0)


def test_silhouette_points_graze_the_cylinder() -> None:
    """Each silhouette point lies at the radius from the axis, on a ray tangent to the surface."""
    rng = np.random.default_rng(3)
    start = rng.normal(0, 0.2, (4, 2, 3)) + [0, 0, 2.0]
    end = start + rng.normal(0, 0.2, (4, 2, 3))
    r = np.array([0.04, 0.04])
    C = np.array([0.05, 0.0, 0.0])
    X = silhouette_points(start, end, r, r, C, 6)  # (P, L, 12, 3)
    axis = (end - start) / np.linalg.norm(end - start, axis=-1, keepdims=True)
    rel = X - start[:, :, None, :]
    along = np.einsum("plsk,plk->pls", rel, axis)
    radial = rel - along[..., None] * axis[:, :, None, :]
    np.testing.assert_allclose(np.linalg.norm(radial, axis=-1), 0.04, rtol=1e-9)
    # tangency: the view ray is perpendicular to the surface normal (the radial direction)
    ray = X - C
    cos = np.einsum("plsk,plsk->pls", ray, radial) / (
        np.linalg.norm(ray, axis=-1) * np.linalg.norm(radial, axis=-1)
    )
    assert np.abs(cos).max() < 0.03  # exact for the cylinder's axis-perpendicular offset
    # the offset at every sample is along axis x (p - C), np.cross's, per sample
    t = (np.arange(6) + 0.5) / 6
    p = start[:, :, None, :] + t[None, None, :, None] * (end - start)[:, :, None, :]
    n = np.cross((end - start)[:, :, None, :], p - C)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    np.testing.assert_allclose(X[:, :, :6], p + 0.04 * n, atol=1e-12)
    np.testing.assert_allclose(X[:, :, 6:], p - 0.04 * n, atol=1e-12)


@pytest.mark.parametrize("dist", [None, [-0.3, 0.1, 1e-3, -2e-3, 0.02, 0.05, -0.01, 0.003]])
def test_fused_contour_means_equal_the_numpy_path(dist) -> None:
    """The numba loops equal numpy: points, OpenCV-model projection, bilinear look-up, mean.

    On ARMAR-III's wide lens (strong distortion: its plumb bob, and a
    rational model), with limbs partly behind the camera or outside the
    image; the float image takes the numpy path.
    """
    from bimimic.calibration.rig import armar_wide_rig

    rig = armar_wide_rig().in_left_frame()
    if dist is not None:
        rig = dataclasses.replace(rig, left=dataclasses.replace(rig.left, dist=np.array(dist)))
    view = ViewGeometry.of(rig.left, np.eye(3), np.zeros(3))
    rng = np.random.default_rng(7)
    image = rng.integers(0, 256, (rig.left.size[1], rig.left.size[0]), dtype=np.uint8)
    start = rng.uniform([-1.5, -1.0, -0.2], [1.5, 1.0, 2.4], (50, 6, 3))
    end = start + rng.normal(0.0, 0.3, start.shape)
    r0, r1 = rng.uniform(0.03, 0.1, 6), rng.uniform(0.03, 0.1, 6)

    def numpy_mean(X: np.ndarray) -> np.ndarray:
        return bilinear_lookup(image, project_points(view, X)).mean(axis=-1, dtype=np.float64)

    cones = cone_contour_means(view, image, start, end, r0, r1, 5)
    ref = numpy_mean(silhouette_points(start, end, r0, r1, view.centre, 5))
    assert 0.05 < (ref > 0).mean() < 0.95  # some limbs outside the image or behind the camera
    np.testing.assert_allclose(cones, ref, atol=1e-6)
    spheres = sphere_contour_means(view, image, start[:, :1], np.array([0.1]), 10)[:, 0]
    np.testing.assert_allclose(
        spheres, numpy_mean(sphere_outline(start[:, 0], 0.1, view.centre, 10)), atol=1e-6
    )
    as_float = cone_contour_means(view, image.astype(np.float32) / 255, start, end, r0, r1, 5)
    np.testing.assert_allclose(as_float, cones, atol=1e-6)


def test_sphere_outline_is_the_tangent_circle() -> None:
    """Outline points: at the radius from the centre, on the circle facing the camera.

    That circle is the true outline to first order in r / distance.
    """
    rng = np.random.default_rng(8)
    c = rng.normal([0.0, 0.0, 2.0], 0.3, (5, 3))
    C = np.array([0.1, -0.05, 0.0])
    X = sphere_outline(c, 0.1, C, 12)
    np.testing.assert_allclose(np.linalg.norm(X - c[:, None], axis=-1), 0.1, rtol=1e-12)
    # perpendicular to the view direction (the exact tangent circle lies r^2/d nearer)
    v = (c - C) / np.linalg.norm(c - C, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("pnk,pk->pn", X - c[:, None], v), 0.0, atol=1e-12)


def test_projection_matches_opencv() -> None:
    rig = default_rig()
    view = ViewGeometry.of(rig.right, np.eye(3), np.zeros(3))
    X = np.random.default_rng(4).normal([0, 0, 0], [0.3, 0.3, 0.1], (50, 3))
    Xw = X  # tracking frame = world here
    uv = project_points(view, Xw[None])[0]
    rvec, _ = cv2.Rodrigues(rig.right.R)
    ref, _ = cv2.projectPoints(Xw, rvec, rig.right.t, rig.right.K, rig.right.dist)
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)
    np.testing.assert_allclose(project(rig.right, Xw), uv, atol=1e-9)


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory):
    folder = make_recording(tmp_path_factory.mktemp("grad") / "rec", frames=12, objects=False)
    return folder


def test_gradient_cue_peaks_at_true_pose(scene) -> None:
    """The contour of the true configuration sits on stronger edges than poses 5 cm or 10 deg off."""
    from bimimic.capture.recording import open_recording
    from bimimic.tracking.tracker import ARM_SLICE, Q_COLUMNS, BodyTracker

    rec = open_recording(scene)
    _, gt_body = truth(scene)
    R_cb, t_cb = body_pose(scene)
    tracker = BodyTracker(rec.rig, float(rec.meta["body_height_m"]))
    wins = total = 0
    for i in (0, 5, 11):
        left, right = rec.frame(i)
        _, _, grads = tracker.cues(left, right)
        q = np.concatenate([gt_body.left.joints[i], gt_body.right.joints[i]])
        variants = [q]
        shifts = [np.zeros(3)]
        for d in np.eye(3) * 0.05:  # torso moved by 5 cm along each axis, both signs
            for sgn in (1, -1):
                variants.append(q)
                shifts.append(sgn * d)
        for arm in ("left", "right"):
            for c in Q_COLUMNS[arm]:  # each estimated arm joint 10 deg off
                for sgn in (1, -1):
                    v = q.copy()
                    v[c] += sgn * np.radians(10)
                    variants.append(v)
                    shifts.append(np.zeros(3))
        Q = np.array(variants)
        o = t_cb + np.array(shifts)
        R = np.broadcast_to(R_cb, (len(Q), 3, 3))
        g = tracker.gradient_score(tracker.points_from_configuration(Q, R, o), grads)
        wins += int((g[0] > g[1:]).sum())
        total += len(g) - 1
    assert ARM_SLICE["left"].stop - ARM_SLICE["left"].start == 4
    assert wins / total >= 0.9, f"true pose beat only {wins}/{total} perturbed poses"
