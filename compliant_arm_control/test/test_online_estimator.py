"""Online stiffness estimate: recovers a known K within its standard errors, says when motion is lacking."""

import numpy as np
import pytest

from compliant_arm_control.online_estimator import (
    SampleWindow,
    excitation_problem,
    fit_stiffness,
)

# Table 1 experiment 2 desired stiffness in SI (Sugar & Kumar 2002)
K_TRUE = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]])
X0 = np.array([0.254, 0.508, 0.0])
W0 = np.array([0.5, -1.0, 0.05])


def motion(t, amplitude=(4e-3, 3e-3, 0.02), freqs=(0.7, 1.1, 1.7)):
    return X0 + np.column_stack([a * np.sin(2 * np.pi * f * t + p)
                                 for a, f, p in zip(amplitude, freqs, (0.0, 1.0, 2.0), strict=True)])


def test_recovers_known_stiffness_within_its_standard_errors():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 4.0, 1e-3)
    X = motion(t)
    noise = rng.normal(0.0, [0.05, 0.05, 0.005], size=X.shape)  # N, N, N m
    W = W0 + (X - X0) @ K_TRUE.T + noise
    fit = fit_stiffness(t, X, W)
    assert fit.valid and fit.samples == t.size
    z = np.abs(fit.stiffness - K_TRUE) / fit.stderr
    assert np.all(z < 4.5), z
    # stderr is a real error bar: predicted from noise / motion, not zero and not huge
    assert np.all(fit.stderr > 0.0)
    assert fit.stderr[0, 0] == pytest.approx(0.05 / (np.sqrt(t.size) * 4e-3 / np.sqrt(2)), rel=0.3)
    assert fit.residual_rms == pytest.approx(np.sqrt(np.mean(np.array([0.05, 0.05, 0.005]) ** 2)), rel=0.1)
    np.testing.assert_allclose(fit.excitation[0], 0.02 / np.sqrt(2), rtol=0.1)


def test_standard_errors_match_the_spread_of_estimates_under_correlated_noise():
    """1 kHz residuals are correlated (AR(1), rho = 0.995, as slow wrench noise is): the claimed errors
    must match the spread of estimates over independent windows, where the iid formula is ~14x too small."""
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 4.0, 1e-3)
    X = motion(t)
    rho, estimates, claimed = 0.995, [], []
    for _ in range(60):
        shocks = rng.normal(0.0, [0.05, 0.05, 0.005], size=X.shape) * np.sqrt(1 - rho**2)
        noise = np.empty_like(shocks)
        noise[0] = shocks[0] / np.sqrt(1 - rho**2)
        for i in range(1, len(t)):
            noise[i] = rho * noise[i - 1] + shocks[i]
        fit = fit_stiffness(t, X, W0 + (X - X0) @ K_TRUE.T + noise)
        estimates.append(fit.stiffness)
        claimed.append(fit.stderr)
    ratio = np.std(estimates, axis=0, ddof=1) / np.sqrt(np.mean(np.square(claimed), axis=0))
    assert np.all((ratio > 0.6) & (ratio < 1.6)), ratio


def test_damping_term_removes_the_velocity_bias():
    t = np.arange(0.0, 3.0, 1e-3)
    X = motion(t)
    V = np.gradient(X, t, axis=0)
    D = np.diag([30.0, 40.0, 2.0])
    W = W0 + (X - X0) @ K_TRUE.T + V @ D.T
    fit = fit_stiffness(t, X, W, fit_damping=True)
    np.testing.assert_allclose(fit.stiffness, K_TRUE, rtol=1e-3, atol=0.05)
    np.testing.assert_allclose(fit.damping, D, atol=0.05)
    # the same data fitted without the term is visibly off: the option matters
    plain = fit_stiffness(t, X, W)
    assert np.max(np.abs(plain.stiffness - K_TRUE)) > 1.0


def test_too_little_rotation_names_theta():
    t = np.arange(0.0, 2.0, 1e-3)
    X = motion(t, amplitude=(4e-3, 3e-3, 4.3e-5))
    W = (X - X0) @ K_TRUE.T
    fit = fit_stiffness(t, X, W)
    assert not fit.valid
    assert fit.message == "too little motion in θ: 3e-05 rad rms < 0.001"
    assert np.all(np.isnan(fit.stiffness))


def test_axes_moving_together_are_not_enough():
    t = np.arange(0.0, 2.0, 1e-3)
    s = np.sin(2 * np.pi * 0.9 * t)
    X = X0 + np.column_stack([5e-3 * s, 5e-3 * s, 0.02 * np.sin(2 * np.pi * 1.3 * t)])
    problem = excitation_problem(X - X.mean(axis=0), (1e-3, 1e-3, 1e-3))
    assert problem is not None and "move together" in problem
    assert "+1.00x" in problem and "-1.00y" in problem or "-1.00x" in problem and "+1.00y" in problem


def test_too_few_samples_is_invalid():
    t = np.arange(0.0, 0.01, 1e-3)
    fit = fit_stiffness(t, motion(t), np.zeros((t.size, 3)), min_samples=50)
    assert not fit.valid and "too few samples" in fit.message


def test_sample_window_keeps_the_last_seconds_and_the_newest_samples():
    window = SampleWindow(capacity=100)
    for n in range(250):
        window.add(n * 0.01, [n, 0, 0], [0, 0, n])
    assert len(window) == 100
    t, X, W = window.window(t_end=2.495, length=0.5)
    assert t.size == 50 and X[:, 0].min() == 200 and W[:, 2].max() == 249
