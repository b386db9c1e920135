"""The simulator reproduces the paper's one-limb results (Sugar & Kumar 2002, sec 3.1.1 and sec 4).

- Servo / force-control bandwidth with the end effector clamped: 24 Hz, found from simulated data as the
  frequency where the phase of the measured force over the commanded force crosses -90 deg, both from
  stepped sines and from a continuous sine sweep.
- Fig 11 / eq 30: spring force over limb deflection of a limb running q_des = l (1 - K_des/K_act)
  (eq 29; eq 25 with l_o = home length) while the end effector is moved sinusoidally.
All numbers come from the simulated encoders (quantised lengths and deflections).
"""

import math

import numpy as np
import pytest
from scipy import signal

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.stiffness import single_limb_setpoint
from compliant_arm_sim.batch import run
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.limb import spring_force_over_deflection
from compliant_arm_sim.servo import servo_transfer_function
from compliant_arm_sim.simulator import Simulator
from compliant_arm_sim.sine_fit import phasor, zoh_input_phasor

CONFIG = ArmConfig.default()
LP = CONFIG.limbs
K_ACT = float(LP.spring_stiffness[0])
D1 = float(LP.free_length[0])
SERVO = (LP.servo_mass, LP.servo_damping, LP.servo_stiffness)


def clamped_force_response(frequency: float, amplitude: float = 0.001, step: float = 1e-3) -> complex:
    """Measured F_1 / (K_act r_des,1) with limb 1's setpoint a sine and the end effector clamped at home."""
    sim = Simulator(CONFIG, step=step, environment=EnvironmentSettings(mode="clamped"))
    w = 2 * math.pi * frequency
    settle = 0.2
    result = run(sim, settle + 6.0 / frequency, lambda l, v, f, t: (amplitude * math.sin(w * t), 0.0, 0.0))
    keep = result.t >= settle
    commanded = zoh_input_phasor(result.t[keep], K_ACT * result.setpoints[keep, 0], frequency, step)
    measured = phasor(result.t[keep], result.forces[keep, 0], frequency)
    return measured / commanded


def test_force_control_bandwidth_with_the_end_effector_fixed_is_24_hz():
    frequencies = np.array([16.0, 20.0, 22.0, 23.0, 24.0, 25.0, 26.0, 28.0, 32.0])
    response = np.array([clamped_force_response(f) for f in frequencies])
    phase = np.unwrap(np.angle(response))
    # where the phase crosses -90 deg (linear interpolation between the bracketing frequencies)
    i = int(np.argmax(phase < -math.pi / 2))
    assert i > 0, f"phase never crossed -90 deg: {np.degrees(phase)}"
    f90 = np.interp(-math.pi / 2, [phase[i], phase[i - 1]], [frequencies[i], frequencies[i - 1]])
    assert f90 == pytest.approx(24.0, abs=1.0)
    # a second-order fit 1/H = 1 - (m/K) w^2 + j (b/K) w to the data gives the same natural frequency
    omega = 2 * np.pi * frequencies
    coefficients, *_ = np.linalg.lstsq(-(omega**2)[:, None], np.real(1.0 / response) - 1.0, rcond=None)
    m_over_k = coefficients[0]
    fitted = math.sqrt(1.0 / m_over_k) / (2 * math.pi)
    assert fitted == pytest.approx(24.0, abs=1.0)
    # and the magnitude there is 1/(2 zeta) of the paper's constants, as a real servo loop would show
    assert abs(response[frequencies == 24.0][0]) == pytest.approx(
        abs(servo_transfer_function(24.0, *SERVO)), rel=0.02)


def test_swept_sine_in_the_clamp_gives_the_24_hz_servo_bandwidth():
    """A logarithmic sine sweep 2-60 Hz on limb 1's setpoint, end effector clamped, as a servo is measured.

    The frequency response is Welch's H1 = P_uy / P_uu of the measured force over K_act r_des; the
    setpoints are held for a step, so the estimate is divided by that hold, e^{-sT/2} sinc(fT).
    """
    step, duration, amplitude = 1e-3, 20.0, 0.0005  # 2 pi 60 Hz 0.5 mm = 0.19 m/s, inside the speed limit
    sim = Simulator(CONFIG, step=step, environment=EnvironmentSettings(mode="clamped"))
    result = run(sim, duration, lambda l, v, f, t: (
        amplitude * signal.chirp(t, 2.0, duration, 60.0, method="logarithmic"), 0.0, 0.0))
    u = K_ACT * result.setpoints[:, 0]
    y = result.forces[:, 0] - result.forces[0, 0]
    f, p_uy = signal.csd(u, y, fs=1.0 / step, nperseg=2048)
    _, p_uu = signal.welch(u, fs=1.0 / step, nperseg=2048)
    _, coherence = signal.coherence(u, y, fs=1.0 / step, nperseg=2048)
    band = (f > 5.0) & (f < 45.0)
    f, coherence = f[band], coherence[band]
    response = (p_uy / p_uu)[band] * np.exp(1j * np.pi * f * step) / np.sinc(f * step)
    assert coherence.min() > 0.99  # the estimate is meaningful over the whole band
    phase = np.unwrap(np.angle(response))
    i = int(np.argmax(phase < -math.pi / 2))
    assert i > 0, f"phase never crossed -90 deg: {np.degrees(phase)}"
    f90 = np.interp(-math.pi / 2, [phase[i], phase[i - 1]], [f[i], f[i - 1]])
    assert f90 == pytest.approx(24.0, abs=1.0)
    expected = servo_transfer_function(f, *SERVO)
    assert np.max(np.abs(response - expected) / np.abs(expected)) < 0.03


def limb_stiffness_response(k_des: float, frequency: float, amplitude: float, step: float) -> complex:
    """Measured F_1 / l_1 (deviation from home) with limb 1 on eq 25 and the end effector moved along y."""
    env = EnvironmentSettings(mode="operator", operator_rigid=True, operator_amplitude=(0.0, amplitude, 0.0),
                              operator_frequency=(0.0, frequency, 0.0), operator_fade_in=0.0)
    sim = Simulator(CONFIG, step=step, environment=env)

    def single_limb_law(lengths, velocities, forces, t):
        # Sugar & Kumar 2002, eq 25 with f_des = 0, l_o = home length (eq 29 about home)
        return single_limb_setpoint(lengths[0], k_des, K_ACT, D1, 0.0, D1), 0.0, 0.0

    settle = 0.3
    result = run(sim, settle + max(2.0 / frequency, 0.2), single_limb_law)
    keep = result.t >= settle
    return phasor(result.t[keep], result.forces[keep, 0], frequency) / phasor(
        result.t[keep], result.lengths[keep, 0], frequency)


@pytest.mark.parametrize("k_des", [175.1, 875.6, 2627.0])  # 1.75, 8.756, 26.27 N/cm: Fig 11's range
def test_spring_force_over_deflection_follows_eq30(k_des):
    """With a fast controller (4 kHz) the simulated limb matches eq 30 within 2.5 % from 1 to 50 Hz."""
    for frequency in (1.0, 3.0, 10.0, 20.0, 50.0):
        measured = limb_stiffness_response(k_des, frequency, 0.001, 2.5e-4)
        expected = spring_force_over_deflection(frequency, k_des, K_ACT, *SERVO)
        assert abs(measured - expected) / abs(expected) < 0.025, (k_des, frequency, measured, expected)


def test_at_1_khz_the_only_difference_from_eq30_is_the_sample_and_hold_of_the_setpoint():
    """At the default 1 ms step the servo sees q_des held for a step: eq 30 with H(s) e^{-sT/2} sinc(fT)."""
    step = 1e-3
    k_des = 175.1
    for frequency in (3.0, 10.0, 20.0):
        measured = limb_stiffness_response(k_des, frequency, 0.001, step)
        s = 2j * math.pi * frequency
        held = servo_transfer_function(frequency, *SERVO) * np.exp(-s * step / 2) * np.sinc(frequency * step)
        expected = -K_ACT * (1.0 - held * (1.0 - k_des / K_ACT))
        assert abs(measured - expected) / abs(expected) < 0.015, (frequency, measured, expected)


def test_spring_stiffness_tends_to_k_act_at_high_frequency():
    """sec 3.1.1: "at very high frequencies, the motor will no longer move" and F/l -> K_act."""
    for k_des in (175.1, 2627.0):
        low = abs(limb_stiffness_response(k_des, 1.0, 0.001, 2.5e-4))
        high = abs(limb_stiffness_response(k_des, 307.7, 0.0002, 2.5e-4))
        assert abs(low - K_ACT) > 0.4 * K_ACT  # at 1 Hz the controller still sets the stiffness
        assert high == pytest.approx(K_ACT, rel=0.01)
