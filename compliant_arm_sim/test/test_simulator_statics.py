"""Static equilibrium under an external wrench: linear K^-1 W near home, exact statics for large W."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.batch import run
from compliant_arm_sim.environment import smoothstep
from compliant_arm_sim.mechanism import static_equilibrium
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose


def settle_under(wrench, ramp=1.0, duration=12.0):
    """Ramp the external wrench in smoothly (no controller: motors still at r = 0), return the final sim."""
    sim = Simulator(CONFIG)
    wrench = np.asarray(wrench, dtype=float)

    def apply(s, k):
        s.set_external_wrench(smoothstep(k * s.step_size, ramp)[0] * wrench)

    run(sim, duration, disturbance=apply)
    return sim


def test_small_wrench_displaces_by_the_passive_compliance():
    # Sugar & Kumar 2002, eq 34 with k = diag(K_act): K = B diag(K_act) B^T, motors still
    K = passive_stiffness(force_transmission_matrix(CONFIG.geometry, HOME), CONFIG.limbs.spring_stiffness)
    wrench = np.array([0.5, 1.0, 0.02])
    sim = settle_under(wrench)
    displacement = np.array(sim.pose) - HOME
    linear = np.linalg.solve(K, wrench)
    np.testing.assert_allclose(displacement, linear, rtol=0.02, atol=2e-6)
    assert np.max(np.abs(sim.twist)) < 1e-4
    # the sensors see it too: the measured forces balance the wrench, W = -B F at rest
    B = force_transmission_matrix(CONFIG.geometry, sim.pose)
    step_force = float(CONFIG.limbs.spring_stiffness[0] * CONFIG.limbs.encoder_resolution)
    np.testing.assert_allclose(-B @ np.array(sim.reading.forces), wrench, atol=3 * step_force)


def test_large_wrench_matches_the_exact_static_solution_not_the_linear_one():
    K = passive_stiffness(force_transmission_matrix(CONFIG.geometry, HOME), CONFIG.limbs.spring_stiffness)
    wrench = np.array([15.0, -60.0, 2.0])
    sim = settle_under(wrench, ramp=1.5, duration=14.0)
    exact = static_equilibrium(CONFIG, [0.0, 0.0, 0.0], wrench)
    np.testing.assert_allclose(sim.pose, exact, atol=2e-6)
    linear = HOME + np.linalg.solve(K, wrench)
    assert np.max(np.abs(exact - linear)[:2]) > 50 * 2e-6  # the nonlinearity is well above the tolerance
    assert math.isfinite(sim.energy().total)


def test_actuator_offsets_move_the_equilibrium_as_the_static_solve_says():
    sim = Simulator(CONFIG)
    target = np.array([0.01, -0.005, 0.004])
    run(sim, 12.0, lambda lengths, velocities, forces, t: smoothstep(t, 1.0)[0] * target)
    exact = static_equilibrium(CONFIG, [0.01, -0.005, 0.004], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(sim.pose, exact, atol=2e-6)
    assert sim.actuator_positions == pytest.approx((0.01, -0.005, 0.004), abs=1e-9)
