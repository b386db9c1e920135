"""TargetStreamInputs no longer keeps a validation out of the slacks near the node's own timer: while cycles
run, that timer leaves the status report to a slack of its own (ros.slack_status, one piece of work per
slack), so a validation is queued whatever the timers' due times and periods, and a stiffness_command's
commit still takes the next slack. Fakes for the node and executor: what is pinned is the decision, not
rclpy's timing. (Until 2026-12-25 a validation waited while a timer was due within 2 ms, TIMER_CLEARANCE.)"""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.ros.target_stream_inputs import TargetStreamInputs
from compliant_arm_msgs.msg import CartesianStiffness

CONFIG = ArmConfig.default()
PASSIVE = default_parameters(CONFIG)["cartesian_stiffness"]
CLEARANCE_NS = 2_000_000  # the clearance that was (2 ms): a timer due this soon no longer puts anything off


class _Timer:
    def __init__(self, due_ns, period_ns) -> None:
        self.due, self.timer_period_ns = due_ns, period_ns

    def time_until_next_call(self):
        return self.due


class _Executor:
    def __init__(self) -> None:
        self.tasks = []

    def create_task(self, task):
        self.tasks.append(task)


class _Reader:
    def take_all(self):
        return []


class _Node:
    def __init__(self, timers) -> None:
        self.timers, self.executor = timers, _Executor()

    def get_logger(self):
        raise AssertionError("nothing here is refused")


def _inputs(timers):
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": [0.8 * v for v in PASSIVE]})
    node = _Node(timers)
    inputs = TargetStreamInputs(node, core, subscribe=lambda kind, topic: _Reader())
    msg = CartesianStiffness(stiffness=[0.7 * v for v in PASSIVE])
    msg.header.frame_id = "arm_base"
    inputs._offer("stiffness_command", serialize_message(msg))
    return inputs, node


timers = st.lists(st.tuples(st.one_of(st.none(), st.integers(-10**9, 10**9)),
                            st.integers(10**5, 10**9)), max_size=3)


@settings(max_examples=300, deadline=None)
@given(timers)
def test_a_validation_is_queued_whatever_the_nodes_timers(specs):
    inputs, node = _inputs([_Timer(due, period) for due, period in specs])
    assert inputs.handle_waiting()
    assert len(node.executor.tasks) == 1
    assert inputs.waiting  # queued, the message is still there to validate
    assert inputs.handle_waiting() and len(node.executor.tasks) == 1  # queued once: the next slack is its too


def test_a_validation_next_to_a_due_timer_runs_its_first_stage():
    inputs, node = _inputs([_Timer(CLEARANCE_NS // 2, 20_000_000)])
    assert inputs.handle_waiting()
    node.executor.tasks.pop()()  # stage 1: the verdict
    assert inputs._stage is not None


@settings(max_examples=100, deadline=None)
@given(st.integers(-10**9, CLEARANCE_NS - 1))
def test_a_commit_takes_the_next_slack(due):
    timer = _Timer(20_000_000, 20_000_000)
    inputs, node = _inputs([timer])
    assert inputs.handle_waiting()
    node.executor.tasks.pop()()  # stage 1 in this slack
    timer.due = due  # the timer is due now: the commit still takes the next slack (its verdict is fresh)
    assert inputs.handle_waiting() and len(node.executor.tasks) == 1
