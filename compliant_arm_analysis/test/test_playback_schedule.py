"""Playback scheduling (no ROS): clock, rate, pause, seek, topic selection, window, waiting."""
from __future__ import annotations

import threading
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from compliant_arm_analysis.playback_schedule import (
    MIN_SPIN_NS,
    NS,
    SPIN_MARGIN_NS,
    PlaybackClock,
    SpinMargin,
    Window,
    format_progress,
    parse_remaps,
    playback_window,
    select_topics,
    until_timestamp_ns,
    wait_until,
)

T0 = 1_797_364_749_713_764_788  # a real bag start (ns since the epoch)


def test_clock_at_rate_one_maps_bag_offsets_to_steady_offsets():
    c = PlaybackClock(T0, 1000)
    assert c.steady_time(T0) == 1000
    assert c.steady_time(T0 + 5 * NS) == 1000 + 5 * NS
    assert c.bag_time(1000 + 2 * NS) == T0 + 2 * NS


def test_clock_at_rate_five_plays_five_seconds_of_bag_per_second():
    c = PlaybackClock(T0, 0, rate=5.0)
    assert c.steady_time(T0 + 5 * NS) == NS
    assert c.bag_time(NS) == T0 + 5 * NS


def test_rate_change_keeps_the_current_bag_time_and_rescales_what_follows():
    c = PlaybackClock(T0, 0)
    c.set_rate(2.0, now=3 * NS)  # 3 s of bag played
    assert c.bag_time(3 * NS) == T0 + 3 * NS
    assert c.steady_time(T0 + 5 * NS) == 4 * NS  # 2 s of bag left at rate 2: 1 s


def test_pause_freezes_bag_time_and_resume_continues_from_there():
    c = PlaybackClock(T0, 0)
    c.pause(now=2 * NS)
    assert c.paused and c.steady_time(T0 + 3 * NS) is None
    assert c.bag_time(100 * NS) == T0 + 2 * NS
    c.resume(now=10 * NS)
    assert c.steady_time(T0 + 3 * NS) == 11 * NS


def test_start_paused_holds_at_the_start():
    c = PlaybackClock(T0, 0, paused=True)
    assert c.bag_time(5 * NS) == T0 and c.steady_time(T0) is None


def test_jump_seeks_and_keeps_the_rate():
    c = PlaybackClock(T0, 0, rate=2.0)
    c.jump(T0 + 10 * NS, now=NS)
    assert c.steady_time(T0 + 12 * NS) == 2 * NS


@pytest.mark.parametrize("rate", [0.0, -1.0, float("inf"), float("nan")])
def test_bad_rate_is_refused_and_the_old_one_kept(rate):
    c = PlaybackClock(T0, 0, rate=1.5)
    with pytest.raises(ValueError, match="positive"):
        c.set_rate(rate, now=0)
    assert c.rate == 1.5


@given(st.lists(st.tuples(st.sampled_from(["rate", "pause", "resume"]),
                          st.floats(0.01, 100.0), st.integers(0, 10 * NS)), max_size=20))
def test_bag_time_is_continuous_and_never_runs_backwards(ops):
    c = PlaybackClock(T0, 0)
    now = 0
    for op, rate, dt in ops:
        before = c.bag_time(now + dt)
        now += dt
        if op == "rate":
            c.set_rate(rate, now)
        elif op == "pause":
            c.pause(now)
        else:
            c.resume(now)
        assert c.bag_time(now) == before  # no jump at a control change
        assert c.bag_time(now + NS) >= c.bag_time(now)


def test_select_topics_as_rosbag2_storage_filter():
    topics = ["/limb_states", "/actuator_setpoints", "/diagnostics", "/sim/ee_pose", "/clock"]
    assert select_topics(topics) == topics
    assert select_topics(topics, only=["limb_states", "/diagnostics"]) == ["/limb_states", "/diagnostics"]
    assert select_topics(topics, regex="/sim/.*") == ["/sim/ee_pose"]
    assert select_topics(topics, only=["limb_states"], regex="/sim/.*") == ["/limb_states", "/sim/ee_pose"]
    assert select_topics(topics, exclude_regex="/(diagnostics|clock)") == topics[:2] + ["/sim/ee_pose"]
    assert select_topics(topics, exclude_topics=["clock"]) == topics[:4]
    assert select_topics(topics, regex="limb") == []  # the whole name must match (std::regex_match)


def test_remaps_parse_and_bad_rules_name_themselves():
    assert parse_remaps(["limb_states:=/replay/limb_states", "/a:=b"]) == {
        "/limb_states": "/replay/limb_states", "/a": "/b"}
    for bad in ["limb_states", ":=x", "x:="]:
        with pytest.raises(ValueError, match=repr(bad)):
            parse_remaps([bad])


def test_window_offset_duration_and_until_as_rosbag2():
    assert playback_window(T0) == Window(T0, None)
    assert playback_window(T0, start_offset_s=2.5) == Window(T0 + 2_500_000_000, None)
    assert playback_window(T0, 1.0, playback_duration_s=3.0) == Window(T0 + NS, T0 + 4 * NS)
    # both given: the later stop wins (configure_play_until_timestamp takes the max)
    assert playback_window(T0, 0, 3.0, T0 + 5 * NS).stop_ns == T0 + 5 * NS
    assert playback_window(T0, 0, 8.0, T0 + 5 * NS).stop_ns == T0 + 8 * NS
    empty = playback_window(T0, 0, playback_duration_s=0.0)
    assert not empty.contains(T0)
    with pytest.raises(ValueError, match="negative"):
        playback_window(T0, start_offset_s=-1.0)


def test_until_timestamp_from_sec_or_nsec():
    assert until_timestamp_ns() == -1
    assert until_timestamp_ns(until_sec=1.5) == 1_500_000_000
    assert until_timestamp_ns(until_nsec=T0) == T0


def test_wait_until_sleeps_to_the_margin_then_spins_to_the_deadline_never_before():
    fake = {"t": 0}
    reads = []

    def now():  # each read of the clock advances it 5 us
        fake["t"] += 5_000
        reads.append(fake["t"])
        return fake["t"]

    class Wake(threading.Event):
        def wait(self, timeout=None):  # a sleep advances the fake clock by exactly its length
            fake["t"] += int(timeout * NS)
            return False

    target = 3_000_000
    assert wait_until(lambda: target, Wake(), now=now)
    assert reads[-1] >= target  # never early
    assert reads[-1] - target < 5_000  # returns at the first clock read past the deadline
    spins = [r for r in reads if r > target - MIN_SPIN_NS]
    assert len(spins) >= 5  # the last 50 us were spun, not slept (the margin starts at its minimum)


def test_spin_margin_follows_the_sleep_overshoot_within_its_bounds():
    m = SpinMargin()
    assert m.value == MIN_SPIN_NS
    for _ in range(64):
        m.record(60_000)  # a quiet machine
    assert m.value == 80_000
    for _ in range(64):
        m.record(0)
    assert m.value == MIN_SPIN_NS
    for _ in range(64):
        m.record(SPIN_MARGIN_NS - 20_000)
    assert m.value == SPIN_MARGIN_NS
    for _ in range(64):
        m.record(5_000_000)  # a loaded one: a short spin cannot help, and spinning gets the thread preempted
    assert m.value == 0


def test_wait_until_is_woken_by_a_control_change():
    wake = threading.Event()
    threading.Timer(0.05, wake.set).start()
    t = time.monotonic()
    assert not wait_until(lambda: None, wake)  # paused: waits for the wake-up
    assert time.monotonic() - t < 1.0


def test_wait_until_reads_ahead_while_paused():
    wake, calls = threading.Event(), []

    def idle(left):
        calls.append(left)
        if len(calls) == 3:
            wake.set()  # resumed
        return True

    assert not wait_until(lambda: None, wake, idle=idle)
    assert len(calls) == 3


def test_wait_until_does_idle_work_before_sleeping():
    calls = []
    target = time.monotonic_ns() + 20_000_000

    def idle(left):
        calls.append(left)
        return len(calls) < 3

    assert wait_until(lambda: target, threading.Event(), idle=idle)
    assert len(calls) >= 3 and all(left > 0 for left in calls)


def test_progress_line():
    assert format_progress(12.3456, 60.0, 1.0, False) == "[RUNNING]  Bag Time    12.346 / 60.000 s  Rate 1.00"
    assert "[PAUSED ]" in format_progress(0, 1, 2.5, True)
