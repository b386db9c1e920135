"""Cartesian damping: joint damping, effective mass, damping ratio, and the achievable (passive) limit.

The limit is checked against an independent model: one series-elastic limb (m1, b1, K_act, the servo of
eq 30–31, a continuous first-order filter and a Pade delay) written as polynomials here, its poles
coupled to passive environments computed with numpy.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from compliant_arm_control import damping
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import moving_pivot_positions
from compliant_arm_control.stiffness import joint_stiffness
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
LIMBS = CONFIG.limbs
HOME = CONFIG.geometry.home_pose
B_HOME = force_transmission_matrix(CONFIG.geometry, HOME)
K_EXP1 = np.diag([175.0, 350.0, 22.6])  # Table 1 experiment 1 desired, SI
T = damping.DEFAULT_SAMPLE_PERIOD
FC = 50.0


def test_joint_damping_maps_back_to_the_cartesian_damping():
    D = np.array([[20.0, 3.0, 0.5], [3.0, 40.0, -1.0], [0.5, -1.0, 2.0]])
    c = damping.joint_damping(B_HOME, D)
    np.testing.assert_allclose(B_HOME @ c @ B_HOME.T, D, atol=1e-12)
    np.testing.assert_allclose(c, c.T, atol=1e-12)


def test_effective_mass_is_the_kinetic_energy_of_effector_and_pivot_masses():
    """X'^T M X' / 2 = (m_e v^2 + I_e w^2 + m1 sum |P_i'|^2) / 2 with P_i' by finite differences."""
    rng = np.random.default_rng(3)
    for pose in (HOME, HOME + [0.01, -0.02, 0.1]):
        M = damping.effective_mass(CONFIG, pose)
        for _ in range(5):
            twist = rng.normal(size=3) * [0.1, 0.1, 0.5]
            h = 1e-7
            rates = (moving_pivot_positions(CONFIG.geometry, pose + h * twist)
                     - moving_pivot_positions(CONFIG.geometry, pose - h * twist)) / (2 * h)
            energy = 0.5 * (CONFIG.effector_mass * (twist[0] ** 2 + twist[1] ** 2)
                            + CONFIG.effector_inertia * twist[2] ** 2 + LIMBS.end_mass * np.sum(rates**2))
            assert 0.5 * twist @ M @ twist == pytest.approx(energy, rel=1e-7)


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.7])
def test_damping_ratio_on_a_mass_spring_gives_the_textbook_overshoot(zeta):
    m, k = 0.8, 175.0
    M, K = np.diag([m, 2.0, 0.1]), np.diag([k, 350.0, 22.6])
    D = damping.damping_from_ratio([zeta, 0.5, 0.5], K, M)
    assert D[0, 0] == pytest.approx(2.0 * zeta * math.sqrt(k * m), rel=1e-12)
    np.testing.assert_allclose(D - np.diag(np.diag(D)), 0.0, atol=1e-12)
    t = np.linspace(0.0, 3.0, 300001)
    _, x = signal.step(signal.lti([1.0], [m, D[0, 0], k]), T=t)
    overshoot = x.max() * k - 1.0
    assert overshoot == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2)), rel=1e-6)


def test_equal_ratios_damp_every_mode_of_the_coupled_arm_by_that_ratio():
    M = damping.effective_mass(CONFIG)
    K = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]])  # Table 1 exp 2
    D = damping.damping_from_ratio([0.4, 0.4, 0.4], K, M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.linalg.solve(M, K), -np.linalg.solve(M, D)]])
    poles = np.linalg.eigvals(A)
    np.testing.assert_allclose(-poles.real / np.abs(poles), 0.4, rtol=1e-9)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 3.0), min_size=3, max_size=3))
def test_damping_from_any_ratios_is_symmetric_positive_semidefinite(zeta):
    D = damping.damping_from_ratio(zeta, K_EXP1, damping.effective_mass(CONFIG))
    np.testing.assert_array_equal(D, D.T)
    assert np.linalg.eigvalsh(D)[0] >= -1e-9 * max(1.0, np.abs(D).max())


@pytest.mark.parametrize("zeta", [[0.1, 0.2], [0.1, -0.2, 0.3], [0.1, math.nan, 0.3]])
def test_damping_ratio_needs_three_finite_non_negative_values(zeta):
    with pytest.raises(ValueError, match="damping_ratio"):
        damping.damping_from_ratio(zeta, K_EXP1, np.eye(3))


# ---- the single-limb model, independently ---------------------------------------------------------
P = np.polynomial.Polynomial


def pade(tau):
    """Second-order Pade approximation of e^{-s tau}: (numerator, denominator)."""
    return P([1.0, -tau / 2, tau**2 / 12]), P([1.0, tau / 2, tau**2 / 12])


def limb_impedance(k, c, delay):
    """Z(s) = -f / (s l) of one limb as (numerator, denominator) polynomials in s.

    q = G e^{-s tau} q_des, q_des = l - (k l + c v) / K_act, v = wc/(s + wc) s l (the filter, its
    continuous equivalent),
    f = -K_act (l - q) - b1 (l' - q') (eq 28's left side); G = K2 / (m2 s^2 + b2 s + K2).
    """
    kact, b1 = LIMBS.spring_stiffness[0], LIMBS.bearing_damping
    dg = P([LIMBS.servo_stiffness, LIMBS.servo_damping, LIMBS.servo_mass])
    pn, pd = pade(delay)  # sample -> servo, on the whole setpoint
    # the filter: difference + discrete low-pass delay T/2 + T (1 - alpha)/alpha = 3.21 ms, as 1/wc = 3.18 ms
    hn, hd = P([1.0]), P([1.0])
    wc = 2 * math.pi * FC
    sw = P([wc, 1.0])
    s = P([0.0, 1.0])
    k2 = LIMBS.servo_stiffness
    # (1 - G e) + G e (k + s H c)/K_act over the common denominator K_act dg pd (s + wc) hd
    num = ((dg * pd - k2 * pn) * kact + k2 * pn * k) * sw * hd + k2 * pn * s * wc * hn * c
    return P([kact, b1]) * num, s * kact * dg * pd * sw * hd


def characteristic(num, den, env):
    """(env / s + num / den) s den / s: the closed loop's characteristic polynomial (den = s x ...)."""
    return env * P(den.coef[1:]) + num


def closed_loop_poles(k, c, delay, mass, damper, spring):
    """Poles of the limb end (mass m1) against an environment mass-damper-spring."""
    num, den = limb_impedance(k, c, delay)
    env = P([spring, damper, LIMBS.end_mass + mass])  # (M s^2 + B s + K) / s
    return characteristic(num, den, env).roots()


def model_limit(k, delay):
    """c_max of the polynomial model by a frequency sweep of Re Z = 0."""
    w = 2 * math.pi * damping.FREQUENCIES_HZ
    base_n, base_d = limb_impedance(k, 0.0, delay)
    full_n, full_d = limb_impedance(k, 1.0, delay)
    z0 = base_n(1j * w) / base_d(1j * w)
    z1 = full_n(1j * w) / full_d(1j * w) - z0
    bad = z1.real < 0
    return float(np.min(z0.real[bad] / -z1.real[bad]))


@pytest.mark.parametrize("k", [0.0, 175.0, 875.0, 1751.0])
def test_limb_limit_matches_the_polynomial_model_and_is_where_passivity_ends(k):
    delay = damping.DEFAULT_LOOP_DELAY
    limits, where = damping.limb_damping_limits([k, k, k], LIMBS, cutoff_hz=FC, loop_delay=delay)
    limit = float(limits[0])
    assert limit == pytest.approx(model_limit(k, delay), rel=0.03)
    assert 20.0 < limit < 60.0 and 30.0 < where[0] < 50.0  # above the servo's 24 Hz
    # below the limit: stable against every passive environment of a wide bank
    for mass in (0.0, 0.5, 5.0, 50.0):
        for spring in (0.0, 1e2, 1e3, 1e4, 1e5, 1e6):
            for damper in (0.0, 1.0, 100.0):
                poles = closed_loop_poles(k, 0.9 * limit, delay, mass, damper, spring)
                moving = poles[np.abs(poles) > 1e-6]  # s = 0: the free drift of a limb with no stiffness
                assert len(poles) - len(moving) <= (1 if k == 0.0 and spring == 0.0 else 0)
                assert moving.real.max() < 0.0, (mass, spring, damper, poles)
    # above it: a lossless environment tuned to the frequency where Re Z < 0 destabilises the limb
    c = 1.15 * limit
    w = 2 * math.pi * where[0]
    num, den = limb_impedance(k, c, delay)
    z = num(1j * w) / den(1j * w) + 1j * w * LIMBS.end_mass
    assert z.real < 0.0
    mass = 200.0
    spring = w * (z.imag + mass * w)  # reactance cancelled at w: the environment resonates there
    poles = closed_loop_poles(k, c, delay, mass, 0.0, spring)
    assert poles.real.max() > 0.0


def test_inherent_damping_is_the_low_frequency_real_part_of_the_limb_impedance():
    k = joint_stiffness(B_HOME, K_EXP1)
    c0 = damping.inherent_damping(LIMBS, k, damping.DEFAULT_LOOP_DELAY)
    num, den = limb_impedance(k[0, 0], 0.0, damping.DEFAULT_LOOP_DELAY)
    w = 2 * math.pi * 0.01
    assert c0[0, 0] == pytest.approx((num(1j * w) / den(1j * w)).real, rel=1e-4)
    # 13 N s/m per limb at Table 1 exp 1: the 24 Hz servo trails the limb by b2/K2 = 7.2 ms
    assert c0[0, 0] == pytest.approx((298.0 / 41223.0 + 1e-3) * (1751.0 - k[0, 0]) + 9.33 * k[0, 0] / 1751.0)


def test_the_filter_delay_lowers_the_limit():
    k = [175.0] * 3
    fast, _ = damping.limb_damping_limits(k, LIMBS, cutoff_hz=1e6, loop_delay=0.0)
    slow, _ = damping.limb_damping_limits(k, LIMBS, cutoff_hz=FC, loop_delay=damping.DEFAULT_LOOP_DELAY)
    assert slow[0] < 0.7 * fast[0]


def test_the_matrix_limit_reduces_to_the_limb_limit_for_one_limb():
    k = joint_stiffness(B_HOME, K_EXP1)
    limits, _ = damping.limb_damping_limits(np.diag(k), LIMBS)
    kd = np.diag(np.diag(k))
    for i in range(3):
        c = np.zeros((3, 3))
        c[i, i] = 10.0
        limit = damping.passivity_limit(c, kd, LIMBS)
        assert limit.stiffness_passive
        assert limit.scale * 10.0 == pytest.approx(limits[i], rel=1e-9)


def test_the_equal_springs_shortcut_agrees_with_the_general_hermitian_path():
    """The paper's arm has equal K_act: its fast path must give the general path's limit."""
    unequal = type(LIMBS)(**{**{f: getattr(LIMBS, f) for f in (
        "free_length", "stroke_min", "stroke_max", "max_speed", "end_mass", "bearing_damping", "servo_mass",
        "servo_damping", "servo_stiffness", "encoder_resolution")}, "spring_stiffness": LIMBS.spring_stiffness * (1 + 1e-12)})
    k = joint_stiffness(B_HOME, K_EXP1)
    c = damping.joint_damping(B_HOME, np.array([[20.0, 4.0, 1.0], [4.0, 30.0, -2.0], [1.0, -2.0, 2.0]]))
    fast, general = damping.passivity_limit(c, k, LIMBS), damping.passivity_limit(c, k, unequal)
    assert fast.scale == pytest.approx(general.scale, rel=1e-6)
    assert fast.frequency_hz == general.frequency_hz


# ---- check_damping_request -------------------------------------------------------------------------
def test_zero_damping_is_accepted_without_a_note():
    check = damping.check_damping_request(np.zeros(9), CONFIG, K_EXP1)
    assert check.ok and check.reason == "" and check.notes == ()


@pytest.mark.parametrize(("value", "words"), [
    ([1.0] * 8, "9 numbers"),
    ("abc", "9 numbers"),
    ([1, 0, 0, 0, math.nan, 0, 0, 0, 1], "D[1][1] = nan is not finite"),
    ([1, 0.5, 0, 0, 1, 0, 0, 0, 1], "must be symmetric"),
    ([1, 2, 0, 2, 1, 0, 0, 0, 1], "not positive semi-definite"),
])
def test_malformed_damping_is_refused_with_the_reason(value, words):
    check = damping.check_damping_request(value, CONFIG, K_EXP1)
    assert not check.ok and words in check.reason


def test_too_much_damping_names_the_limb_and_the_largest_scale_that_passes():
    D = np.diag([30.0, 60.0, 2.0])
    check = damping.check_damping_request(D, CONFIG, K_EXP1)
    assert not check.ok
    assert "limb 2" in check.reason and "scale D by at most" in check.reason
    assert 0.0 < check.max_scale < 1.0
    assert f"{check.max_scale:.3g}" in check.reason
    assert damping.check_damping_request(0.999 * check.max_scale * D, CONFIG, K_EXP1).ok
    assert not damping.check_damping_request(1.01 * check.max_scale * D, CONFIG, K_EXP1).ok


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 300.0), min_size=3, max_size=3), st.floats(-0.9, 0.9))
def test_any_refused_damping_scaled_by_the_reported_factor_passes(diagonal, coupling):
    D = np.diag(diagonal)
    D[0, 1] = D[1, 0] = coupling * math.sqrt(diagonal[0] * diagonal[1])
    check = damping.check_damping_request(D, CONFIG, K_EXP1)
    if check.ok:
        assert check.max_scale >= 1.0
    else:
        assert damping.check_damping_request(0.999 * check.max_scale * D, CONFIG, K_EXP1).ok


@settings(max_examples=80, deadline=None)
@given(st.lists(st.one_of(st.floats(), st.sampled_from([1e308, -1e308, 1e-308, 0.0])), min_size=9, max_size=9))
def test_any_nine_floats_get_a_verdict_never_an_exception(values):
    check = damping.check_damping_request(values, CONFIG, K_EXP1)
    assert check.ok or check.reason
    if check.ok:
        assert all(math.isfinite(v) for v in values)


def test_the_stroke_limit_refuses_damping_that_would_run_the_actuator_into_its_stop():
    # a preload near the stop leaves little stroke; a modest damping then needs more than is left
    preload = [LIMBS.spring_stiffness[0] * 0.0499, 0.0, 0.0]  # r0 = 49.9 mm of 50
    D = np.diag([5.0, 5.0, 0.5])
    check = damping.check_damping_request(D, CONFIG, K_EXP1, envelope=(0.0, 0.0, 0.0), preload=preload)
    assert not check.ok and "stroke" in check.reason and "limb 1" in check.reason
    assert damping.check_damping_request(0.999 * check.max_scale * D, CONFIG, K_EXP1,
                                         envelope=(0.0, 0.0, 0.0), preload=preload).ok
