"""Where stereo measures a hand's blob: its middle, or its fingertip end when it points at the camera."""

import numpy as np
import pytest

from bimimic.tracking.hand_point import HandPoint, end_on_weight

R = 0.035  # hand radius (m)
TCP, END = 0.4, 2.24  # wrist -> TCP, wrist -> fingertip sphere (hand_end_ratio x TCP)


def _hand(direction, at=(0.1, -0.2, 2.0), length=0.08):
    wrist = np.array(at, float)
    d = np.asarray(direction, float)
    return wrist[None], (wrist + length * d / np.linalg.norm(d))[None]


def test_a_hand_across_the_view_is_measured_at_its_middle():
    wrist, tcp = _hand([1.0, 0.2, 0.0])
    f = HandPoint(1.25, END, R, 0.5).point(wrist, tcp)
    np.testing.assert_allclose(f, wrist + 1.25 * (tcp - wrist), atol=1e-9)


def test_a_hand_pointing_at_the_camera_is_measured_at_its_fingertips():
    wrist = np.array([[0.0, 0.0, 2.0]])
    tcp = np.array([[0.0, 0.0, 1.92]])  # straight toward the camera at the origin
    f = HandPoint(1.25, END, R, 0.5).point(wrist, tcp)
    np.testing.assert_allclose(f, wrist + END * (tcp - wrist), atol=1e-9)
    # pointing away: the forearm hides the hand's near end, the middle stays
    away = HandPoint(1.25, END, R, 0.5).point(wrist, 2 * wrist - tcp)
    np.testing.assert_allclose(away, wrist + 1.25 * (wrist - tcp), atol=1e-9)


def test_the_weight_falls_as_the_hand_turns_from_the_ray():
    wrist = np.zeros((7, 3))
    wrist[:, 2] = 2.0
    angles = np.radians([0, 2, 4, 6, 8, 12, 30])
    d = np.stack([np.sin(angles), np.zeros(7), -np.cos(angles)], axis=1)
    tip = wrist + 0.15 * d
    w = end_on_weight(wrist, tip, R, 0.5)
    assert w[0] == pytest.approx(1.0)
    assert np.all(np.diff(w) < 0)
    # the far end shows beside the near one once the axis spans ~r/2 across the ray
    # through the hand's middle
    ray = (wrist + tip) / 2
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    across = np.linalg.norm(np.cross(tip - wrist, ray), axis=1)
    np.testing.assert_allclose(w, np.exp(-((across / (0.5 * R)) ** 2)), rtol=1e-3, atol=1e-6)
    assert w[-1] < 1e-6


def test_off_is_the_middle_everywhere():
    rng = np.random.default_rng(0)
    wrist = rng.normal(size=(20, 3)) * 0.2 + [0, 0, 2]
    tcp = wrist + rng.normal(size=(20, 3)) * 0.05
    t = HandPoint(1.25, END, R, 0.0).distance(wrist, tcp)
    np.testing.assert_array_equal(t, np.full(20, 1.25))
