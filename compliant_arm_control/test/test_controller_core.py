"""Controller core: the control law against the kinematics, ramps, bumpless start, validation, safety."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import (
    GAP_PERIODS,
    PERIOD_GROWTH,
    StiffnessControllerCore,
    StiffnessRamp,
    default_parameters,
)
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.ros.update_log import UpdateLog
from compliant_arm_control.stiffness import limb_forces
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
K_ACT = CONFIG.limbs.spring_stiffness
D = CONFIG.limbs.free_length

# Table 1 desired matrices (Sugar & Kumar 2002) in SI: N/cm x100, N (= N/rad) as is, N cm/rad / 100.
TABLE1 = [
    np.diag([175.0, 350.0, 22.6]),
    np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]]),
    np.array([[525.0, -175.0, -22.2], [-175.0, 1751.0, 111.0], [-22.2, 111.0, 113.0]]),
]


def _ns(t: float) -> int:
    """The stamp [ns] of a limb state sampled at t [s]: the core times ramps and blends by stamps."""
    return round(t * 1e9)


def lengths_at(pose):
    return [float(v) for v in inverse_kinematics(CONFIG.geometry, pose)]


def settled_core(K=None, **params):
    """A core past its start-up blend, fed at home with zero force (actuators at r = 0)."""
    if K is not None:
        params["cartesian_stiffness"] = np.ravel(K).tolist()
    params.setdefault("stiffness_ramp_time", 0.0)
    core = StiffnessControllerCore(CONFIG, params)
    core.step(lengths_at(HOME), [0.0, 0.0, 0.0], 0, 0.0)
    return core


def steady_wrench(core, pose, t, stamp):
    """External wrench at rest when the actuators sit at the controller's setpoints at `pose` (eq 23, 41)."""
    l = lengths_at(pose)
    out = core.step(l, [0.0, 0.0, 0.0], stamp, t)
    F = limb_forces(l, out.setpoints, K_ACT, D)
    return -force_transmission_matrix(CONFIG.geometry, pose) @ F


def test_default_stiffness_is_the_motors_still_stiffness_of_the_paper():
    K = np.reshape(default_parameters(CONFIG)["cartesian_stiffness"], (3, 3))
    # Sugar & Kumar 2002, sec 3.3 nominal table: Kxx 8.756 N/cm, Kyy 43.78 N/cm, Kxy -8.756, Ktt 28240 N cm/rad
    assert K[0, 0] == pytest.approx(875.6, rel=1e-3)
    assert K[1, 1] == pytest.approx(4378.0, rel=1e-3)
    assert K[0, 1] == pytest.approx(-875.6, rel=1e-3)
    assert K[2, 2] == pytest.approx(282.4, rel=1e-3)


def test_motors_still_stiffness_gives_zero_setpoints_at_home():
    core = settled_core()
    out = core.step(lengths_at(HOME), [0.0, 0.0, 0.0], _ns(1.0), 1.0)
    assert out.setpoints == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("K", TABLE1, ids=["table1_exp1", "table1_exp2", "table1_exp3"])
def test_closed_loop_static_stiffness_matches_the_request(K):
    """Central differences of the steady external wrench over small displacements reproduce K (eq 34, eq 47)."""
    core = settled_core(K)
    h = np.array([1e-4, 1e-4, 1e-4])
    measured = np.zeros((3, 3))
    t = 1.0
    for j in range(3):
        step = np.zeros(3)
        step[j] = h[j]
        # advance time generously so the speed limit never binds
        w_plus = steady_wrench(core, HOME + step, t, int(t * 1e9))
        w_minus = steady_wrench(core, HOME - step, t + 1.0, int((t + 1.0) * 1e9))
        t += 2.0
        measured[:, j] = (w_plus - w_minus) / (2 * h[j])
    np.testing.assert_allclose(measured, K, rtol=2e-3, atol=2e-3 * np.max(np.abs(K)))


def test_force_mode_holds_the_preload_wrench_at_home():
    w = np.array([2.0, -5.0, 0.3])
    core = settled_core(mode="force", preload_wrench=w.tolist())
    out = core.step(lengths_at(HOME), [0.0, 0.0, 0.0], _ns(1.0), 1.0)
    F = limb_forces(lengths_at(HOME), out.setpoints, K_ACT, D)
    np.testing.assert_allclose(force_transmission_matrix(CONFIG.geometry, HOME) @ F, w, atol=1e-9)


def test_single_limb_mode_gives_each_limb_its_own_spring_law():
    k = [400.0, 900.0, 1751.0]
    core = settled_core(mode="single_limb", joint_stiffness=k)
    l0 = np.array(lengths_at(HOME))
    l = l0 + np.array([0.003, -0.002, 0.001])
    out = core.step(l.tolist(), [0.0, 0.0, 0.0], _ns(1.0), 1.0)
    F = limb_forces(l, out.setpoints, K_ACT, D)
    # Sugar & Kumar 2002, eq 24 with f_des = 0: F = -K_des (l - l_o)
    np.testing.assert_allclose(F, -np.array(k) * (l - l0), rtol=1e-9, atol=1e-9)


def test_passive_mode_keeps_the_motors_at_zero():
    core = settled_core(mode="passive")
    out = core.step(lengths_at(HOME + [0.004, 0.0, 0.01]), [0.0, 0.0, 0.0], _ns(1.0), 1.0)
    assert out.setpoints == [0.0, 0.0, 0.0]


def test_first_setpoint_is_the_present_actuator_position_then_ramps_into_the_law():
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": TABLE1[0].ravel().tolist(),
                                            "stiffness_ramp_time": 0.5})
    r_present = np.array([0.010, -0.004, 0.002])
    l = np.array(lengths_at(HOME + [0.003, 0.002, 0.01]))
    F = limb_forces(l, r_present, K_ACT, D)
    first = core.step(l.tolist(), F.tolist(), _ns(10.0), 10.0)
    np.testing.assert_allclose(first.setpoints, r_present, atol=1e-12)
    law = settled_core(TABLE1[0]).step(l.tolist(), F.tolist(), _ns(1.0), 1.0).setpoints
    previous, t = np.array(first.setpoints), 10.0
    for n in range(1, 700):
        t = 10.0 + n * 1e-3
        out = core.step(l.tolist(), F.tolist(), _ns(t), t)
        step = np.abs(np.array(out.setpoints) - previous)
        assert np.all(step <= CONFIG.limbs.max_speed * 1e-3 + 1e-12)
        previous = np.array(out.setpoints)
    np.testing.assert_allclose(previous, law, atol=1e-12)


def test_ramp_interpolates_linearly_from_applied_to_target():
    A, B = np.eye(3), 3.0 * np.eye(3)
    ramp = StiffnessRamp(A)
    ramp.retarget(B, now=1.0, duration=2.0)
    np.testing.assert_allclose(ramp.value(1.0), A)
    np.testing.assert_allclose(ramp.value(2.0), 2.0 * np.eye(3))
    np.testing.assert_allclose(ramp.value(3.5), B)
    # retargeting mid-ramp starts from what is applied then, so K never jumps
    ramp.retarget(A, now=1.5, duration=1.0)
    ramp2 = StiffnessRamp(A)
    ramp2.retarget(B, now=1.0, duration=2.0)
    np.testing.assert_allclose(ramp.value(1.5), ramp2.value(1.5))


def test_ramp_rows_for_the_loop_equal_its_matrix_value():
    ramp = StiffnessRamp(TABLE1[0])
    ramp.retarget(TABLE1[1], now=1.0, duration=0.5)
    ramp.retarget(TABLE1[2], now=1.2, duration=0.5)  # mid-ramp: starts from the K applied at 1.2
    for now in np.linspace(0.9, 1.8, 19):
        np.testing.assert_allclose(np.array(ramp.rows(now)), ramp.value(now), rtol=1e-15, atol=1e-12)


def test_stiffness_update_is_ramped_in_without_a_setpoint_jump():
    core = settled_core(stiffness_ramp_time=1.0)
    pose = HOME + [0.004, -0.003, 0.02]
    l = lengths_at(pose)
    before = core.step(l, [0.0] * 3, _ns(1.0), 1.0).setpoints
    assert core.request_update({"cartesian_stiffness": TABLE1[0].ravel().tolist()}, now=1.0).successful
    at_update = core.step(l, [0.0] * 3, _ns(1.0), 1.0).setpoints
    np.testing.assert_allclose(at_update, before, atol=1e-12)
    for n in range(1, 501):  # half the ramp of limb states, 1 ms apart
        core.step(l, [0.0] * 3, _ns(1.0 + n * 1e-3), 1.0 + n * 1e-3)
    half = core.snapshot(1.5)
    np.testing.assert_allclose(
        half.applied_stiffness,
        0.5 * (np.array(default_parameters(CONFIG)["cartesian_stiffness"]) + TABLE1[0].ravel()),
    )
    assert half.target_stiffness == pytest.approx(TABLE1[0].ravel().tolist())


VALID = TABLE1[1].ravel().tolist()


@pytest.mark.parametrize(
    "value, words",
    [
        (VALID[:8], "exactly 9"),
        ([math.nan] + VALID[1:], "finite"),
        ([525.0, 175.0, 22.2, 0.0, 1751.0, 111.0, 22.2, 111.0, 113.0], "symmetric"),
        ([525.0, 0.0, 0.0, 0.0, -1751.0, 0.0, 0.0, 0.0, 113.0], "must be > 0"),
        ([525.0, 600.0, 0.0, 600.0, 525.0, 0.0, 0.0, 0.0, 113.0], "positive definite"),
        (np.diag([1e5, 1e5, 1e3]).ravel().tolist(), "K_act"),
        ("stiff", "list"),
    ],
    ids=["8_values", "nan", "asymmetric", "negative_diagonal", "indefinite", "too_stiff", "not_numbers"],
)
def test_invalid_stiffness_is_refused_with_a_reason_and_changes_nothing(value, words):
    core = settled_core(TABLE1[0])
    l = lengths_at(HOME + [0.002, 0.001, 0.005])
    before = core.step(l, [0.0] * 3, _ns(1.0), 1.0).setpoints
    result = core.request_update({"cartesian_stiffness": value}, now=1.0)
    assert not result.successful
    assert words in result.reason
    assert core.snapshot(2.0).target_stiffness == pytest.approx(TABLE1[0].ravel().tolist())
    assert core.step(l, [0.0] * 3, _ns(2.0), 2.0).setpoints == pytest.approx(before, abs=1e-15)


def test_stiffness_needing_more_than_the_stroke_is_refused():
    core = settled_core(stiffness_envelope=[0.03, 0.03, 0.1])
    result = core.request_update({"cartesian_stiffness": np.diag([20.0, 40.0, 2.0]).ravel().tolist()}, 1.0)
    assert not result.successful and "stroke" in result.reason
    assert core.request_update({"stiffness_envelope": [0.01, 0.01, 0.05],
                                "cartesian_stiffness": np.diag([20.0, 40.0, 2.0]).ravel().tolist()}, 1.0).successful


def test_an_update_is_applied_all_or_nothing():
    core = settled_core(TABLE1[0])
    result = core.request_update({"cartesian_stiffness": VALID, "mode": "stiffest"}, now=1.0)
    assert not result.successful and "mode" in result.reason
    assert core.snapshot(1.0).target_stiffness == pytest.approx(TABLE1[0].ravel().tolist())
    assert core.snapshot(1.0).mode == "cartesian_stiffness"


def test_missing_parameters_take_their_defaults_and_unknown_ones_are_refused():
    core = StiffnessControllerCore(CONFIG, {})
    assert core.params == default_parameters(CONFIG)
    assert "not a parameter" in core.request_update({"stifness": VALID}, 0.0).reason
    with pytest.raises(ValueError, match="symmetric"):
        StiffnessControllerCore(CONFIG, {"cartesian_stiffness": [1.0, 2.0, 0, 0, 1.0, 0, 0, 0, 1.0]})


def test_joint_stiffness_above_the_spring_is_refused():
    core = settled_core()
    result = core.request_update({"joint_stiffness": [100.0, 2000.0, 100.0]}, 0.0)
    assert not result.successful and "joint_stiffness[1]" in result.reason


def test_near_singular_pose_refuses_only_stiffer_updates():
    # cond(B) at home is about 4.7; a limit of 2 makes home count as near-singular
    core = settled_core(TABLE1[1], max_condition_number=2.0)
    stiffer = (TABLE1[1] * 1.2).ravel().tolist()
    softer = (TABLE1[1] * 0.8).ravel().tolist()
    refused = core.request_update({"cartesian_stiffness": stiffer}, 1.0)
    assert not refused.successful and "singular" in refused.reason
    assert core.request_update({"cartesian_stiffness": softer}, 1.0).successful
    core.step(lengths_at(HOME), [0.0] * 3, 1, 1.0)
    assert "near-singular" in core.snapshot(1.0).fault


def test_out_of_order_and_unassemblable_inputs_are_dropped_and_counted():
    core = settled_core()
    assert core.step(lengths_at(HOME), [0.0] * 3, 100, 1.0) is not None
    assert core.step(lengths_at(HOME), [0.0] * 3, 50, 1.001) is None
    assert core.step([0.1, 2.0, 0.1], [0.0] * 3, 200, 1.002) is None
    snap = core.snapshot(1.01)
    assert snap.drops["out_of_order"] == 1 and snap.drops["no_assembly"] == 1
    assert snap.dropped_inputs == 2 and snap.cycles == 2


def test_stale_input_holds_the_last_setpoint_and_restarts_bumplessly():
    core = settled_core(TABLE1[0], input_timeout=0.1, stiffness_ramp_time=0.2)
    l = lengths_at(HOME + [0.003, 0.0, 0.0])
    last = core.step(l, [0.0] * 3, 1, 1.0).setpoints
    assert not core.check_input(1.05)
    assert core.check_input(1.2)
    assert core.holding and core.hold_setpoints() == last
    snap = core.snapshot(1.2)
    assert snap.mode == "hold" and snap.input_stale and snap.level == 2 and "stale" in snap.fault
    # input resumes: first setpoint is the measured actuator position, even with an older stamp
    r_now = np.array([0.002, 0.001, -0.001])
    F = limb_forces(l, r_now, K_ACT, D)
    out = core.step(l, F.tolist(), 0, 1.3)
    np.testing.assert_allclose(out.setpoints, r_now, atol=1e-12)
    assert not core.holding and core.snapshot(1.3).mode == "cartesian_stiffness"


def test_a_stall_resumes_from_the_held_setpoint_when_the_actuators_are_still_there():
    core = settled_core(TABLE1[0], input_timeout=0.1, stiffness_ramp_time=0.2)
    l = lengths_at(HOME + [0.003, 0.0, 0.0])
    held = np.array(core.step(l, [0.0] * 3, 1, 1.0).setpoints)
    assert core.check_input(1.2) and core.hold_setpoints() == held.tolist()
    # the servos lag the held setpoint by 0.23 mm (their tracking error when the stall began)
    r_now = held + [2.3e-4, -1.0e-4, 0.5e-4]
    out = core.step(l, limb_forces(l, r_now, K_ACT, D).tolist(), 2, 1.3)
    np.testing.assert_allclose(out.setpoints, held, atol=1e-12)  # the servos' command does not step
    # ... and one a millimetre and more away (a restarted driver) starts from the measured position
    assert core.check_input(1.5)
    r_far = held + [1.5e-3, 0.0, 0.0]
    out = core.step(l, limb_forces(l, r_far, K_ACT, D).tolist(), 3, 1.6)
    np.testing.assert_allclose(out.setpoints, r_far, atol=1e-12)


def test_mode_change_blends_from_the_last_setpoint():
    core = settled_core(TABLE1[0], stiffness_ramp_time=0.5)
    l = lengths_at(HOME + [0.004, 0.002, 0.01])
    last = core.step(l, [0.0] * 3, _ns(1.0), 1.0).setpoints
    assert core.request_update({"mode": "passive"}, 1.0).successful
    np.testing.assert_allclose(core.step(l, [0.0] * 3, _ns(1.0), 1.0).setpoints, last, atol=1e-15)
    # blended linearly over the 0.5 s of limb states that follow (passive: r = 0)
    out = [core.step(l, [0.0] * 3, _ns(1.0 + n * 1e-3), 1.0 + n * 1e-3).setpoints for n in range(1, 501)]
    np.testing.assert_allclose(out[249], 0.5 * np.array(last), atol=1e-12)
    np.testing.assert_allclose(out[-1], [0.0] * 3, atol=1e-15)


def test_setpoints_are_clamped_to_the_stroke_and_flagged():
    # input_timeout 1 s: the sample 5 s after the first may move the actuators 0.25 m (speed limit x 1 s)
    core = settled_core(mode="passive", stiffness_ramp_time=0.0, input_timeout=1.0)
    core.request_update({"mode": "single_limb", "joint_stiffness": [1.0, 1.0, 1.0]}, 1.0)
    # a limb with almost no stiffness follows the length: 8 cm out needs r beyond the 5 cm stroke
    l = np.array(lengths_at(HOME))
    l[0] += 0.08
    out = core.step(l.tolist(), [0.0] * 3, _ns(5.0), 5.0)
    assert out.setpoints[0] == CONFIG.limbs.stroke_max
    assert out.stroke_saturated == [True, False, False]
    assert core.snapshot(5.0).stroke_saturated == [True, False, False]


class RecordingLogger:
    """Stands in for the rclpy logger UpdateLog writes to."""

    def __init__(self):
        self.lines = []

    def info(self, msg):
        self.lines.append(("info", msg))

    def warning(self, msg):
        self.lines.append(("warning", msg))


def test_update_log_writes_the_first_accepted_update_at_once_and_sums_the_rest_per_period():
    logger = RecordingLogger()
    log = UpdateLog(logger, period=1.0)
    log.accepted(["cartesian_stiffness"], 10.0)
    assert logger.lines == [("info", "accepted 1 parameter update(s) of ['cartesian_stiffness']")]
    for t in (10.1, 10.5, 10.99):
        log.accepted(["mode"] if t == 10.5 else ["cartesian_stiffness"], t)
    log.flush(10.999)
    assert len(logger.lines) == 1  # nothing more within the period
    log.flush(11.0)  # one period after the last line
    assert logger.lines[1:] == [("info", "accepted 3 parameter update(s) of ['cartesian_stiffness', 'mode']")]
    log.flush(20.0)
    assert len(logger.lines) == 2  # nothing pending, nothing written


def test_update_log_writes_at_once_after_a_quiet_period():
    logger = RecordingLogger()
    log = UpdateLog(logger, period=1.0)
    log.accepted(["cartesian_stiffness"], 0.0)
    log.flush(3.0)  # nothing pending: must not count as a line written
    log.accepted(["mode"], 3.5)  # names already written are not repeated
    assert [m for _, m in logger.lines] == [
        "accepted 1 parameter update(s) of ['cartesian_stiffness']",
        "accepted 1 parameter update(s) of ['mode']",
    ]


def test_update_log_keeps_the_caveat_of_an_accepted_update_within_its_rate_limit():
    logger = RecordingLogger()
    log = UpdateLog(logger, period=1.0)
    log.accepted(["cartesian_stiffness"], 0.0, "not passive in every direction")
    assert logger.lines[1] == ("warning", "accepted with a caveat: not passive in every direction")
    for t in (0.2, 0.4, 0.6):  # a flood of such updates: no line each
        log.accepted(["cartesian_stiffness"], t, "eigenvalue 1.16 > 1")
    assert len(logger.lines) == 2
    log.flush(1.6)
    assert logger.lines[2:] == [("info", "accepted 3 parameter update(s) of ['cartesian_stiffness']"),
                                ("warning", "accepted with a caveat: eigenvalue 1.16 > 1")]


def test_update_log_reports_refusals_as_warnings_with_the_last_reason():
    logger = RecordingLogger()
    log = UpdateLog(logger, period=0.5)
    log.accepted(["mode"], 0.0)
    log.accepted(["cartesian_stiffness"], 0.1)
    log.refused(["cartesian_stiffness"], "not symmetric", 0.2)
    log.refused(["mode", "cartesian_stiffness"], "stroke exceeded", 0.3)
    assert len(logger.lines) == 1
    log.accepted(["mode"], 0.6)
    assert logger.lines[1:] == [
        ("info", "accepted 2 parameter update(s) of ['cartesian_stiffness', 'mode']"),
        ("warning", "refused 2 parameter update(s); last ['cartesian_stiffness', 'mode']: stroke exceeded"),
    ]
    log.accepted(["mode"], 1.2)  # refusals already reported are not repeated
    assert logger.lines[3:] == [("info", "accepted 1 parameter update(s) of ['mode']")]


def test_accepted_update_that_gives_up_passivity_somewhere_says_so():
    # Table 1 experiment 2 at home: k = B^-1 K B^-T has diagonal (1094, 1050, 1270) N/m, each within
    # K_act = 1751 N/m, but its largest eigenvalue is 2024 N/m (1.16 K_act): accepted, with the caveat.
    core = settled_core()
    plain = core.request_update({"cartesian_stiffness": TABLE1[0].ravel().tolist()}, now=1.0)
    assert plain.successful and plain.reason == ""
    noted = core.request_update({"cartesian_stiffness": TABLE1[1].ravel().tolist()}, now=2.0)
    assert noted.successful
    assert "largest eigenvalue of K_act^-1/2 k K_act^-1/2 is 1.16 > 1" in noted.reason


def test_pose_wrench_from_a_limb_state_checks_it_as_the_controller_does():
    from compliant_arm_control.pose_wrench import PoseWrenchEstimator
    from compliant_arm_control.safety import InvalidLimbState

    config = ArmConfig.default()
    estimator = PoseWrenchEstimator(config)
    lengths = [float(v) for v in inverse_kinematics(config.geometry, config.geometry.home_pose)]
    forces = [1.0, -2.0, 0.5]
    pose, wrench = estimator.from_limb_state(["limb_3", "limb_1", "limb_2"], [lengths[2], lengths[0], lengths[1]],
                                             [forces[2], forces[0], forces[1]])
    assert (pose, wrench) == estimator.estimate(lengths, forces)  # reordered by name
    for names, lens, kind in ((["limb_1", "limb_2"], lengths[:2], "names"),
                              (["limb_1", "limb_2", "limb_3"], [lengths[0], float("nan"), lengths[2]], "not_finite"),
                              (["limb_1", "limb_2", "limb_3"], [10.0, 10.0, 10.0], "implausible")):
        with pytest.raises(InvalidLimbState) as err:
            estimator.from_limb_state(names, lens, forces[:len(lens)])
        assert err.value.kind == kind


def _run_with_wall_clock(wall_of, count=800, stamp_of=lambda n: 5.0 + n * 1e-3):
    """Feed 1 kHz limb states (stamps 1 ms apart) under Table 1 exp 2, arriving at wall_of(n); at
    sample 100 K changes (0.5 s ramp) and at 300 the mode (blend). Returns the setpoints."""
    core = StiffnessControllerCore(CONFIG, {"stiffness_ramp_time": 0.5})
    r_present = np.array([0.006, -0.004, 0.003])  # a restart away from the law: the start-up blend has work
    l = np.array(lengths_at(HOME + [0.003, 0.002, 0.01]))
    F = limb_forces(l, r_present, K_ACT, D)
    out = []
    for n in range(count):
        if n == 100:
            assert core.request_update({"cartesian_stiffness": TABLE1[1].ravel().tolist()}, wall_of(n)).successful
        if n == 300:
            assert core.request_update({"mode": "single_limb"}, wall_of(n)).successful
        out.append(core.step(l.tolist(), F.tolist(), _ns(stamp_of(n)), wall_of(n)).setpoints)
    return np.array(out)


@pytest.mark.parametrize("stall_at", [20, 150, 320], ids=["restart_blend", "stiffness_ramp", "mode_blend"])
def test_a_controller_stalled_10_ms_resumes_without_a_step(stall_at):
    """The limb states keep their 1 ms stamps while the controller stalls 10 ms and then works off its
    queue (0.1 ms each): ramps, blends and speed clamp follow the samples, so the setpoints are those of
    a controller that never stalled, bit for bit, and no sample moves more than max_speed x 1 ms."""
    def steady(n):
        return 5.0 + n * 1e-3

    def stalled(n):
        if n < stall_at:
            return steady(n)
        behind = max(0.0, 0.010 - 0.0009 * (n - stall_at))  # 10 ms late, catching up 0.9 ms a sample
        return steady(n) + behind

    expected, got = _run_with_wall_clock(steady), _run_with_wall_clock(stalled)
    assert repr(got.tolist()) == repr(expected.tolist())
    steps = np.abs(np.diff(got, axis=0)).max()
    assert steps <= CONFIG.limbs.max_speed * 1e-3 + 1e-15
    assert np.abs(got[stall_at + 20] - got[stall_at - 1]).max() > 1e-6  # something was being blended


@pytest.mark.parametrize("gap_at", [20, 150, 320], ids=["restart_blend", "stiffness_ramp", "mode_blend"])
def test_a_gap_in_the_stamps_moves_the_setpoints_at_most_two_samples_worth(gap_at):
    """A source that fell 9 ms behind and skipped those samples (as limb_driver does past its catch-up
    limit): one stamp step of 10 ms. It counts as two sample periods (the period estimate may have grown
    1 % since the last step), not ten, so the blend does not jump."""
    def steady(n):
        return 5.0 + n * 1e-3

    def skipping(n):
        return steady(n) + (0.009 if n >= gap_at else 0.0)

    regular = _run_with_wall_clock(steady)
    gapped = _run_with_wall_clock(skipping, stamp_of=skipping)
    largest = np.abs(np.diff(regular, axis=0)).max()
    at_gap = np.abs(gapped[gap_at] - gapped[gap_at - 1]).max()
    bound = GAP_PERIODS * PERIOD_GROWTH * largest + 1e-12
    assert GAP_PERIODS == 2.0 and at_gap <= bound, f"{at_gap} m at the gap, {largest} m per sample otherwise"
    assert np.abs(np.diff(gapped, axis=0)).max() <= bound


def test_unstamped_input_is_timed_by_the_wall_clock():
    """A source that stamps every state alike (unstamped): the ramp and the speed clamp use the
    wall-clock time between samples instead, so the arm still moves."""
    core = StiffnessControllerCore(CONFIG, {"stiffness_ramp_time": 0.2})
    l = lengths_at(HOME + [0.003, 0.002, 0.01])
    F = limb_forces(l, [0.006, -0.004, 0.003], K_ACT, D)
    out = [core.step(l, F.tolist(), 0, 1.0 + n * 1e-3).setpoints for n in range(300)]
    law = settled_core().step(l, F.tolist(), _ns(1.0), 1.0).setpoints
    np.testing.assert_allclose(out[-1], law, atol=1e-12)
