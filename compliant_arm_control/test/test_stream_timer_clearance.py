"""TargetStreamInputs keeps a validation out of the slacks the node's own timer is about to take (the status
report, ~0.6 ms in the running node): a new validation is put off while a timer of the node is due within
TIMER_CLEARANCE, never a stiffness_command's commit (its verdict is one cycle old at most), and never for a
timer so frequent that the stream would not get a turn. Fakes for the node and executor: what is pinned is
the decision, not rclpy's timing."""
from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.ros import target_stream_inputs
from compliant_arm_control.ros.target_stream_inputs import TargetStreamInputs
from compliant_arm_msgs.msg import CartesianStiffness

CONFIG = ArmConfig.default()
PASSIVE = default_parameters(CONFIG)["cartesian_stiffness"]
CLEARANCE_NS = int(target_stream_inputs.TIMER_CLEARANCE * 1e9)
MIN_PERIOD_NS = int(target_stream_inputs.TIMER_CLEARANCE_MIN_PERIOD * 1e9)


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


class _Node:
    def __init__(self, timers) -> None:
        self.timers, self.executor = timers, _Executor()

    def create_subscription(self, *args, **kwargs):
        return None

    def get_logger(self):
        raise AssertionError("nothing here is refused")


def _inputs(timers):
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": [0.8 * v for v in PASSIVE]})
    node = _Node(timers)
    inputs = TargetStreamInputs(node, core)
    msg = CartesianStiffness(stiffness=[0.7 * v for v in PASSIVE])
    msg.header.frame_id = "arm_base"
    inputs._offer("stiffness_command", serialize_message(msg))
    return inputs, node


timers = st.lists(st.tuples(st.one_of(st.none(), st.integers(-10**9, 10**9)),
                            st.integers(10**5, 10**9)), max_size=3)


@settings(max_examples=300, deadline=None)
@given(timers)
def test_a_validation_waits_only_for_a_timer_due_within_the_clearance(specs):
    inputs, node = _inputs([_Timer(due, period) for due, period in specs])
    put_off = any(due is not None and due < CLEARANCE_NS and period > MIN_PERIOD_NS for due, period in specs)
    assert inputs.handle_waiting() is not put_off
    assert len(node.executor.tasks) == (0 if put_off else 1)
    assert inputs.waiting  # put off or queued, the message is still there to validate


def test_a_put_off_validation_runs_once_the_timer_has_fired():
    timer = _Timer(CLEARANCE_NS // 2, 20_000_000)
    inputs, node = _inputs([timer])
    assert not inputs.handle_waiting() and not node.executor.tasks
    timer.due = 19_000_000  # fired: due again in 19 ms
    assert inputs.handle_waiting()
    node.executor.tasks.pop()()  # stage 1: the verdict
    assert inputs._stage is not None


@settings(max_examples=100, deadline=None)
@given(st.integers(-10**9, CLEARANCE_NS - 1))
def test_a_commit_is_never_put_off(due):
    timer = _Timer(20_000_000, 20_000_000)
    inputs, node = _inputs([timer])
    assert inputs.handle_waiting()
    node.executor.tasks.pop()()  # stage 1 in this slack
    timer.due = due  # the timer is due now: the commit still takes the next slack (its verdict is fresh)
    assert inputs.handle_waiting() and len(node.executor.tasks) == 1
