"""One-limb transfer functions (eq 30–32, servo) and their estimation from simulated sweeps."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from scipy import signal

from compliant_arm_analysis.frequency_response import (
    FrequencyResponse,
    LimbModel,
    analyse_limb_sweep,
    estimate_transfer_function,
    minus_3db_hz,
    phase_crossover_hz,
    plot_bode,
    plot_model_family,
    servo_damping_ratio,
    servo_minus_3db_hz,
    servo_natural_frequency_hz,
    servo_response,
    sine_fit_response,
    spring_force_response,
    total_force_response,
)

PAPER = LimbModel()  # Table in Sec. 3.1.1, SI
K_ACT = 1751.0
RATE = 1000.0
ENCODER = 5.08e-6  # 5000 counts/inch
FREQS = np.array([0.3, 1.0, 3.0, 8.4, 24.0, 60.0])


def test_paper_constants_give_the_stated_24_hz_servo_bandwidth():
    assert servo_natural_frequency_hz(PAPER) == pytest.approx(24.0, abs=0.05)
    assert servo_damping_ratio(PAPER) == pytest.approx(0.545, abs=0.001)
    # the -3 dB point of the same system is well above 24 Hz; the phase is -90 deg at 24 Hz
    f3 = servo_minus_3db_hz(PAPER)
    assert abs(servo_response(PAPER, f3)) == pytest.approx(1 / np.sqrt(2), rel=1e-9)
    assert np.degrees(np.angle(servo_response(PAPER, servo_natural_frequency_hz(PAPER)))) == pytest.approx(-90.0)


@pytest.mark.parametrize("k_des", [175.0, 875.6, 2627.0])
def test_eq30_limits_are_minus_k_des_and_minus_k_act(k_des):
    assert spring_force_response(PAPER, k_des, 1e-5).real == pytest.approx(-k_des, rel=1e-6)
    assert spring_force_response(PAPER, k_des, 1e5).real == pytest.approx(-K_ACT, rel=1e-4)


def test_eq30_equals_spring_law_with_the_servo_following_eq29():
    """f_spring = -K_act (l - q), q = G q_des, q_des = l (1 - K_des / K_act) (eq 23, eq 26, eq 29)."""
    k_des = 525.0
    g = servo_response(PAPER, FREQS)
    expected = -K_ACT * (1 - g * (1 - k_des / K_ACT))
    np.testing.assert_allclose(spring_force_response(PAPER, k_des, FREQS), expected, rtol=1e-12)


def test_eq30_is_flat_when_k_des_equals_k_act():
    np.testing.assert_allclose(spring_force_response(PAPER, K_ACT, FREQS), -K_ACT, rtol=1e-12)


def test_eq31_equals_eq28_with_the_servo_following_eq29():
    """f_tot = -K_act (l - q) - m1 s^2 l - b1 s (l - q) (eq 28)."""
    k_des = 1313.0
    s = 2j * np.pi * FREQS
    q = servo_response(PAPER, FREQS) * (1 - k_des / K_ACT)
    expected = -K_ACT * (1 - q) - PAPER.end_mass * s**2 - PAPER.bearing_damping * s * (1 - q)
    np.testing.assert_allclose(total_force_response(PAPER, k_des, FREQS), expected, rtol=1e-12)


def test_eq31_low_frequency_is_minus_k_des_and_high_frequency_is_the_inertia_eq32():
    k_des = 350.0
    assert total_force_response(PAPER, k_des, 1e-5).real == pytest.approx(-k_des, rel=1e-6)
    f = 2e3
    s = 2j * np.pi * f
    assert total_force_response(PAPER, k_des, f) / (-PAPER.end_mass * s**2) == pytest.approx(1.0, abs=0.01)
    # Fig 12: the inertia deflects the curve from f_spring/l above about 2 Hz (soft setting)
    def deviation(f):
        return abs(total_force_response(PAPER, 175.0, f) / spring_force_response(PAPER, 175.0, f) - 1)

    assert deviation(0.5) < 0.1
    assert deviation(3.0) > 0.5


def simulate_clamped_servo_sweep(rng, duration=40.0):
    """End effector fixed; limb 1 setpoint swept 0.5-80 Hz; the servo is the 2nd-order system, sampled."""
    t = np.arange(0.0, duration, 1 / RATE)
    r_des = np.zeros((len(t), 3))
    r_des[:, 0] = 0.002 * signal.chirp(t, 0.5, duration, 80.0, method="logarithmic")
    servo = signal.tf2ss([PAPER.servo_stiffness], [PAPER.servo_mass, PAPER.servo_damping, PAPER.servo_stiffness])
    discrete = signal.cont2discrete(servo, 1 / RATE, "zoh")  # setpoints held between 1 kHz samples
    q_dev = signal.dlsim(discrete, r_des[:, 0])[1].ravel()
    d = np.array([0.508, 0.71842, 0.508])
    lengths = np.tile(d, (len(t), 1))  # clamped at zero force, r = 0 at rest
    q = np.column_stack([q_dev, np.zeros(len(t)), np.zeros(len(t))]) + d
    forces = -K_ACT * (lengths - q) + rng.normal(size=(len(t), 3)) * 0.05
    lengths = np.round(lengths / ENCODER) * ENCODER  # encoder quantisation (lengths are constant here)
    return t, lengths, forces, r_des, d


def test_servo_bandwidth_from_a_simulated_clamped_sweep_is_24_hz_within_1_hz():
    t, lengths, forces, r_des, d = simulate_clamped_servo_sweep(np.random.default_rng(1))
    sweep = analyse_limb_sweep(t, lengths, forces, 0, PAPER, t, r_des, free_length=d[0])
    assert sweep.stiffness is None  # the length did not move
    assert sweep.phase_crossover_hz == pytest.approx(24.0, abs=1.0)
    assert sweep.minus_3db_hz == pytest.approx(servo_minus_3db_hz(PAPER), abs=1.5)
    band = sweep.servo.band(1.0, 40.0, 0.9)
    np.testing.assert_allclose(band.magnitude, np.abs(servo_response(PAPER, band.frequency)), rtol=0.05)


def test_stiffness_response_from_a_simulated_length_sweep_matches_eq30():
    """The environment moves limb 1; the controller commands q_des = l (1 - K_des/K_act) (eq 29)."""
    rng = np.random.default_rng(2)
    duration, k_des = 40.0, 525.0
    t = np.arange(0.0, duration, 1 / RATE)
    length = 0.508 + 0.003 * signal.chirp(t, 0.3, duration, 50.0, method="logarithmic")
    measured = np.round(length / ENCODER) * ENCODER
    q_des = measured * (1 - k_des / K_ACT)
    num, den = ([PAPER.servo_stiffness], [PAPER.servo_mass, PAPER.servo_damping, PAPER.servo_stiffness])
    q = signal.lsim((num, den), q_des - q_des[0], t)[1] + q_des[0]
    force = -K_ACT * (length - q) + rng.normal(size=len(t)) * 0.05
    lengths = np.column_stack([measured, np.full(len(t), 0.718), np.full(len(t), 0.508)])
    forces = np.column_stack([force, np.zeros(len(t)), np.zeros(len(t))])
    sweep = analyse_limb_sweep(t, lengths, forces, 0, PAPER)
    assert sweep.servo is None
    band = sweep.stiffness.band(0.5, 30.0, 0.9)
    model = spring_force_response(PAPER, k_des, band.frequency)
    np.testing.assert_allclose(band.magnitude, np.abs(model), rtol=0.03)
    np.testing.assert_allclose(band.response.real[:3], -k_des, rtol=0.03)


def test_sine_fit_agrees_with_the_model_at_one_frequency():
    t = np.arange(0.0, 5.0, 1 / RATE)
    u = np.sin(2 * np.pi * 10.0 * t)
    y = signal.lsim(([PAPER.servo_stiffness], [PAPER.servo_mass, PAPER.servo_damping, PAPER.servo_stiffness]),
                    u, t)[1]
    steady = t > 1.0
    h = sine_fit_response(t[steady], u[steady], y[steady], 10.0)
    assert h == pytest.approx(complex(servo_response(PAPER, 10.0)), abs=2e-3)


def test_crossings_need_the_sweep_to_reach_them():
    f = np.linspace(0.5, 10.0, 50)
    fr = FrequencyResponse(f, servo_response(PAPER, f), np.ones_like(f))
    with pytest.raises(ValueError, match="never crosses -90"):
        phase_crossover_hz(fr)
    with pytest.raises(ValueError, match="never drops 3 dB"):
        minus_3db_hz(fr)


def test_a_limb_without_motion_is_not_a_sweep():
    t = np.arange(0.0, 2.0, 1 / RATE)
    with pytest.raises(ValueError, match="limb 2: neither its setpoint nor its length moves"):
        analyse_limb_sweep(t, np.full((len(t), 3), 0.5), np.zeros((len(t), 3)), 1, PAPER)


def test_estimator_refuses_mismatched_signals():
    with pytest.raises(ValueError, match="equal length"):
        estimate_transfer_function(np.zeros(100), np.zeros(99), RATE)


def test_plots_are_written(tmp_path):
    t, lengths, forces, r_des, d = simulate_clamped_servo_sweep(np.random.default_rng(3), duration=10.0)
    sweep = analyse_limb_sweep(t, lengths, forces, 0, PAPER, t, r_des, free_length=d[0])
    f = sweep.servo.frequency
    bode = plot_bode(tmp_path / "servo.png", sweep.servo, {"model": servo_response(PAPER, f)}, "q/q_des", "|q/q_des|")
    family = plot_model_family(tmp_path / "fig11_12.png", PAPER, [175.0, 875.6, 1751.0, 2627.0])
    for p in (bode, family):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert p.stat().st_size > 10_000
