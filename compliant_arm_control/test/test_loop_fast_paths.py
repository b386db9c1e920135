"""The 1 kHz loop's fast paths decide and compute as the general code they stand for, on any input:
safety.LimbStateCheck as ordered_limb_state + check_implied_actuators (the same values, the same refusal
and message); kinematics.SolvedSamples (FK and B shared by the nodes of one process) as solving each
sample afresh, shared only between users of one closed-form geometry; StiffnessLaw.setpoints_from_rows
as setpoints on any form of K."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control import kinematics
from compliant_arm_control.arm_config import ArmConfig, ArmGeometry
from compliant_arm_control.kinematics import ForwardKinematics, KinematicsError, inverse_kinematics
from compliant_arm_control.pose_wrench import PoseWrenchEstimator
from compliant_arm_control.safety import (
    LIMB_NAMES,
    InvalidLimbState,
    LimbStateCheck,
    check_implied_actuators,
    ordered_limb_state,
    plausible_actuator_range,
)
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_control.transmission import SingularityError

CONFIG = ArmConfig.default()
LIMBS = CONFIG.limbs
R_RANGE = plausible_actuator_range(LIMBS.stroke_min, LIMBS.stroke_max)
HOME_LENGTHS = tuple(float(v) for v in inverse_kinematics(CONFIG.geometry, CONFIG.geometry.home_pose))

# around a plausible state, and anything at all: edges (0, NaN, inf, huge), other names and sizes
near_lengths = st.tuples(*(st.floats(h - 0.05, h + 0.05) for h in HOME_LENGTHS))
near_forces = st.tuples(*(st.floats(-300.0, 300.0) for _ in range(3)))
any_float = st.one_of(st.floats(), st.sampled_from([0.0, -0.0, 1e-300, 1e30, -1e30]))
names = st.one_of(st.just(LIMB_NAMES), st.permutations(LIMB_NAMES).map(tuple),
                  st.lists(st.sampled_from([*LIMB_NAMES, "limb_4", ""]), max_size=4).map(tuple))
values = st.one_of(near_lengths.map(list), st.lists(any_float, max_size=4))
forces = st.one_of(near_forces.map(list), st.lists(any_float, max_size=4))


def _general(names, position, effort, max_force):
    lengths, f = ordered_limb_state(names, position, effort, max_force)
    check_implied_actuators(lengths, f, LIMBS.spring_stiffness, LIMBS.free_length, R_RANGE)
    return lengths, f


def _outcome(call):
    try:
        return "ok", call()
    except InvalidLimbState as exc:
        return exc.kind, str(exc)


@settings(max_examples=1500, deadline=None)
@given(names, values, forces, st.sampled_from([math.inf, 2000.0, 150.0, math.nan]))
def test_limb_state_check_decides_as_the_general_checks(limb_names, position, effort, max_force):
    check = LimbStateCheck(LIMBS.spring_stiffness, LIMBS.free_length, R_RANGE, max_force)
    expected = _outcome(lambda: _general(limb_names, position, effort, max_force))
    got = _outcome(lambda: check(limb_names, position, effort))
    assert got == expected
    if got[0] == "ok":  # the same floats, as plain floats
        assert all(type(v) is float for part in got[1] for v in part)


def test_limb_state_check_takes_the_fast_path_and_refuses_with_the_general_message():
    check = LimbStateCheck(LIMBS.spring_stiffness, LIMBS.free_length, R_RANGE, 2000.0)
    assert check(list(LIMB_NAMES), HOME_LENGTHS, (0.0, 0.0, 0.0)) == (HOME_LENGTHS, (0.0, 0.0, 0.0))
    with pytest.raises(InvalidLimbState, match="exceed max_limb_force") as raised:
        check(LIMB_NAMES, HOME_LENGTHS, (0.0, 2500.0, 0.0))
    assert raised.value.kind == "implausible"
    with pytest.raises(InvalidLimbState, match="limb 3: length .* imply actuator position"):
        check(LIMB_NAMES, HOME_LENGTHS, (0.0, 0.0, 1900.0))


OTHER = ArmGeometry(ground_pivots=np.array([[0.0, 0.0], [0.6, 0.1], [0.3, -0.05]]),
                    moving_pivots=np.array([[0.2, 0.0], [-0.2, 0.0], [-0.2, 0.0]]),
                    home_pose=np.array([0.3, 0.5, 0.1]))
NEWTON = ArmGeometry(ground_pivots=np.array([[0.0, 0.0], [0.5, 0.0], [0.25, 0.6]]),
                     moving_pivots=np.array([[0.1, -0.05], [-0.1, -0.05], [0.0, 0.1]]),
                     home_pose=np.array([0.25, 0.3, 0.0]))
lengths = st.floats(0.01, 1.5)


@pytest.fixture
def fresh_registry(monkeypatch):
    monkeypatch.setattr(kinematics, "_SHARED", {})


def _solve(fk, l1, l2, l3):
    pose = fk.solve(l1, l2, l3)
    return pose, fk.transmission_rows(*pose)


@pytest.mark.parametrize("geometry", [CONFIG.geometry, OTHER], ids=["square", "other"])
@settings(max_examples=300, deadline=None)
@given(samples=st.lists(st.tuples(lengths, lengths, lengths), min_size=1, max_size=40), repeat=st.integers(0, 39))
def test_shared_solutions_are_the_solved_floats(geometry, samples, repeat):
    """Two users of one geometry (the controller and wrench_estimator in one process): the second's
    answers, hits or not, are exactly what solving gives, and the refusals are the same."""
    first = second = kinematics.SolvedSamples(ForwardKinematics(geometry))
    first.users = 2  # what shared_solutions gives the second user of a geometry
    fk = ForwardKinematics(geometry)
    for sample in [*samples, samples[repeat % len(samples)]]:
        try:
            expected = _solve(fk, *sample)
        except KinematicsError as exc:
            for user in (first, second):
                with pytest.raises(KinematicsError) as raised:
                    user(*sample)
                assert str(raised.value) == str(exc)
            continue
        assert first(*sample) == expected
        assert second(*sample) == expected


def test_a_second_user_finds_the_first_ones_result_and_the_oldest_are_forgotten(fresh_registry):
    law = StiffnessLaw(CONFIG)
    estimator = PoseWrenchEstimator(CONFIG)
    solved = kinematics.shared_solutions(CONFIG.geometry)
    l_moved = (HOME_LENGTHS[0] + 1e-3, HOME_LENGTHS[1], HOME_LENGTHS[2] - 2e-3)
    K = np.diag([1000.0, 2000.0, 50.0])
    _, _, B, pose = law.setpoints(l_moved, K, (0.0, 0.0, 0.0), HOME_LENGTHS)
    hit = solved(*l_moved)
    assert hit[0] is pose and hit[1] is B  # the controller's own objects: not solved again
    assert estimator.estimate(l_moved, (0.0, 0.0, 0.0))[0] is pose
    for i in range(kinematics.SHARED_SAMPLES):
        solved(HOME_LENGTHS[0] + 1e-6 * (i + 1), HOME_LENGTHS[1], HOME_LENGTHS[2])
    assert solved(*l_moved)[0] is not pose  # pushed out by the newer samples, solved again
    assert solved(*l_moved)[0] == pose


def test_solutions_are_shared_only_within_one_closed_form_geometry(fresh_registry):
    first, second = kinematics.shared_solutions(CONFIG.geometry), kinematics.shared_solutions(CONFIG.geometry)
    assert first is second and first.users == 2
    alone = kinematics.shared_solutions(OTHER)
    assert alone.users == 1
    l_home = tuple(float(v) for v in inverse_kinematics(OTHER, OTHER.home_pose))
    assert alone(*l_home) is not alone(*l_home)  # one user: nothing kept
    assert first is not alone and alone.users == 1
    newton = [kinematics.shared_solutions(NEWTON) for _ in range(2)]
    assert newton[0] is not newton[1]  # Newton's result depends on its start: never shared
    l_newton = tuple(float(v) for v in inverse_kinematics(NEWTON, NEWTON.home_pose))
    assert newton[0](*l_newton)[0] == pytest.approx(tuple(NEWTON.home_pose), abs=1e-9)


K_FORMS = st.tuples(st.floats(100.0, 5000.0), st.floats(-300.0, 300.0), st.floats(-50.0, 50.0),
                    st.floats(100.0, 5000.0), st.floats(-50.0, 50.0), st.floats(10.0, 500.0))


@settings(max_examples=300, deadline=None)
@given(near_lengths, K_FORMS, near_forces)
def test_setpoints_from_rows_is_setpoints(lens, k, f_des):
    kxx, kxy, kxt, kyy, kyt, ktt = k
    rows = ((kxx, kxy, kxt), (kxy, kyy, kyt), (kxt, kyt, ktt))
    law = StiffnessLaw(CONFIG)
    try:
        expected = law.setpoints(lens, np.array(rows), f_des, HOME_LENGTHS)
    except (KinematicsError, SingularityError) as exc:
        with pytest.raises(type(exc)):
            law.setpoints_from_rows(lens, rows, f_des, HOME_LENGTHS)
        return
    assert law.setpoints_from_rows(lens, rows, f_des, HOME_LENGTHS) == expected
    assert law.setpoints(lens, [v for row in rows for v in row], f_des, HOME_LENGTHS) == expected
