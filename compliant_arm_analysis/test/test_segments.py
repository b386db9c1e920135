"""Segments of constant commanded stiffness from synthetic status and parameter-event streams."""

import numpy as np
import pytest

from compliant_arm_analysis.segments import (
    Command,
    Segment,
    commands_from_parameter_events,
    commands_from_status,
    segments_from_commands,
)

K1 = np.diag([175.0, 350.0, 22.6])
K2 = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]])
PERIOD = 0.02  # 50 Hz status


def status_stream(t_change: float, ramp: float, t_end: float = 20.0):
    """Target K1 until t_change, then K2 applied by a linear ramp of `ramp` seconds."""
    t = np.arange(0.0, t_end, PERIOD)
    target = np.where((t >= t_change)[:, None], K2.ravel(), K1.ravel())
    alpha = np.clip((t - t_change) / ramp, 0.0, 1.0)[:, None]
    applied = np.where((t >= t_change)[:, None], (1 - alpha) * K1.ravel() + alpha * K2.ravel(), K1.ravel())
    return t, target, applied


def test_status_stream_gives_one_segment_per_target_with_the_ramp_and_settle_time_dropped():
    t, target, applied = status_stream(t_change=8.0, ramp=0.5)
    cmds = commands_from_status(t, target, applied)
    assert [c.time for c in cmds] == pytest.approx([0.0, 8.0])
    assert cmds[1].ramp_done == pytest.approx(8.5)
    segs = segments_from_commands(cmds, 0.0, 20.0, settle_time=1.0, end_guard=PERIOD,
                                  commands_start_recording=True)
    assert len(segs) == 2
    assert (segs[0].t_start, segs[0].t_end) == pytest.approx((0.0, 8.0 - PERIOD))
    assert (segs[1].t_start, segs[1].t_end) == pytest.approx((9.5, 20.0))  # ramp end 8.5 + settle 1.0
    np.testing.assert_array_equal(segs[0].desired, K1)
    np.testing.assert_array_equal(segs[1].desired, K2)
    assert segs[1].command_time == pytest.approx(8.0)


def test_without_applied_stiffness_the_settle_time_counts_from_the_change():
    t, target, _ = status_stream(t_change=8.0, ramp=0.5)
    segs = segments_from_commands(commands_from_status(t, target), 0.0, 20.0, settle_time=1.5,
                                  commands_start_recording=True)
    assert segs[1].t_start == pytest.approx(9.5)


def test_a_ramp_in_progress_at_the_start_of_the_recording_is_dropped():
    t, target, applied = status_stream(t_change=-0.1, ramp=0.5)
    segs = segments_from_commands(commands_from_status(t, target, applied), 0.0, 20.0, settle_time=1.0,
                                  commands_start_recording=True)
    assert len(segs) == 1
    assert segs[0].t_start == pytest.approx(0.4 + 1.0)


def test_mode_changes_split_segments_too():
    t = np.arange(0.0, 4.0, PERIOD)
    target = np.tile(K1.ravel(), (len(t), 1))
    modes = ["cartesian_stiffness" if x < 2.0 else "passive" for x in t]
    cmds = commands_from_status(t, target, None, modes)
    assert [c.mode for c in cmds] == ["cartesian_stiffness", "passive"]
    segs = segments_from_commands(cmds, 0.0, 4.0, settle_time=0.5, commands_start_recording=True)
    assert [s.mode for s in segs] == ["cartesian_stiffness", "passive"]
    assert segs[1].t_start == pytest.approx(2.5)


def test_parameter_events_for_the_controller_only():
    events = [
        (5.0, "/stiffness_controller", "cartesian_stiffness", K2.ravel().tolist()),
        (2.0, "/other_node", "cartesian_stiffness", K1.ravel().tolist()),
        (3.0, "/arm/stiffness_controller", "max_condition", [1.0] * 9),
        (12.0, "/arm/stiffness_controller", "cartesian_stiffness", K1.ravel().tolist()),
    ]
    cmds = commands_from_parameter_events(events)
    assert [c.time for c in cmds] == [5.0, 12.0]
    segs = segments_from_commands(cmds, 0.0, 20.0, settle_time=1.0)
    # before the first event the commanded K is not known
    assert [(s.t_start, s.t_end) for s in segs] == [(0.0, 5.0), (6.0, 12.0), (13.0, 20.0)]
    assert segs[0].desired is None
    np.testing.assert_array_equal(segs[2].desired, K1)


def test_no_commands_means_one_segment_for_the_whole_bag():
    assert segments_from_commands([], 1.0, 9.0) == [Segment(1.0, 9.0, None)]


def test_changes_closer_than_the_settle_time_leave_no_segment():
    cmds = [Command(1.0, K1), Command(1.5, K2), Command(10.0, K1)]
    segs = segments_from_commands(cmds, 0.0, 20.0, settle_time=1.0)
    assert [(s.t_start, s.t_end) for s in segs] == [(0.0, 1.0), (2.5, 10.0), (11.0, 20.0)]


def test_mask_selects_half_open_interval():
    s = Segment(1.0, 2.0, None)
    assert s.mask(np.array([0.5, 1.0, 1.5, 2.0])).tolist() == [False, True, True, False]


def test_bad_inputs_say_what_is_wrong():
    with pytest.raises(ValueError, match="9 entries"):
        commands_from_parameter_events([(0.0, "/stiffness_controller", "cartesian_stiffness", [1.0, 2.0])])
    with pytest.raises(ValueError, match="settle_time must be >= 0"):
        segments_from_commands([], 0.0, 1.0, settle_time=-1.0)
    with pytest.raises(ValueError, match="9 entries per status"):
        commands_from_status(np.arange(3.0), np.zeros((3, 4)))
