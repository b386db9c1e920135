"""One limb: eq 23 sign convention and the paper's transfer functions eq 30–32."""

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_sim.limb import (
    limb_end_force,
    spring_energy,
    spring_force,
    spring_force_over_deflection,
    total_force_over_deflection,
)
from compliant_arm_sim.servo import servo_transfer_function

LP = ArmConfig.default().limbs
K_ACT = float(LP.spring_stiffness[0])
SERVO = (LP.servo_mass, LP.servo_damping, LP.servo_stiffness)


def test_spring_force_positive_when_compressed():
    # Sugar & Kumar 2002, eq 23: l < r + d is a compressed spring pushing outwards
    assert spring_force(0.50, 0.0, K_ACT, 0.508) == pytest.approx(K_ACT * 0.008)
    assert spring_force(0.52, 0.0, K_ACT, 0.508) == pytest.approx(-K_ACT * 0.012)
    assert spring_force(0.51, 0.002, K_ACT, 0.508) == 0.0
    assert spring_energy(0.50, 0.0, K_ACT, 0.508) == pytest.approx(0.5 * K_ACT * 0.008**2)


def test_bearing_damping_acts_on_relative_velocity():
    # Sugar & Kumar 2002, eq 28: moving limb end and servo together gives no damping force
    assert limb_end_force(0.508, 0.1, 0.0, 0.1, K_ACT, 0.508, LP.bearing_damping) == 0.0
    assert limb_end_force(0.508, 0.1, 0.0, 0.0, K_ACT, 0.508, LP.bearing_damping) == pytest.approx(-0.933)


@pytest.mark.parametrize("k_des", [175.1, 875.6, 1751.0, 2627.0])
def test_eq30_is_spring_force_of_the_servo_following_eq29(k_des):
    """f_spring = -K_act (l - q), q = H(s) q_des, q_des = l (1 - K_des/K_act)  =>  eq 30."""
    f = np.logspace(-1, 2.5, 40)
    h = servo_transfer_function(f, *SERVO)
    derived = -K_ACT * (1.0 - h * (1.0 - k_des / K_ACT))
    np.testing.assert_allclose(spring_force_over_deflection(f, k_des, K_ACT, *SERVO), derived, rtol=1e-12)


@pytest.mark.parametrize("k_des", [175.1, 1751.0, 2627.0])
def test_eq31_adds_the_end_mass_and_bearing_damping_of_eq28(k_des):
    f = np.logspace(-1, 2.5, 40)
    s = 2j * np.pi * f
    h = servo_transfer_function(f, *SERVO)
    q_over_l = h * (1.0 - k_des / K_ACT)
    derived = spring_force_over_deflection(f, k_des, K_ACT, *SERVO) - LP.end_mass * s**2 - LP.bearing_damping * s * (
        1.0 - q_over_l)
    total = total_force_over_deflection(f, k_des, K_ACT, LP.end_mass, LP.bearing_damping, *SERVO)
    np.testing.assert_allclose(total, derived, rtol=1e-10)


def test_limits_dc_gives_k_des_and_high_frequency_gives_k_act_and_inertia():
    k_des = 875.6
    assert spring_force_over_deflection(0.0, k_des, K_ACT, *SERVO) == pytest.approx(-k_des)
    # sec 3.1.1: "at very high frequencies ... converge to the nominal value of 17.51 N/cm"
    assert abs(spring_force_over_deflection(1e4, k_des, K_ACT, *SERVO)) == pytest.approx(K_ACT, rel=1e-4)
    # eq 32: the total force is dominated by -m1 s^2
    f = 1e4
    s = 2j * np.pi * f
    total = total_force_over_deflection(f, k_des, K_ACT, LP.end_mass, LP.bearing_damping, *SERVO)
    assert total / (-LP.end_mass * s**2) == pytest.approx(1.0, rel=1e-3)
