"""Servo model: exact discretisation, the paper's transfer function, stroke and speed limits."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_sim.servo import (
    ServoBank,
    servo_natural_frequency_hz,
    servo_transfer_function,
    transition_matrix,
)

LIMBS = ArmConfig.default().limbs
M2, B2, K2 = LIMBS.servo_mass, LIMBS.servo_damping, LIMBS.servo_stiffness


def bank(step=1e-3, max_speed=10.0):
    return ServoBank(M2, B2, K2, LIMBS.stroke_min, LIMBS.stroke_max, max_speed, step)


def test_paper_constants_give_24_hz_and_damping_0545():
    assert servo_natural_frequency_hz(M2, K2) == pytest.approx(24.0, abs=0.05)
    assert B2 / (2.0 * math.sqrt(K2 * M2)) == pytest.approx(0.545, abs=0.001)
    # the phase of q/q_des is -90 deg exactly at sqrt(K2/m2)
    h = servo_transfer_function(servo_natural_frequency_hz(M2, K2), M2, B2, K2)
    assert np.angle(h, deg=True) == pytest.approx(-90.0, abs=1e-9)
    assert servo_transfer_function(0.0, M2, B2, K2) == pytest.approx(1.0)


def test_exact_step_matches_ode_solution():
    """A 1 mm step (well below the speed limit) follows m2 r'' + b2 r' + K2 (r - r_des) = 0 exactly."""
    servos = bank(step=1e-3)
    servos.set_setpoints([0.001, 0.0, -0.0005])
    history = [servos.advance()[2][0] for _ in range(60)]

    def rhs(_t, x):
        return [x[1], (K2 * (0.001 - x[0]) - B2 * x[1]) / M2]

    sol = solve_ivp(rhs, (0.0, 0.06), [0.0, 0.0], t_eval=np.arange(1, 61) * 1e-3, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(history, sol.y[0], atol=1e-12)
    # overshoot of a zeta = 0.545 second-order system: exp(-pi zeta / sqrt(1 - zeta^2)) = 13 %
    assert max(history) / 0.001 - 1.0 == pytest.approx(math.exp(-math.pi * 0.545 / math.sqrt(1 - 0.545**2)),
                                                        abs=0.01)


def test_half_step_matrix_squares_to_full_step():
    full = np.array(transition_matrix(M2, B2, K2, 1e-3)).reshape(2, 2)
    half = np.array(transition_matrix(M2, B2, K2, 5e-4)).reshape(2, 2)
    np.testing.assert_allclose(half @ half, full, atol=1e-13)


def test_setpoints_are_clamped_to_the_stroke_and_reported():
    servos = bank()
    clamped = servos.set_setpoints([0.2, -0.01, -0.3])
    assert clamped == (True, False, True)
    assert servos.setpoints == [LIMBS.stroke_max, -0.01, LIMBS.stroke_min]
    for _ in range(2000):
        servos.advance()
    assert servos.positions[0] <= LIMBS.stroke_max
    assert servos.positions[2] >= LIMBS.stroke_min
    assert servos.positions[1] == pytest.approx(-0.01, abs=1e-9)


def test_non_finite_setpoint_is_refused():
    servos = bank()
    with pytest.raises(ValueError, match="limb 2"):
        servos.set_setpoints([0.0, float("nan"), 0.0])


def test_speed_limit_turns_a_large_step_into_a_ramp():
    servos = ServoBank(M2, B2, K2, LIMBS.stroke_min, LIMBS.stroke_max, LIMBS.max_speed, 1e-3)
    servos.set_setpoints([0.05, 0.0, 0.0])
    positions, speeds = [], []
    for _ in range(400):
        servos.advance()
        positions.append(servos.positions[0])
        speeds.append(servos.velocities[0])
    assert max(abs(v) for v in speeds) <= LIMBS.max_speed + 1e-12
    # 5 cm at 0.25 m/s takes 0.2 s: halfway at about 0.1 s (plus the loop's lag of b2/K2 = 7 ms)
    t_half = (np.argmax(np.array(positions) >= 0.025) + 1) * 1e-3
    assert t_half == pytest.approx(0.1 + B2 / K2, abs=0.005)
    assert positions[-1] == pytest.approx(0.05, abs=1e-6)
