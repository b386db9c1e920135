"""Damping and the streamed targets: a target_pose / target_wrench re-checks the D in force where the arm
will hold, c follows the streamed equilibrium, a stiffness_command's damping field maps to the parameters."""

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.damping import check_damping_request, joint_damping
from compliant_arm_control.damping_channel import RowsRamp, command_damping_changes
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness_ramp import StiffnessRamp
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
HOME = np.array(CONFIG.geometry.home_pose, dtype=float)
HOME_LENGTHS = tuple(float(v) for v in inverse_kinematics(CONFIG.geometry, HOME))
K_ACT = np.asarray(CONFIG.limbs.spring_stiffness, dtype=float)
K_EXP1 = np.diag([175.0, 350.0, 22.6])
D_SHAPE = np.diag([10.0, 10.0, 1.0])
# D at 0.999 of its largest acceptable scale at home: 2 cm up in y its limit is 10 % lower (the limb
# directions turn), 2 cm down it is higher (docs/damping.md, section 4)
D_EDGE = 0.999 * check_damping_request(D_SHAPE, CONFIG, K_EXP1, HOME).max_scale * D_SHAPE
UP, DOWN = tuple(HOME + [0.0, 0.02, 0.0]), tuple(HOME + [0.0, -0.02, 0.0])
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _core(D=D_EDGE, **params):
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": K_EXP1.ravel().tolist(),
                                            "cartesian_damping": np.ravel(D).tolist(), **params})
    for i in range(1, 11):
        core.step(HOME_LENGTHS, (0.0, 0.0, 0.0), i * 1_000_000, i * 1e-3)
    return core


def _scaled_joint_damping(D, pose):
    return joint_damping(force_transmission_matrix(CONFIG.geometry, pose), D) / K_ACT[:, None]


def test_the_limit_moves_with_the_pose_as_this_test_assumes():
    assert not check_damping_request(D_EDGE, CONFIG, K_EXP1, UP).ok
    assert check_damping_request(D_EDGE, CONFIG, K_EXP1, DOWN).ok


def test_target_pose_where_the_damping_in_force_is_not_achievable_is_refused_with_the_scale():
    core = _core()
    result = core.request_target_pose("arm_base", UP[:2] + (0.0,), IDENTITY, 1)
    assert not result.successful
    assert "cartesian_damping" in result.reason and "scale D by at most" in result.reason
    assert core.streams["target_pose"].refused == 1 and "scale D" in core.streams["target_pose"].last_refusal
    assert core.stream_status()["target_pose"] == pytest.approx(list(HOME))  # the last good target stays
    np.testing.assert_allclose(core._damping._ramp.target, _scaled_joint_damping(D_EDGE, HOME), rtol=1e-12, atol=1e-15)


def test_without_damping_the_same_target_pose_is_accepted():
    assert _core(D=np.zeros((3, 3))).request_target_pose("arm_base", UP[:2] + (0.0,), IDENTITY, 1).successful


def test_an_accepted_target_pose_moves_the_joint_damping_to_the_new_equilibrium_ramped():
    core = _core()
    assert core.request_target_pose("arm_base", DOWN[:2] + (0.0,), IDENTITY, 1).successful
    np.testing.assert_allclose(core._damping._ramp.target, _scaled_joint_damping(D_EDGE, DOWN), rtol=1e-12, atol=1e-15)
    assert not core._damping._ramp.done(core._t)  # ramped over stiffness_ramp_time, like K
    np.testing.assert_array_equal(core.snapshot(0.0).target_damping, D_EDGE.ravel())  # D itself is unchanged


def test_a_stiffness_update_after_a_streamed_pose_checks_the_damping_there():
    core = _core()
    assert core.request_target_pose("arm_base", DOWN[:2] + (0.0,), IDENTITY, 1).successful
    K = 0.9 * K_EXP1
    assert core.request_update({"cartesian_stiffness": K.ravel().tolist()}, 0.02).successful
    np.testing.assert_allclose(core._damping._ramp.target, _scaled_joint_damping(D_EDGE, DOWN), rtol=1e-12, atol=1e-15)


def test_force_mode_target_wrench_rechecks_the_damping_beside_the_preload():
    # -100 N in y: K alone still fits the stroke, the damping force beside it does not
    wrench = ((0.0, -100.0, 0.0), (0.0, 0.0, 0.0))
    assert _core(D=np.zeros((3, 3)), mode="force").request_target_wrench("arm_base", *wrench, 1).successful
    core = _core(D=0.5 * D_EDGE, mode="force")
    result = core.request_target_wrench("arm_base", *wrench, 1)
    assert not result.successful
    assert "damping force" in result.reason and "stroke" in result.reason and "scale D by at most" in result.reason
    assert core.stream_status()["target_wrench"] == [0.0, 0.0, 0.0]


def test_snapshot_reports_the_damping_in_force():
    np.testing.assert_array_equal(_core().snapshot(0.0).target_damping, D_EDGE.ravel())
    assert _core(D=np.zeros((3, 3))).snapshot(0.0).target_damping == [0.0] * 9


@pytest.mark.parametrize("values, ratio, current, expected", [
    ([], [-1.0] * 3, [0.0] * 9, {}),  # empty: keep the D in force
    ([], [0.2] * 3, [0.0] * 9, {}),
    ([1.0] * 9, [-1.0] * 3, [1.0] * 9, {}),  # already in force
    (list(D_SHAPE.ravel()), [-1.0] * 3, [0.0] * 9, {"cartesian_damping": list(D_SHAPE.ravel())}),
    ([0.0] * 9, [0.2] * 3, [0.0] * 9, {"damping_ratio": [-1.0] * 3, "cartesian_damping": [0.0] * 9}),
])
def test_command_damping_changes(values, ratio, current, expected):
    changes, reason = command_damping_changes(values, {"damping_ratio": ratio, "cartesian_damping": current})
    assert (changes, reason) == (expected, "")


@pytest.mark.parametrize("count", [1, 3, 8, 10, 81])
def test_command_damping_of_the_wrong_size_is_refused_with_the_count(count):
    changes, reason = command_damping_changes([1.0] * count, {"damping_ratio": [-1.0] * 3,
                                                              "cartesian_damping": [0.0] * 9})
    assert changes == {} and f"{count} values" in reason and "give 9" in reason


def test_the_damping_ramp_gives_the_stiffness_ramps_values_in_plain_floats():
    rng = np.random.default_rng(3)
    ours, theirs = RowsRamp(), StiffnessRamp(np.zeros((3, 3)))
    for now, duration in ((0.0, 0.5), (0.2, 0.5), (0.25, 0.0), (0.3, 1.0), (2.0, 0.1)):
        target = rng.normal(size=(3, 3))
        ours.retarget(target, now, duration)
        theirs.retarget(target, now, duration)
        for t in np.linspace(now - 0.1, now + 1.2 * duration + 0.01, 23):
            np.testing.assert_allclose(ours.at(t), theirs.rows(t), rtol=1e-12, atol=1e-15)
            assert ours.done(t) == (theirs.fraction(t) >= 1.0)
    assert ours.at(99.0) is ours.at(100.0)  # once over, no allocation per cycle
