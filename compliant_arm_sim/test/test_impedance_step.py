"""A step in the external wrench at Table 1 experiment 1's K with added damping zeta = 0, 0.3, 0.7.

The simulator (batch mode, quantised encoders, the impedance law in the loop at 1 kHz) against the
linearised model of mechanism + limbs + servos + velocity filter + half-period hold, written here as an
18-state linear system: the overshoot ratios agree within 10 % (or within two encoder counts of the
final displacement where the model predicts none).
"""

import math

import numpy as np
import pytest
from scipy.linalg import expm

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.damping import damping_from_ratio, effective_mass
from compliant_arm_control.impedance import ImpedanceLaw
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import joint_stiffness
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim import batch
from compliant_arm_sim.mechanism import Mechanism
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
LIMBS = CONFIG.limbs
HOME = CONFIG.geometry.home_pose
L_HOME = tuple(inverse_kinematics(CONFIG.geometry, HOME))
B = force_transmission_matrix(CONFIG.geometry, HOME)
K_EXP1 = np.diag([175.0, 350.0, 22.6])  # Table 1 experiment 1 desired, SI
WRENCH = np.array([1.0, 0.0, 0.0])  # N, N, N m: about 5.7 mm along x
STEP_AT = 100  # samples (0.1 s at rest first)
DURATION = 4.0
T = 1e-3


def linear_model(D):
    """State matrix and input vector of the arm linearised about home (states X, X', r, r', v_f, Pade)."""
    M = Mechanism(CONFIG).mass_matrix(0.0)
    kact = LIMBS.spring_stiffness
    k, c = joint_stiffness(B, K_EXP1), joint_stiffness(B, D)
    wc, tau = 2 * math.pi * 50.0, T / 2  # filter cut-off; the zero-order hold's half period
    eye, Mi = np.eye(3), np.linalg.inv(M)
    X, V, R, RD, VF, PD = (slice(3 * i, 3 * i + 3) for i in range(6))
    A, E = np.zeros((18, 18)), np.zeros(18)
    # M X'' = B f + W, f = -K_act (B^T X - r) - b1 (B^T X' - r') (eq 28, eq 41; l - d = B^T X at home)
    A[X, V] = eye
    A[V, X] = -Mi @ B @ np.diag(kact) @ B.T
    A[V, R] = Mi @ B @ np.diag(kact)
    A[V, V] = -LIMBS.bearing_damping * Mi @ B @ B.T
    A[V, RD] = LIMBS.bearing_damping * Mi @ B
    E[V] = Mi @ WRENCH
    # r_des = (I - K_act^-1 k) B^T X - K_act^-1 c v_f (eq 47 with the damping term)
    gx, gv = (eye - k / kact[:, None]) @ B.T, -c / kact[:, None]
    # reference y = Pade(r_des) = -r_des + 2 w, w' = (2 / tau) (r_des - w)
    A[PD, X], A[PD, VF], A[PD, PD] = 2 / tau * gx, 2 / tau * gv, -2 / tau * eye
    # servo m2 r'' + b2 r' + K2 (r - y) = 0 (the servo transfer function of sec 3.1.1)
    w2 = LIMBS.servo_stiffness / LIMBS.servo_mass
    A[R, RD] = eye
    A[RD, R], A[RD, RD] = -w2 * eye, -LIMBS.servo_damping / LIMBS.servo_mass * eye
    A[RD, X], A[RD, VF], A[RD, PD] = -w2 * gx, -w2 * gv, 2 * w2 * eye
    # velocity filter v_f' = wc (B^T X' - v_f)
    A[VF, V], A[VF, VF] = wc * B.T, -wc * eye
    return A, E


def model_step(D, samples):
    """x(t) - x_home of the linear model after the wrench step, at the sample times (exact ZOH)."""
    A, E = linear_model(D)
    assert np.linalg.eigvals(A).real.max() < 0.0
    n = len(E)
    step = expm(np.block([[A, E[:, None]], [np.zeros((1, n + 1))]]) * T)
    state, out = np.zeros(n + 1), np.empty(samples)
    state[-1] = 1.0
    for i in range(samples):
        out[i] = state[0]
        state = step @ state
    return out


def simulated_step(D):
    controller = batch.impedance_controller(ImpedanceLaw(CONFIG, D), K_EXP1, L_HOME)

    def disturbance(sim, k):
        if k == STEP_AT:
            sim.set_external_wrench(WRENCH)

    result = batch.run(Simulator(CONFIG), DURATION, controller, disturbance)
    return result.pose[STEP_AT:, 0] - HOME[0]


def overshoot_ratio(x):
    """(peak - final) / final, final = the mean of the last 0.5 s (the same for simulation and model)."""
    final = x[-500:].mean()
    return (x.max() - final) / final, final


@pytest.mark.parametrize("zeta", [0.0, 0.3, 0.7])
def test_step_overshoot_matches_the_linearised_mechanism_and_servo(zeta):
    D = damping_from_ratio([zeta] * 3, K_EXP1, effective_mass(CONFIG))
    simulated = simulated_step(D)
    model = model_step(D, len(simulated))
    sim_ratio, sim_final = overshoot_ratio(simulated)
    model_ratio, model_final = overshoot_ratio(model)
    assert sim_final == pytest.approx(1.0 / K_EXP1[0, 0], rel=0.02)  # K holds: 1 N / 175 N/m
    assert model_final == pytest.approx(1.0 / K_EXP1[0, 0], rel=0.02)  # zeta = 0 still rings at 4 s
    counts = 2 * LIMBS.encoder_resolution / sim_final
    assert abs(sim_ratio - model_ratio) <= max(0.1 * model_ratio, counts), (sim_ratio, model_ratio)
    expected = {0.0: (0.6, 0.75), 0.3: (0.15, 0.25), 0.7: (0.0, 0.01)}[zeta]
    # the arm already damps (bearings, servo lag): zeta = 0 overshoots 69 %, not 100 %; 0.7 not at all
    assert expected[0] <= model_ratio <= expected[1]
