"""Identified damping: operator-mode runs at D = 0 and with D added give D_hat(D) - D_hat(0) = D.

The simulator (batch, operator environment, encoder noise) with the impedance law in the loop at
Table 1 experiment 1's K; identification.identify_stiffness fits W = W0 + K X + D X' (the `damping`
of identify --json). D_hat(0) is the damping the limbs already have: the servo-lag damping of
damping.inherent_damping, within 25 %.
"""


import numpy as np
import pytest

from compliant_arm_analysis.identification import cartesian_samples, identify_stiffness
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.damping import inherent_damping
from compliant_arm_control.impedance import ImpedanceLaw
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import joint_stiffness
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim import batch
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.sensors import SensorSettings
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
L_HOME = tuple(inverse_kinematics(CONFIG.geometry, HOME))
K_EXP1 = np.diag([175.0, 350.0, 22.6])  # Table 1 experiment 1, SI
DURATION, SETTLE = 7.0, 1.0  # s


def identified(D):
    """The symmetric fit of an operator-mode run with damping D added by the controller."""
    controller = batch.impedance_controller(ImpedanceLaw(CONFIG, D), K_EXP1, L_HOME)
    sim = Simulator(CONFIG, environment=EnvironmentSettings(mode="operator"),
                    sensors=SensorSettings(noise_length=2e-6, noise_deflection=2e-6, seed=4))
    res = batch.run(sim, DURATION, controller)
    keep = res.t > SETTLE
    cart = cartesian_samples(CONFIG.geometry, res.lengths[keep], res.forces[keep], res.velocities[keep])
    return identify_stiffness(cart.poses, cart.wrenches, cart.velocities).symmetric


@pytest.fixture(scope="module")
def undamped():
    return identified(np.zeros((3, 3)))


@pytest.mark.parametrize("diagonal", [(10.0, 10.0, 1.0), (30.0, 60.0, 2.0)])
def test_identified_damping_difference_is_the_added_damping(undamped, diagonal):
    """diag(10, 10, 1) the controller accepts at this K; diag(30, 60, 2) (the issue's) it refuses as
    not passive, but the operator's slow motion is stable with it and identifies it all the same."""
    D = np.diag(diagonal)
    fit = identified(D)
    added = fit.damping - undamped.damping
    np.testing.assert_allclose(np.diag(added), diagonal, rtol=0.05)
    off = added - np.diag(np.diag(added))
    assert np.abs(off).max() < 0.02 * max(diagonal)
    assert np.all(np.isfinite(fit.damping_stderr)) and np.all(np.diag(fit.damping_stderr) > 0.0)
    assert np.all(np.diag(fit.damping_stderr) < 0.05 * np.abs(np.diag(fit.damping)))
    np.testing.assert_allclose(np.diag(fit.stiffness), np.diag(K_EXP1), rtol=0.03)  # D does not bias K


def test_damping_without_added_d_is_the_servo_lag_damping_of_the_limbs(undamped):
    """identify's 'about 5 / 31 / 2' on the sample bags: B c0 B^T, c0 = theta (K_act - k) + b1 k / K_act."""
    B = force_transmission_matrix(CONFIG.geometry, HOME)
    c0 = inherent_damping(CONFIG.limbs, joint_stiffness(B, K_EXP1), loop_delay=0.5e-3)  # batch: ZOH only
    predicted = B @ c0 @ B.T
    np.testing.assert_allclose(np.diag(undamped.damping), np.diag(predicted), rtol=0.25)
    assert np.sign(undamped.damping[0, 1]) == np.sign(predicted[0, 1])  # the x-y coupling of limb 2
