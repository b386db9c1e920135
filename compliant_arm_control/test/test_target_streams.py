"""Streamed-target checks and rate limits, against analytic trajectories."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from compliant_arm_control.target_streams import (
    MAX_STEP_TIME,
    Coalescer,
    RateLimitedTarget,
    StreamCounters,
    StreamRefused,
    check_frame,
    planar_pose,
    planar_wrench,
    step_toward,
    stroke_reason,
)


def _quaternion_z(theta):
    return (0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0))


def test_only_arm_base_is_accepted():
    check_frame("arm_base")
    for frame in ("", "world", "/arm_base", "arm_base ", "ARM_BASE"):
        with pytest.raises(StreamRefused) as info:
            check_frame(frame)
        assert info.value.kind == "frame" and repr(frame) in str(info.value)


def test_planar_pose_reads_yaw_and_ignores_height():
    assert planar_pose((0.25, 0.5, 0.3), _quaternion_z(0.1)) == pytest.approx((0.25, 0.5, 0.1), abs=1e-15)
    # an unnormalised quaternion about z gives the same angle
    q = tuple(2.0 * v for v in _quaternion_z(-0.2))
    assert planar_pose((0.0, 0.0, 0.0), q)[2] == pytest.approx(-0.2, abs=1e-15)


@pytest.mark.parametrize("orientation, kind", [
    ((0.0, 0.0, 0.0, 0.0), "not_planar"),
    ((0.01, 0.0, 0.0, 1.0), "not_planar"),
    ((0.0, 0.002, 0.0, 1.0), "not_planar"),
    ((0.0, 0.0, math.nan, 1.0), "not_finite"),
])
def test_planar_pose_refuses_tilt_zero_and_nan(orientation, kind):
    with pytest.raises(StreamRefused) as info:
        planar_pose((0.25, 0.5, 0.0), orientation)
    assert info.value.kind == kind


def test_planar_wrench_and_non_finite():
    assert planar_wrench((1.0, -2.0, 9.0), (7.0, 8.0, 0.5)) == (1.0, -2.0, 0.5)
    with pytest.raises(StreamRefused) as info:
        planar_wrench((1.0, math.inf, 0.0), (0.0, 0.0, 0.0))
    assert info.value.kind == "not_finite"


def test_stroke_reason_eq47_at_equilibrium():
    d, k = (0.5, 0.7, 0.5), (1000.0, 1000.0, 1000.0)
    # r = l - d + f/K_act: 0.04 + 20/1000 = 0.06 > 0.05 on limb 2
    assert stroke_reason((0.5, 0.74, 0.5), d, (0.0, 0.0, 0.0), k, (-0.05, 0.05)) is None
    reason = stroke_reason((0.5, 0.74, 0.5), d, (0.0, 20.0, 0.0), k, (-0.05, 0.05))
    assert reason is not None and "limb 2" in reason and "0.06" in reason


def test_stamps_going_back_are_dropped_equal_ones_pass():
    counters = StreamCounters()
    counters.check_stamp(5)
    counters.accept(5)
    counters.check_stamp(5)
    counters.check_stamp(6)
    with pytest.raises(StreamRefused) as info:
        counters.check_stamp(4)
    assert info.value.kind == "out_of_order"
    counters.refuse(str(info.value))
    assert (counters.accepted, counters.refused) == (1, 1) and "older" in counters.last_refusal


def test_step_toward_limits_the_planar_distance_along_the_line():
    # 3-4-5 triangle: a step of 0.01 along (0.6, 0.8); theta limited separately
    assert step_toward((0.0, 0.0, 0.0), (0.3, 0.4, -1.0), 0.01, 0.02) == pytest.approx((0.006, 0.008, -0.02))
    assert step_toward((0.0, 0.0, 0.0), (0.003, 0.004, 0.001), 0.01, 0.02) == (0.003, 0.004, 0.001)


def test_rate_limited_target_follows_the_analytic_ramp():
    # 0.05 m at 0.05 m/s takes 1 s; 0.1 rad at 0.25 rad/s takes 0.4 s; stepped at 1 kHz
    target = RateLimitedTarget((0.0, 0.0, 0.0), (0.05, 0.25))
    target.retarget((0.03, 0.04, 0.1))
    target.advance(0.0)
    history = {}
    for i in range(1, 1201):
        history[i] = target.advance(i * 1e-3)
    assert history[200] == pytest.approx((0.6 * 0.01, 0.8 * 0.01, 0.05), abs=1e-12)
    assert history[500] == pytest.approx((0.015, 0.02, 0.1), abs=1e-12)
    assert history[999][0] < 0.03 and history[1000] == pytest.approx((0.03, 0.04, 0.1), abs=1e-12)
    assert not target.moving and history[1200] == (0.03, 0.04, 0.1)


def test_a_stalled_input_does_not_turn_into_a_jump():
    target = RateLimitedTarget((0.0, 0.0, 0.0), (1.0, 1.0))
    target.advance(0.0)
    target.retarget((10.0, 0.0, 0.0))
    target.advance(0.0)
    assert target.advance(5.0)[0] == pytest.approx(MAX_STEP_TIME)


def test_retarget_mid_ramp_continues_from_where_it_is():
    target = RateLimitedTarget((0.0, 0.0, 0.0), (1.0, 1.0))
    target.advance(0.0)
    target.retarget((1.0, 0.0, 0.0))
    target.advance(0.0)
    target.advance(0.05)
    target.retarget((0.0, 0.0, 0.0))  # the stream turns back: no jump, back at the same rate
    assert target.advance(0.08)[0] == pytest.approx(0.02)
    assert target.advance(0.2) == (0.0, 0.0, 0.0) and not target.moving


def test_reset_jumps_and_a_first_retarget_does_not_count_idle_time():
    target = RateLimitedTarget((0.0, 0.0, 0.0), (1.0, 1.0))
    target.advance(0.0)
    target.advance(10.0)  # idle: nothing to do
    target.retarget((1.0, 0.0, 0.0))
    assert target.advance(20.0) == (0.0, 0.0, 0.0)  # the first cycle after a message starts the clock
    assert target.advance(20.01)[0] == pytest.approx(0.01)
    target.reset((0.5, 0.5, 0.5))
    assert target.value == target.target == (0.5, 0.5, 0.5) and not target.moving


def test_coalescer_validates_nothing_in_the_callback_and_at_most_one_message_per_interval():
    c = Coalescer(["a", "b"], 0.01)
    assert c.offer("a", 1) is None and c.waiting  # stored only: the cycle takes it after its setpoint
    assert c.take(0.000) == [("a", 1)] and not c.waiting
    c.offer("b", 10)
    assert c.take(0.001) == [("b", 10)]  # topics are independent
    c.offer("a", 2)
    c.offer("a", 3)  # 2 is replaced by 3 before its turn
    assert c.take(0.009) == [] and c.waiting
    assert c.take(0.0105) == [("a", 3)] and c.superseded == {"a": 1, "b": 0}
    c.offer("a", 4)
    assert c.take(0.015) == []  # 4.5 ms after the last one
    c.offer("a", 5)
    assert c.take(0.0206) == [("a", 5)] and c.superseded["a"] == 2  # its turn: 5 runs, 4 superseded
    assert c.take(1.0) == [] and not c.waiting


def test_coalescer_at_1khz_runs_a_tenth_of_the_messages():
    c = Coalescer(["a"], 0.01)
    ran = 0
    for i in range(1000):
        now = i * 1e-3
        c.offer("a", i)
        ran += len(c.take(now + 0.5e-3))  # one take per control cycle
    assert 99 <= ran <= 101 and ran + c.superseded["a"] == 1000 - c.waiting


@given(st.lists(st.tuples(st.sampled_from(["a", "b"]), st.floats(0.0, 0.03)), max_size=30))
def test_coalescer_ready_says_whether_take_returns_anything(events):
    """The cycle asks ready(now) after every setpoint and queues a validation only if it is True."""
    c = Coalescer(["a", "b"], 0.01)
    now = 0.0
    for topic, dt in events:
        now += dt
        if topic == "a":
            c.offer(topic, now)
        ready = c.ready(now)
        assert ready == bool(c.take(now))
        assert not c.ready(now)  # what was ready is taken
