"""Sensors: encoder quantisation, force from the measured deflection, seeded noise, velocity filter."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_sim.sensors import LimbSensors, SensorSettings, quantise

LP = ArmConfig.default().limbs
RES = 0.0254 / 5000.0


def sensors(**settings):
    return LimbSensors(LP.spring_stiffness, LP.free_length, LP.encoder_resolution, 1e-3, SensorSettings(**settings))


def test_encoder_step_is_5000_counts_per_inch():
    assert LP.encoder_resolution == pytest.approx(5.08e-6)
    assert quantise(0.508 + 0.4 * RES, RES) == pytest.approx(0.508, abs=1e-15)
    assert quantise(0.508 + 0.6 * RES, RES) == pytest.approx(0.508 + RES, abs=1e-15)


def test_lengths_are_quantised_and_force_comes_from_the_measured_deflection():
    s = sensors()
    d = LP.free_length
    # a compression of 2.3 encoder steps on limb 1 reads as 2 steps: F = K_act * 2 * step, not K_act * 2.3 * step
    lengths = (d[0] - 2.3 * RES, d[1] + 0.7 * RES, d[2])
    reading = s.measure(0.0, lengths, (0.0, 0.0, 0.0))
    k = LP.spring_stiffness
    assert reading.forces[0] == pytest.approx(k[0] * 2 * RES, rel=1e-9)
    assert reading.forces[1] == pytest.approx(-k[1] * 1 * RES, rel=1e-9)
    assert reading.forces[2] == 0.0
    for measured, true in zip(reading.lengths, lengths, strict=True):
        counts = measured / RES
        assert counts == pytest.approx(round(counts), abs=1e-6)
        assert abs(measured - true) <= RES / 2 + 1e-15


def test_actuator_position_changes_force_not_length():
    s = sensors()
    reading = s.measure(0.0, tuple(LP.free_length), (0.001, 0.0, -0.002))
    assert reading.lengths == pytest.approx(tuple(LP.free_length), abs=RES)
    assert reading.forces[0] == pytest.approx(LP.spring_stiffness[0] * 0.001, abs=LP.spring_stiffness[0] * RES)
    assert reading.forces[2] == pytest.approx(-LP.spring_stiffness[2] * 0.002, abs=LP.spring_stiffness[2] * RES)


def test_noise_is_seeded_and_has_the_requested_spread():
    def run(seed):
        s = sensors(noise_length=20e-6, noise_deflection=10e-6, seed=seed)
        return np.array([s.measure(k * 1e-3, tuple(LP.free_length), (0.0, 0.0, 0.0)).lengths + s.measure(
            k * 1e-3, tuple(LP.free_length), (0.0, 0.0, 0.0)).forces for k in range(2000)])

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # quantisation adds step^2/12 to the variance
    expected_length = math.sqrt(20e-6**2 + RES**2 / 12)
    assert np.std(a[:, 0]) == pytest.approx(expected_length, rel=0.1)
    expected_force = LP.spring_stiffness[0] * math.sqrt(10e-6**2 + RES**2 / 12)
    assert np.std(a[:, 3]) == pytest.approx(expected_force, rel=0.1)


def test_velocity_is_the_filtered_difference_of_the_quantised_length():
    s = sensors(velocity_cutoff=50.0)
    rate = 0.02  # m/s, 3.9 counts per sample
    readings = [s.measure(k * 1e-3, (0.5 + rate * k * 1e-3, 0.7, 0.5), (0.0, 0.0, 0.0)) for k in range(300)]
    assert readings[0].velocities == (0.0, 0.0, 0.0)
    late = np.array([r.velocities[0] for r in readings[200:]])
    assert np.mean(late) == pytest.approx(rate, rel=0.01)
    assert np.all(np.array([r.velocities[1] for r in readings]) == 0.0)
    # first-order low-pass: after one time constant 1/(2 pi 50) s the step response reaches 1 - 1/e
    tau_steps = round(1e3 / (2 * math.pi * 50.0))
    assert readings[tau_steps + 1].velocities[0] == pytest.approx(rate * (1 - math.exp(-1)), rel=0.15)


def test_bad_settings_are_refused_with_the_parameter_name():
    with pytest.raises(ValueError, match="sensor.noise_length"):
        SensorSettings(noise_length=-1.0)
    with pytest.raises(ValueError, match="sensor.velocity_cutoff"):
        SensorSettings(velocity_cutoff=0.0)
