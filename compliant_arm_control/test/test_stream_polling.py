"""TargetStreamInputs takes the streamed messages from readers that wake no executor, in a task queued in a
cycle's slack: every POLL_INTERVAL while a stream runs, every IDLE_POLL_INTERVAL while none does. Nothing is
queued while no take is due and nothing waits, and every message delivered is accounted for once, as
accepted, refused or superseded, however the deliveries, the cycles and the tasks interleave. Fakes for the
readers and the executor; the controller core is the real one."""
from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.ros import target_stream_inputs
from compliant_arm_control.ros.target_stream_inputs import (
    IDLE_POLL_INTERVAL,
    POLL_INTERVAL,
    STREAM_ACTIVE_FOR,
    TargetStreamInputs,
)

CONFIG = ArmConfig.default()
HOME = [float(v) for v in CONFIG.geometry.home_pose]


class _Reader:
    def __init__(self) -> None:
        self.queue = []
        self.destroyed = False

    def take_all(self):
        taken, self.queue = [(data, {}) for data in self.queue], []
        return taken

    def destroy(self) -> None:
        self.destroyed = True


class _Executor:
    def __init__(self) -> None:
        self.tasks = []

    def create_task(self, task):
        self.tasks.append(task)


class _Logger:
    def __init__(self) -> None:
        self.lines = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


class _Node:
    def __init__(self) -> None:
        self.executor = _Executor()
        self.logger = _Logger()

    def get_logger(self):
        return self.logger


class _Clock:
    """time.monotonic() of the module, moved by the test."""

    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


def _pose(frame: str, dx: float, stamp_s: int) -> bytes:
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id, msg.header.stamp.sec = frame, stamp_s
    msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = HOME[0] + dx, HOME[1], 1.0
    return serialize_message(msg)


def _inputs(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(target_stream_inputs.time, "monotonic", clock.monotonic)
    readers = {}

    def subscribe(kind, topic):
        readers[topic] = _Reader()
        return readers[topic]

    node = _Node()
    core = StiffnessControllerCore(CONFIG, {})
    return TargetStreamInputs(node, core, subscribe=subscribe), node, core, readers, clock


def _cycles_until_a_task(inputs, node, clock, dt: float = 0.001) -> float:
    """Time from now to the first cycle (every `dt`) that queues a stream task; runs that task."""
    start = clock.now
    while not inputs.handle_waiting(clock.now):
        assert not node.executor.tasks
        clock.now += dt
    assert len(node.executor.tasks) == 1
    node.executor.tasks.pop()()
    return clock.now - start


def test_takes_come_every_idle_interval_and_every_poll_interval_while_a_stream_runs(monkeypatch):
    inputs, node, core, readers, clock = _inputs(monkeypatch)
    assert _cycles_until_a_task(inputs, node, clock) == 0.0  # the first take is due at once
    for _ in range(3):  # nothing streams: a take every IDLE_POLL_INTERVAL, no task in between
        assert abs(_cycles_until_a_task(inputs, node, clock) - IDLE_POLL_INTERVAL) < 1.5e-3
    readers["target_pose"].queue.append(_pose("arm_base", 1e-3, 1))  # seen at the next take only
    assert abs(_cycles_until_a_task(inputs, node, clock) - IDLE_POLL_INTERVAL) < 1.5e-3
    assert core.streams["target_pose"].accepted == 1
    # a stream runs: takes every POLL_INTERVAL until STREAM_ACTIVE_FOR after its last message
    waited = [_cycles_until_a_task(inputs, node, clock) for _ in range(int(STREAM_ACTIVE_FOR / POLL_INTERVAL) + 3)]
    assert all(abs(w - POLL_INTERVAL) < 1.5e-3 for w in waited[:-3])
    assert abs(waited[-1] - IDLE_POLL_INTERVAL) < 1.5e-3
    inputs.destroy()
    assert all(r.destroyed for r in readers.values())


# a step of the run: a message delivered to target_pose (frame, offset, stamp), or time passing and a cycle
deliveries = st.tuples(st.just("deliver"), st.sampled_from(["arm_base", "arm_base", "world"]),
                       st.floats(-3e-3, 3e-3), st.integers(0, 5))
cycles = st.tuples(st.just("cycle"), st.floats(0.0, 0.004), st.booleans())


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(deliveries, cycles), max_size=60))
def test_every_delivered_message_is_accepted_refused_or_superseded_once(steps):
    with pytest.MonkeyPatch.context() as monkeypatch:
        _account_for_every_message(monkeypatch, steps)


def _account_for_every_message(monkeypatch, steps):
    inputs, node, core, readers, clock = _inputs(monkeypatch)
    delivered = 0
    for step in steps:
        if step[0] == "deliver":
            _, frame, dx, stamp = step
            readers["target_pose"].queue.append(_pose(frame, dx, stamp))
            delivered += 1
        else:
            _, dt, run_tasks = step
            clock.now += dt
            inputs.handle_waiting(clock.now)
            assert len(node.executor.tasks) <= 1  # one stream task in flight at most
            if run_tasks and node.executor.tasks:
                node.executor.tasks.pop()()
    for _ in range(3):  # drain: later slacks, each past both intervals
        clock.now += 1.0
        inputs.handle_waiting(clock.now)
        while node.executor.tasks:
            node.executor.tasks.pop()()
    counters = core.streams["target_pose"]
    superseded = inputs._coalescer.superseded["target_pose"]
    assert counters.accepted + counters.refused + superseded == delivered
    assert not inputs.waiting and not readers["target_pose"].queue
