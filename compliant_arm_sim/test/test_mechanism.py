"""Mechanism dynamics: exact kinematics and B against compliant_arm_control, mass matrix, forces, statics."""

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics, moving_pivot_positions
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.mechanism import Mechanism, static_equilibrium, static_residual

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
RNG = np.random.default_rng(7)
POSES = [HOME + RNG.uniform([-0.03, -0.03, -0.1], [0.03, 0.03, 0.1]) for _ in range(8)]


@pytest.mark.parametrize("pose", POSES)
def test_lengths_and_limb_wrench_match_inverse_kinematics_and_b(pose):
    mech = Mechanism(CONFIG)
    np.testing.assert_allclose(mech.limb_lengths(*pose), inverse_kinematics(CONFIG.geometry, pose), atol=1e-15)
    twist = RNG.normal(size=3) * [0.1, 0.1, 0.5]
    B = force_transmission_matrix(CONFIG.geometry, pose)
    # Sugar & Kumar 2002, eq 42, eq 44: l' = B^T X'
    np.testing.assert_allclose(mech.limb_rates(*pose, *twist), B.T @ twist, atol=1e-14)
    r, rd = [0.01, -0.02, 0.005], [0.1, 0.0, -0.2]
    forces, wrench = mech.limb_forces(*pose, *twist, r, rd)
    lengths = inverse_kinematics(CONFIG.geometry, pose)
    k, d, b1 = CONFIG.limbs.spring_stiffness, CONFIG.limbs.free_length, CONFIG.limbs.bearing_damping
    expected = -k * (lengths - r - d) - b1 * (B.T @ twist - rd)  # eq 28 left side
    np.testing.assert_allclose(forces, expected, rtol=1e-12)
    np.testing.assert_allclose(wrench, B @ expected, rtol=1e-12, atol=1e-12)  # eq 41


@pytest.mark.parametrize("theta", [0.0, 0.3, -1.0])
def test_mass_matrix_is_rigid_body_plus_point_masses_at_the_moving_pivots(theta):
    mech = Mechanism(CONFIG)
    pose = np.array([0.25, 0.5, theta])
    expected = np.diag([CONFIG.effector_mass, CONFIG.effector_mass, CONFIG.effector_inertia])
    h = 1e-7
    jac = np.empty((3, 2, 3))  # pivot i, coordinate, pose component
    for j in range(3):
        step = np.zeros(3)
        step[j] = h
        jac[:, :, j] = (moving_pivot_positions(CONFIG.geometry, pose + step)
                        - moving_pivot_positions(CONFIG.geometry, pose - step)) / (2 * h)
    for i in range(3):
        expected = expected + CONFIG.limbs.end_mass * jac[i].T @ jac[i]
    np.testing.assert_allclose(mech.mass_matrix(theta), expected, atol=1e-7)


@pytest.mark.parametrize("pose", POSES[:4])
def test_accelerations_at_rest_are_minus_the_spring_energy_gradient_over_m(pose):
    mech = Mechanism(CONFIG)
    r = [0.004, -0.003, 0.002]
    h = 1e-7
    gradient = np.array([(mech.spring_energy(*(pose + h * e), r) - mech.spring_energy(*(pose - h * e), r)) / (2 * h)
                         for e in np.eye(3)])
    acc = mech.accelerations(*pose, 0.0, 0.0, 0.0, r, [0.0, 0.0, 0.0], 0.0, 0.0, 0.0)
    np.testing.assert_allclose(mech.mass_matrix(pose[2]) @ acc, -gradient, rtol=1e-5, atol=1e-6)


def test_static_equilibrium_at_zero_wrench_is_home_and_balances_a_wrench():
    np.testing.assert_allclose(static_equilibrium(CONFIG, [0, 0, 0], [0, 0, 0]), HOME, atol=1e-12)
    wrench = np.array([10.0, -30.0, 0.8])
    pose = static_equilibrium(CONFIG, [0.0, 0.01, 0.0], wrench)
    np.testing.assert_allclose(static_residual(CONFIG, pose, [0.0, 0.01, 0.0], wrench), 0.0, atol=1e-8)
