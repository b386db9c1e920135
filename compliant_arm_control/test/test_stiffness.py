"""Stiffness mapping (eq 34), control laws (eq 25, eq 47), the paper's nominal table and Table 1."""

import math
import re

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import forward_kinematics, inverse_kinematics
from compliant_arm_control.stiffness import (
    actuator_setpoints,
    cartesian_stiffness,
    check_stiffness_request,
    external_wrench,
    joint_stiffness,
    limb_forces,
    limb_forces_for_wrench,
    passive_stiffness,
    single_limb_setpoint,
)
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
SQUARE = CONFIG.geometry
KACT = CONFIG.limbs.spring_stiffness
D = CONFIG.limbs.free_length
B_HOME = force_transmission_matrix(SQUARE, SQUARE.home_pose)


def table1(kxx, kxy, kxt, kyy, kyt, ktt):
    """Table 1 entries in the paper's units (N/cm, N, N cm/rad) -> SI (N/m, N/rad, N m/rad)."""
    return np.array([[kxx * 100, kxy * 100, kxt], [kxy * 100, kyy * 100, kyt], [kxt, kyt, ktt / 100]])


TABLE1 = [
    table1(1.75, 0.0, 0.0, 3.50, 0.0, 2260),
    table1(5.25, 1.75, 22.2, 17.51, 111, 11300),
    table1(5.25, -1.75, -22.2, 17.51, 111, 11300),
]


def random_spd(rng):
    m = rng.normal(size=(3, 3)) * [100.0, 100.0, 10.0]
    return m @ m.T + np.diag([50.0, 50.0, 5.0])


def test_passive_stiffness_reproduces_paper_nominal_table():
    K = passive_stiffness(B_HOME, KACT)
    # paper sec 3.3 table: 8.756 N/cm, 43.78 N/cm, -8.756 N/cm, 28240 N cm/rad
    assert K[0, 0] == pytest.approx(875.5, abs=0.05)
    assert K[1, 1] == pytest.approx(4377.5, abs=0.05)
    assert K[0, 1] == pytest.approx(-875.5, abs=0.05)
    assert K[2, 2] == pytest.approx(282.42, abs=0.005)
    # the coupling terms the paper misprints (-222.4 and 1112 N/rad): see passive_stiffness docstring
    assert K[0, 2] == pytest.approx(222.4, abs=0.05)
    assert K[1, 2] == pytest.approx(-222.4, abs=0.05)
    np.testing.assert_allclose(K, K.T)
    paper = table1(8.756, -8.756, -222.4, 43.78, 1112, 28240)
    assert np.linalg.eigvalsh(paper)[0] < 0 < np.linalg.eigvalsh(K)[0]


def test_passive_joint_stiffness_is_the_springs():
    np.testing.assert_allclose(joint_stiffness(B_HOME, passive_stiffness(B_HOME, KACT)), np.diag(KACT), atol=1e-9)


def test_round_trips_k_and_K_at_random_poses():
    rng = np.random.default_rng(11)
    for _ in range(20):
        pose = SQUARE.home_pose + rng.uniform(-1, 1, 3) * [0.05, 0.05, 0.2]
        B = force_transmission_matrix(SQUARE, pose)
        K = random_spd(rng)
        np.testing.assert_allclose(cartesian_stiffness(B, joint_stiffness(B, K)), K, rtol=1e-10, atol=1e-9)
        k = random_spd(rng)
        np.testing.assert_allclose(joint_stiffness(B, cartesian_stiffness(B, k)), k, rtol=1e-10, atol=1e-9)


def test_eq47_gives_the_commanded_joint_law():
    rng = np.random.default_rng(12)
    l_home = inverse_kinematics(SQUARE, SQUARE.home_pose)
    k = joint_stiffness(B_HOME, TABLE1[1])
    f_des = np.array([3.0, -2.0, 1.0])
    for _ in range(10):
        lengths = l_home + rng.normal(scale=0.01, size=3)
        r = actuator_setpoints(k, lengths, KACT, D, f_des, l_home)
        F = limb_forces(lengths, r, KACT, D)
        np.testing.assert_allclose(F - f_des, -k @ (lengths - l_home), atol=1e-9)  # eq 46


def test_eq25_is_eq47_for_one_limb():
    length, k_des, l_o, f_des = 0.53, 600.0, 0.51, 4.0
    r = single_limb_setpoint(length, k_des, 1751.0, 0.508, f_des, l_o)
    assert limb_forces([length], [r], [1751.0], [0.508])[0] == pytest.approx(-k_des * (length - l_o) + f_des)  # eq 24
    vec = actuator_setpoints(np.diag([k_des, 1.0, 1.0]), [length, 0.7, 0.5], KACT, [0.508, 0.7, 0.5], [f_des, 0, 0], [l_o, 0.7, 0.5])
    assert vec[0] == pytest.approx(r)


def test_arm_under_the_law_has_the_commanded_cartesian_stiffness():
    # finite differences of the external wrench of the whole arm: Delta W_ext = K Delta X
    l_home = inverse_kinematics(SQUARE, SQUARE.home_pose)
    for K in TABLE1:
        k = joint_stiffness(B_HOME, K)
        columns = []
        h = 1e-6
        for e in np.eye(3):
            wrenches = []
            for sign in (1, -1):
                pose = SQUARE.home_pose + sign * h * e
                lengths = inverse_kinematics(SQUARE, pose)
                F = limb_forces(lengths, actuator_setpoints(k, lengths, KACT, D, np.zeros(3), l_home), KACT, D)
                wrenches.append(external_wrench(force_transmission_matrix(SQUARE, pose), F))
            columns.append((wrenches[0] - wrenches[1]) / (2 * h))
        np.testing.assert_allclose(np.column_stack(columns), K, rtol=1e-6, atol=1e-4)


def test_external_wrench_sign():
    # limb 1 and 3 springs compressed push the end effector up; the environment pushes down
    W = external_wrench(B_HOME, [10.0, 0.0, 10.0])
    np.testing.assert_allclose(W, [0.0, -20.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(limb_forces_for_wrench(B_HOME, -W), [10.0, 0.0, 10.0], atol=1e-12)


def test_fast_law_matches_the_numpy_pipeline():
    law = StiffnessLaw(CONFIG)
    rng = np.random.default_rng(13)
    l_home = inverse_kinematics(SQUARE, SQUARE.home_pose)
    f_des = np.array([1.0, 2.0, -1.5])
    for K in [*TABLE1, random_spd(rng)]:
        lengths = l_home + rng.normal(scale=0.005, size=3)
        r, k, B, pose = law.setpoints(tuple(lengths), K.ravel().tolist(), f_des, l_home)
        expected_pose = forward_kinematics(SQUARE, lengths)
        expected_b = force_transmission_matrix(SQUARE, expected_pose)
        expected_k = joint_stiffness(expected_b, K)
        np.testing.assert_allclose(pose, expected_pose, atol=1e-12)
        np.testing.assert_allclose(B, expected_b, atol=1e-12)
        np.testing.assert_allclose(k, expected_k, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(r, actuator_setpoints(expected_k, lengths, KACT, D, f_des, l_home), atol=1e-12)
        assert all(type(v) is float for v in r)
        r2, *_ = law.setpoints(lengths, K, f_des, l_home)
        np.testing.assert_allclose(r2, r, atol=1e-15)


@pytest.mark.parametrize("index", range(3))
def test_table1_requests_are_accepted_at_home(index):
    check = check_stiffness_request(TABLE1[index], CONFIG)
    assert check.ok, check.reason
    assert check.reason == ""
    np.testing.assert_allclose(check.joint_stiffness, joint_stiffness(B_HOME, TABLE1[index]), rtol=1e-12, atol=1e-9)


def test_table1_coupled_requests_are_not_passive_in_every_direction():
    check = check_stiffness_request(TABLE1[1], CONFIG)
    assert any("not passive" in note for note in check.notes)
    strict = check_stiffness_request(TABLE1[1], CONFIG, require_passive=True)
    assert not strict.ok and "passive" in strict.reason
    assert check_stiffness_request(TABLE1[0], CONFIG, require_passive=True).ok


def test_ten_times_nominal_kyy_is_refused_with_a_reason():
    K = passive_stiffness(B_HOME, KACT)
    K[1, 1] *= 10
    check = check_stiffness_request(K, CONFIG)
    assert not check.ok
    assert "K_act = 1751 N/m" in check.reason and "Scale K by at most" in check.reason


@pytest.mark.parametrize(
    ("K", "fragment"),
    [
        (np.ones(8), "9 numbers"),
        ("stiff", "9 numbers"),
        (np.diag([100.0, float("nan"), 10.0]), "K[1][1] = nan is not finite"),
        ([[500.0, 10.0, 0.0], [20.0, 500.0, 0.0], [0.0, 0.0, 50.0]], "K[0][1]=10 differs from K[1][0]=20"),
        (np.diag([500.0, -1.0, 50.0]), "K[1][1] = -1 must be > 0"),
        ([[500.0, 600.0, 0.0], [600.0, 500.0, 0.0], [0.0, 0.0, 50.0]], "not positive definite"),
    ],
)
def test_malformed_requests_are_refused_with_the_reason(K, fragment):
    check = check_stiffness_request(K, CONFIG)
    assert not check.ok
    assert fragment in check.reason


def test_flat_row_major_request_is_accepted():
    assert check_stiffness_request(TABLE1[0].ravel().tolist(), CONFIG).ok


def test_stroke_limits_very_soft_requests():
    soft = np.diag([10.0, 10.0, 1.0])  # actuators must follow almost all of the motion
    check = check_stiffness_request(soft, CONFIG, envelope=(0.04, 0.04, 0.1))
    assert not check.ok
    assert "stroke [-0.05, 0.05] m" in check.reason and "envelope" in check.reason
    assert check_stiffness_request(soft, CONFIG, envelope=(0.01, 0.01, 0.02)).ok
    # a preload offsets the actuators: 80 N on a 1751 N/m spring uses 4.6 cm of the 5 cm stroke
    assert not check_stiffness_request(TABLE1[0], CONFIG, preload=[80.0, 0.0, 0.0]).ok


def test_singular_pose_is_refused():
    # limb 1 along the moving link (eq 21): G1, P2 and P1 collinear
    p2 = np.array([0.1, 0.45])
    direction = (p2 - SQUARE.ground_pivots[0]) / np.linalg.norm(p2 - SQUARE.ground_pivots[0])
    centre = p2 + 0.254 * direction
    pose = [centre[0], centre[1], math.atan2(direction[1], direction[0])]
    check = check_stiffness_request(TABLE1[0], CONFIG, pose)
    assert not check.ok and "singular" in check.reason


def _singular_pose():
    p2 = np.array([0.1, 0.45])  # limb 1 along the moving link (eq 21), as above
    direction = (p2 - SQUARE.ground_pivots[0]) / np.linalg.norm(p2 - SQUARE.ground_pivots[0])
    centre = p2 + 0.254 * direction
    return [centre[0], centre[1], math.atan2(direction[1], direction[0])]


@pytest.mark.parametrize(
    ("K", "pose", "options"),
    [
        (TABLE1[0], None, {}),
        (TABLE1[1], [0.27, 0.5, 0.05], {}),
        (TABLE1[2], None, {"require_passive": True}),
        (TABLE1[0], None, {"preload": [80.0, 0.0, 0.0]}),
        (np.diag([10.0, 10.0, 1.0]), None, {"envelope": (0.04, 0.04, 0.1)}),
        (np.diag([8000.0, 40000.0, 2000.0]), None, {}),
        (np.diag([500.0, -1.0, 50.0]), None, {}),
        (TABLE1[0], _singular_pose(), {}),
    ],
)
def test_plain_float_kinematics_give_the_same_verdict(K, pose, options):
    """The controller passes its ForwardKinematics (plain floats, cheaper per update): same outcome."""
    from compliant_arm_control.kinematics import ForwardKinematics

    array = check_stiffness_request(K, CONFIG, pose, **options)
    scalar = check_stiffness_request(K, CONFIG, pose, kinematics=ForwardKinematics(SQUARE), **options)
    assert (scalar.ok, scalar.notes) == (array.ok, array.notes)
    # the same sentence; a condition number at an exact singularity is rounding noise (1e17 vs 1e18)
    assert re.sub(r"\d\.\d+e\+\d+", "#", scalar.reason) == re.sub(r"\d\.\d+e\+\d+", "#", array.reason)
    if array.joint_stiffness is not None:
        np.testing.assert_allclose(scalar.joint_stiffness, array.joint_stiffness, rtol=1e-12, atol=1e-9)


def test_passive_entries_in_paper_units():
    K = passive_stiffness(B_HOME, KACT)
    assert K[0, 0] / 100 == pytest.approx(8.756, abs=0.001)
    assert K[2, 2] * 100 == pytest.approx(28240, rel=1e-3)
    assert math.isclose(K[1, 1] / 100, 43.78, abs_tol=0.01)


def test_fast_law_refuses_singular_and_impossible_lengths():
    from compliant_arm_control.kinematics import KinematicsError
    from compliant_arm_control.transmission import SingularityError

    law = StiffnessLaw(CONFIG)
    l_home = inverse_kinematics(SQUARE, SQUARE.home_pose)
    p2 = np.array([0.1, 0.45])  # eq 21 pose: limb 1 along the moving link
    direction = (p2 - SQUARE.ground_pivots[0]) / np.linalg.norm(p2 - SQUARE.ground_pivots[0])
    centre = p2 + 0.254 * direction
    singular = inverse_kinematics(SQUARE, [centre[0], centre[1], math.atan2(direction[1], direction[0])])
    with pytest.raises(SingularityError, match="det B"):
        law.setpoints(singular, TABLE1[0], np.zeros(3), l_home)
    with pytest.raises(KinematicsError, match="limbs 2 and 3 cannot meet"):
        law.setpoints([0.5, 0.2, 0.2], TABLE1[0], np.zeros(3), l_home)
