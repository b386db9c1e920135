"""Least-squares stiffness identification on synthetic data with a known K."""

import numpy as np
import pytest

from compliant_arm_analysis.identification import (
    IdentificationError,
    MotionThresholds,
    check_excitation,
    estimate_velocity,
    fit_stiffness,
    identify_stiffness,
    relative_error,
)

RATE = 500.0
HOME = np.array([0.254, 0.508, 0.0])
# Table 1 experiment 2 desired K in SI (N/m, N/rad, N m/rad): symmetric, strongly coupled.
K_SYM = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]])
# A loaded mechanism: K[2,0] - K[0,2] = w_y, K[2,1] - K[1,2] = -w_x (as for a stack under load).
K_ASYM = K_SYM + np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-8.0, 5.0, 0.0]])
PRELOAD = np.array([1.5, -4.0, 0.2])
NOISE = np.array([0.3, 0.3, 0.02])  # [N, N, N m]


def motion(duration: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Multi-sine excitation of x, y, theta with incommensurate frequencies; times, poses, velocities."""
    t = np.arange(0.0, duration, 1 / RATE)
    amp = np.array([0.01, 0.008, 0.03])
    freq = np.array([[0.37, 0.91], [0.23, 0.71], [0.31, 0.53]])
    phase = rng.uniform(0, 2 * np.pi, size=(3, 2))
    x = np.zeros((len(t), 3))
    v = np.zeros((len(t), 3))
    for a in range(3):
        for j in range(2):
            w = 2 * np.pi * freq[a, j]
            x[:, a] += amp[a] / 2 * np.sin(w * t + phase[a, j])
            v[:, a] += amp[a] / 2 * w * np.cos(w * t + phase[a, j])
    return t, HOME + x, v


def ar1(n: int, rho: float, sigma: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """AR(1) noise (n, 3) with stationary standard deviation sigma."""
    e = rng.normal(size=(n, 3)) * sigma * np.sqrt(1 - rho**2)
    out = np.empty_like(e)
    out[0] = e[0] / np.sqrt(1 - rho**2)
    for i in range(1, n):
        out[i] = rho * out[i - 1] + e[i]
    return out


def wrenches(k: np.ndarray, x: np.ndarray, v: np.ndarray, damping: np.ndarray, noise: np.ndarray) -> np.ndarray:
    return PRELOAD + (x - x.mean(axis=0)) @ k.T + v @ damping.T + noise


def test_symmetric_fit_recovers_k_offset_and_damping_within_stderr():
    rng = np.random.default_rng(3)
    t, x, v = motion(20.0, rng)
    d = np.diag([9.3, 9.3, 0.4])
    w = wrenches(K_SYM, x, v, d, rng.normal(size=x.shape) * NOISE)
    fit = fit_stiffness(x, w, v, symmetric=True)
    z = (fit.stiffness - K_SYM) / fit.stderr
    assert np.all(np.abs(z) < 4.5), z
    np.testing.assert_allclose(fit.stiffness, K_SYM, rtol=0.02, atol=0.5)
    np.testing.assert_allclose(fit.stiffness, fit.stiffness.T)
    np.testing.assert_allclose(fit.offset_wrench, PRELOAD, atol=5 * fit.offset_stderr.max())
    np.testing.assert_allclose(np.diag(fit.damping), np.diag(d), atol=5 * np.diag(fit.damping_stderr).max())
    # white noise: robust and naive errors agree, residual RMS equals the noise
    np.testing.assert_allclose(fit.stderr, fit.stderr_iid, rtol=0.35)
    np.testing.assert_allclose(fit.residual_rms, NOISE, rtol=0.05)
    assert fit.samples == len(t)


def test_full_fit_recovers_non_symmetric_k_and_symmetric_fit_gives_its_symmetric_part():
    rng = np.random.default_rng(4)
    _, x, v = motion(20.0, rng)
    w = wrenches(K_ASYM, x, v, np.zeros((3, 3)), rng.normal(size=x.shape) * NOISE)
    both = identify_stiffness(x, w, None)
    full, sym = both.full, both.symmetric
    assert np.all(np.abs((full.stiffness - K_ASYM) / full.stderr) < 4.5)
    asym = full.stiffness[2, 0] - full.stiffness[0, 2]
    assert asym == pytest.approx(-8.0, abs=5 * np.hypot(full.stderr[2, 0], full.stderr[0, 2]))
    assert full.damping is None and sym.damping is None
    # the symmetric fit cannot represent the asymmetry: it lands between K[0,2] and K[2,0]
    assert K_ASYM[2, 0] - 1 < sym.stiffness[0, 2] < K_ASYM[0, 2] + 1


def test_autocorrelated_noise_stderr_is_consistent_across_realisations():
    """Over independent realisations the robust z-scores have unit spread; the iid ones do not."""
    z_hac, z_iid, n_eff = [], [], []
    for seed in range(12):
        rng = np.random.default_rng(100 + seed)
        _, x, v = motion(12.0, rng)
        w = wrenches(K_SYM, x, v, np.zeros((3, 3)), ar1(len(x), 0.95, NOISE, rng))
        fit = fit_stiffness(x, w, None, symmetric=True)
        z_hac.append((fit.stiffness - K_SYM)[np.triu_indices(3)] / fit.stderr[np.triu_indices(3)])
        z_iid.append((fit.stiffness - K_SYM)[np.triu_indices(3)] / fit.stderr_iid[np.triu_indices(3)])
        n_eff.append(fit.effective_samples / fit.samples)
    spread_hac = np.sqrt(np.mean(np.square(z_hac)))
    spread_iid = np.sqrt(np.mean(np.square(z_iid)))
    assert 0.6 < spread_hac < 1.6, spread_hac
    assert spread_iid > 3.0, spread_iid  # AR(1) 0.95 inflates the variance ~ (1+rho)/(1-rho) = 39x
    assert 0.01 < np.median(n_eff) < 0.1  # about (1-rho)/(1+rho) = 0.026 of the samples are independent


def test_damping_term_removes_the_bias_of_motion_correlated_with_velocity():
    """A slow push in one direction (velocity correlated with displacement) biases K unless D is fitted."""
    rng = np.random.default_rng(5)
    t, x, v = motion(20.0, rng)
    ramp = np.clip(t / 10.0, 0, 1) * 0.02  # 20 mm push over 10 s, then hold
    x[:, 1] += ramp
    v[:, 1] += np.where(t < 10.0, 0.002, 0.0)
    d = np.diag([50.0, 3000.0, 2.0])  # very damped (slow-motion) environment coupling
    w = wrenches(K_SYM, x, v, d, rng.normal(size=x.shape) * NOISE)
    with_d = fit_stiffness(x, w, v, symmetric=True)
    without = fit_stiffness(x, w, None, symmetric=True)
    assert abs(with_d.stiffness[1, 1] - K_SYM[1, 1]) < min(4.5 * with_d.stderr[1, 1], 0.005 * K_SYM[1, 1])
    assert abs(without.stiffness[1, 1] - K_SYM[1, 1]) > 0.03 * K_SYM[1, 1]


def test_velocity_estimate_matches_analytic_derivative():
    rng = np.random.default_rng(6)
    t, x, v = motion(5.0, rng)
    np.testing.assert_allclose(estimate_velocity(t, x)[20:-20], v[20:-20], atol=1e-4)
    irregular = np.sort(rng.uniform(0, 5.0, size=2000))
    _, xi, vi = motion(5.0, np.random.default_rng(6))
    xi = np.column_stack([np.interp(irregular, t, xi[:, a]) for a in range(3)])
    vi = np.column_stack([np.interp(irregular, t, vi[:, a]) for a in range(3)])
    np.testing.assert_allclose(estimate_velocity(irregular, xi)[50:-50], vi[50:-50], atol=5e-3)


def test_too_little_rotation_names_theta_and_its_rms():
    rng = np.random.default_rng(7)
    _, x, v = motion(10.0, rng)
    x[:, 2] = 1e-5 * rng.normal(size=len(x))
    w = wrenches(K_SYM, x, v, np.zeros((3, 3)), rng.normal(size=x.shape) * NOISE)
    with pytest.raises(IdentificationError, match=r"too little motion in θ: [\d.]+e-0[56] rad rms, need 0\.001"):
        fit_stiffness(x, w)


def test_too_little_motion_lists_every_weak_direction():
    x = np.tile(HOME, (500, 1))
    x[:, 0] += np.linspace(-0.01, 0.01, 500)
    with pytest.raises(IdentificationError, match=r"y: [\d.e-]+ m rms, need 0\.0002; θ: [\d.e-]+ rad rms, need 0\.001"):
        check_excitation(x)


def test_collinear_motion_names_the_coupled_direction():
    rng = np.random.default_rng(8)
    _, x, _ = motion(10.0, rng)
    x[:, 2] = HOME[2] + 3.0 * (x[:, 0] - HOME[0])  # theta locked to x
    with pytest.raises(IdentificationError, match=r"collinear: direction \(\+0\.71·x -0\.71·θ\)"):
        check_excitation(x)


def test_thresholds_are_adjustable():
    x = np.tile(HOME, (500, 1)) + np.random.default_rng(9).normal(size=(500, 3)) * 1e-4
    with pytest.raises(IdentificationError, match="too little motion in x"):
        check_excitation(x)
    ex = check_excitation(x, MotionThresholds(min_rms=(5e-5, 5e-5, 5e-5)))
    np.testing.assert_allclose(ex.rms, 1e-4, rtol=0.15)
    assert ex.independence > 0.8


def test_bad_arrays_are_refused_with_the_reason():
    x = np.zeros((100, 3))
    with pytest.raises(IdentificationError, match=r"wrenches must have shape \(N, 3\)"):
        fit_stiffness(x, np.zeros((100, 2)))
    with pytest.raises(IdentificationError, match="wrenches has 99 samples, poses have 100"):
        fit_stiffness(x, np.zeros((99, 3)))
    bad = np.zeros((100, 3))
    bad[7, 1] = np.nan
    with pytest.raises(IdentificationError, match="1 non-finite samples \\(first at index 7\\)"):
        fit_stiffness(bad, np.zeros((100, 3)))
    with pytest.raises(IdentificationError, match="too few"):
        fit_stiffness(np.random.default_rng(0).normal(size=(5, 3)), np.zeros((5, 3)))


def test_predict_reproduces_the_model():
    rng = np.random.default_rng(10)
    _, x, v = motion(10.0, rng)
    w = wrenches(K_SYM, x, v, np.diag([5.0, 5.0, 0.1]), np.zeros_like(x))
    fit = fit_stiffness(x, w, v, symmetric=False)
    np.testing.assert_allclose(fit.predict(x, v), w, atol=1e-8)
    np.testing.assert_allclose(fit.stiffness, K_SYM, rtol=1e-9)


def test_relative_error_is_scaled_by_the_diagonal():
    ref = np.diag([100.0, 400.0, 1.0])
    k = ref.copy()
    k[0, 1] = k[1, 0] = 20.0  # 20 / sqrt(100 * 400) = 0.1
    k[2, 2] = 1.5
    e = relative_error(k, ref)
    assert e[0, 1] == pytest.approx(0.1)
    assert e[2, 2] == pytest.approx(0.5)
    assert e[0, 0] == 0.0


def test_cartesian_samples_match_the_core_kinematics_and_transmission():
    from compliant_arm_analysis.identification import cartesian_samples, transmission_matrices
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.kinematics import inverse_kinematics
    from compliant_arm_control.transmission import force_transmission_matrix, jacobian

    geometry = ArmConfig.default().geometry
    rng = np.random.default_rng(11)
    poses = HOME + rng.uniform(-1, 1, size=(40, 3)) * [0.03, 0.03, 0.1]
    lengths = np.array([inverse_kinematics(geometry, p) for p in poses])
    forces = rng.normal(size=(40, 3)) * 10.0
    rates = rng.normal(size=(40, 3)) * 0.01
    lengths[5] = [0.1, 2.0, 0.1]  # no assembly
    out = cartesian_samples(geometry, lengths, forces, rates)
    assert out.valid.tolist() == [i != 5 for i in range(40)]
    assert "limb" in out.first_error or "triangle" in out.first_error
    ok = out.valid
    np.testing.assert_allclose(out.poses[ok], poses[ok], atol=1e-9)
    expected_b = np.array([force_transmission_matrix(geometry, p) for p in poses])
    np.testing.assert_allclose(transmission_matrices(geometry, poses), expected_b, atol=1e-12)
    np.testing.assert_allclose(out.wrenches[ok], -np.einsum("nij,nj->ni", expected_b, forces)[ok], atol=1e-9)
    expected_v = np.array([jacobian(geometry, p) @ r for p, r in zip(poses, rates, strict=True)])
    np.testing.assert_allclose(out.velocities[ok], expected_v[ok], atol=1e-9)
