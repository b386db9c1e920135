"""The impedance law: eq 47 plus -K_act^-1 c l'_f; nothing changes when D = 0."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.damping import joint_damping
from compliant_arm_control.impedance import DampingTerm, ImpedanceLaw
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
L_HOME = tuple(inverse_kinematics(CONFIG.geometry, HOME))
K = np.diag([175.0, 350.0, 22.6])
T = 1e-3


def test_zero_damping_gives_the_stiffness_law_bit_for_bit():
    law, reference = ImpedanceLaw(CONFIG), StiffnessLaw(CONFIG)
    rng = np.random.default_rng(0)
    for k in range(50):
        lengths = np.array(L_HOME) + rng.normal(scale=2e-3, size=3)
        got = law.setpoints(lengths, K, (1.0, 0.0, -2.0), L_HOME, T if k else math.nan)
        assert got == reference.setpoints(lengths, K, (1.0, 0.0, -2.0), L_HOME)


def test_a_steady_twist_shifts_the_setpoints_by_the_joint_damping_force_over_k_act():
    """Moving at a constant twist V through home: after the filter settles, Delta r = -K_act^-1 c B^T V."""
    D = np.array([[12.0, 1.0, 0.0], [1.0, 20.0, 0.5], [0.0, 0.5, 1.5]])
    law, reference = ImpedanceLaw(CONFIG, D), StiffnessLaw(CONFIG)
    B = force_transmission_matrix(CONFIG.geometry, HOME)
    twist = np.array([0.02, -0.01, 0.05])
    rates = B.T @ twist  # l' = B^T X' (eq 44)
    for k in range(400):
        lengths = np.array(L_HOME) + rates * (k - 399) * T  # a ramp through home at the last sample
        got = law.setpoints(lengths, K, (0.0, 0.0, 0.0), L_HOME, T if k else math.nan)[0]
    stiff = reference.setpoints(lengths, K, (0.0, 0.0, 0.0), L_HOME)[0]
    expected = -(joint_damping(B, D) @ rates) / CONFIG.limbs.spring_stiffness
    np.testing.assert_allclose(np.subtract(got, stiff), expected, rtol=1e-9, atol=1e-15)
    # the wrench it stands for: B F = -D X' (F = K_act Delta r less the stiffness part, eq 47)
    np.testing.assert_allclose(B @ (CONFIG.limbs.spring_stiffness * expected), -D @ twist, rtol=1e-9)


def test_damping_term_updates_one_list_in_place():
    term = DampingTerm(CONFIG.limbs.spring_stiffness)
    term.set_joint_damping(np.eye(3) * 10.0)
    first = term.update([0.5, 0.7, 0.5], math.nan)
    second = term.update([0.5001, 0.7, 0.5], T)
    assert first is second is term.offsets
    assert second[0] == pytest.approx(-10.0 * term.filter.velocities[0] / 1751.0)
    term.reset()
    assert term.offsets == [0.0, 0.0, 0.0]
