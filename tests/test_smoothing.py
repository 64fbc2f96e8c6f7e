"""Offline zero-phase smoothing of the tracked states (tracking.smoothing)."""

from __future__ import annotations

import numpy as np

from bimimic.tracking.smoothing import finite_runs, smooth_runs


def test_runs_of_a_mask():
    ok = np.array([0, 1, 1, 0, 0, 1, 1, 1, 0, 1], bool)
    assert finite_runs(ok) == [(1, 3), (5, 8), (9, 10)]
    assert finite_runs(np.zeros(4, bool)) == []


def test_jitter_is_removed_without_lag_and_gaps_are_never_bridged():
    rng = np.random.default_rng(3)
    t = np.arange(300) / 30.0
    truth = np.column_stack([0.1 * np.sin(2 * np.pi * 0.5 * t), 0.3 * t])  # a 0.5 Hz swing, a drift
    X = truth + 0.02 * rng.standard_normal(truth.shape)
    X[140:150] = np.nan  # the hands lost for a third of a second
    S = smooth_runs(X, 3.0)
    ok = np.isfinite(X).all(axis=1)
    assert np.isnan(S[140:150]).all()  # the gap stays a gap
    err_raw = np.abs(X[ok] - truth[ok]).mean()
    err_smooth = np.abs(S[ok] - truth[ok]).mean()
    assert err_smooth < 0.5 * err_raw
    # zero-phase: the smoothed swing peaks when the true one does (a causal filter lags)
    a, b = 20, 130
    assert abs(np.argmax(S[a:b, 0]) - np.argmax(truth[a:b, 0])) <= 2
    # within a run it equals a Gaussian convolution of that run alone (an independent check)
    k = np.exp(-0.5 * (np.arange(-12, 13) / 3.0) ** 2)
    k /= k.sum()
    run = X[150:, 1]
    padded = np.concatenate([np.full(12, run[0]), run, np.full(12, run[-1])])
    ref = np.convolve(padded, k, mode="valid")
    np.testing.assert_allclose(S[150:, 1], ref, atol=1e-3)


def test_off_and_short_runs_are_left_alone():
    X = np.array([[0.0], [np.nan], [1.0], [2.0]])
    np.testing.assert_array_equal(smooth_runs(X, 0.0), X)
    S = smooth_runs(X, 2.0)
    assert S[0, 0] == 0.0 and np.isnan(S[1, 0])
