"""The simulator's written-out 1 kHz arithmetic against its numpy formulation on random states (hypothesis):
the mechanism's accelerations (M X'' = B f + W + centripetal terms) and one classical RK4 step of the
simulator, free and in contact, to 1e-12 relative."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics, moving_pivot_positions
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.mechanism import Mechanism
from compliant_arm_sim.servo import ServoBank
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
MECH = Mechanism(CONFIG)
triples = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))


def numpy_accelerations(pose, twist, r, rd, wrench) -> np.ndarray:
    """X'' from M X'' = B f + W + m1 w^2 sum_i R p_i, every term from its definition with numpy."""
    # Sugar & Kumar 2002, eq 28 (limb force) and eq 41 (B f)
    g, lp = CONFIG.geometry, CONFIG.limbs
    pose, twist = np.asarray(pose, float), np.asarray(twist, float)
    arms = moving_pivot_positions(g, pose) - pose[:2]  # R p_i
    B = force_transmission_matrix(g, pose)
    lengths = np.linalg.norm(arms + pose[:2] - g.ground_pivots, axis=1)
    f = -lp.spring_stiffness * (lengths - np.asarray(r) - lp.free_length) - lp.bearing_damping * (B.T @ twist - rd)
    jacobians = [np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx]]) for rx, ry in arms]  # dP_i / dX
    M = np.diag([CONFIG.effector_mass, CONFIG.effector_mass, CONFIG.effector_inertia])
    M = M + sum(lp.end_mass * J.T @ J for J in jacobians)
    centripetal = lp.end_mass * twist[2] ** 2 * np.array([*arms.sum(axis=0), 0.0])
    return np.linalg.solve(M, B @ f + np.asarray(wrench) + centripetal)


def _close(actual, expected, scale) -> None:
    np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-12 * scale)


@settings(max_examples=300, deadline=None)
@given(triples, triples, triples, triples, triples)
def test_accelerations_are_the_equations_of_motion(dpose, twist, r, rd, wrench):
    pose = HOME + np.multiply(dpose, [0.03, 0.03, 0.2])
    twist, r, rd = np.multiply(twist, [0.2, 0.2, 2.0]), np.multiply(r, 0.02), np.multiply(rd, 0.1)
    wrench = np.multiply(wrench, [50.0, 50.0, 5.0])
    expected = numpy_accelerations(pose, twist, r, rd, wrench)
    actual = MECH.fast_accelerations(*pose, *twist, list(r), list(rd), *wrench)
    _close(actual, expected, float(np.max(np.abs(expected))))


@settings(max_examples=300, deadline=None)
@given(triples)
def test_fast_limb_lengths_are_the_general_ones(dpose):
    pose = tuple(HOME + np.multiply(dpose, [0.1, 0.1, 1.0]))
    assert MECH.fast_limb_lengths(*pose) == MECH.limb_lengths(*pose)  # the same operations
    np.testing.assert_allclose(MECH.fast_limb_lengths(*pose), inverse_kinematics(CONFIG.geometry, pose), rtol=1e-12)


def numpy_rk4_step(sim: Simulator, servos: ServoBank, wrench_of) -> np.ndarray:
    """One classical RK4 step of (X, X') with the servo states at the stage times from `servos` (a twin
    of the simulator's), the environment's wrench at every stage."""
    h = sim.step_size
    r0, v0 = list(servos.positions), list(servos.velocities)
    r_mid, v_mid, r_end, v_end = servos.advance()
    state = np.array([*sim.pose, *sim.twist])

    def derivative(t, s, r, rd):
        return np.concatenate([s[3:], numpy_accelerations(s[:3], s[3:], r, rd, wrench_of(t, s))])

    k1 = derivative(sim.t, state, r0, v0)
    k2 = derivative(sim.t + h / 2, state + h / 2 * k1, r_mid, v_mid)
    k3 = derivative(sim.t + h / 2, state + h / 2 * k2, r_mid, v_mid)
    k4 = derivative(sim.t + h, state + h * k3, r_end, v_end)
    return state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@settings(max_examples=100, deadline=None)
@given(triples, triples, triples, triples, st.sampled_from(["free", "contact"]))
def test_one_step_is_classical_rk4_of_the_equations_of_motion(dpose, twist, setpoints, wrench, mode):
    pose = HOME + np.multiply(dpose, [0.005, 0.005, 0.02])
    settings_ = EnvironmentSettings(mode=mode, contact_wall_point=(0.254, 0.509)) if mode == "contact" \
        else EnvironmentSettings(mode="free")
    sim = Simulator(CONFIG, environment=settings_, pose=pose)
    sim._state[3:] = list(np.multiply(twist, [0.05, 0.05, 0.5]))
    sim.set_actuator_setpoints(np.multiply(setpoints, 0.01))
    sim.set_external_wrench(np.multiply(wrench, [20.0, 20.0, 2.0]))
    lp = CONFIG.limbs
    twin = ServoBank(lp.servo_mass, lp.servo_damping, lp.servo_stiffness, lp.stroke_min, lp.stroke_max,
                     lp.max_speed, sim.step_size)
    twin.positions, twin.velocities = list(sim.servos.positions), list(sim.servos.velocities)
    twin.references, twin.setpoints = list(sim.servos.references), list(sim.servos.setpoints)
    environment, external = sim.environment, np.array(sim.external_wrench)

    def wrench_of(t, s):
        return external + np.array(environment.wrench(t, *s))

    expected = numpy_rk4_step(sim, twin, wrench_of)
    sim.step()
    actual = np.array([*sim.pose, *sim.twist])
    _close(actual, expected, 1.0)
    assert sim.servos.positions == twin.positions
