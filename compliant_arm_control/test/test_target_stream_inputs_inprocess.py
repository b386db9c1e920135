"""The controller's streamed inputs in one process with a reader of its setpoints, on one EventsExecutor
(the way arm_container runs the loop): a streamed message is validated after the cycle's setpoint has
reached its reader, never before; once validated, the parameter shows what the topic applied; and a
message whose bytes do not deserialize is refused and counted, the node running on.

In-process (the nodes built here, not the executables) because the order of events on one executor is
what is pinned; the same topics over ROS between processes: test_integration_target_streams.py.
"""
from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from compliant_arm_control.joint_state_cdr import JointStateEncoder
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.ros.qos import limb_qos
from compliant_arm_msgs.msg import CartesianStiffness
from suite_processes import SHARED_ARM_PARAMS, node_config_files

CONFIG = ArmConfig.default()
PASSIVE = default_parameters(CONFIG)["cartesian_stiffness"]
START_K = [0.8 * v for v in PASSIVE]
NEW_K = [0.7 * v for v in PASSIVE]


@pytest.fixture
def loop():
    """A StiffnessControllerNode and a probe node (limb_states out, actuator_setpoints in, the streamed
    topics out) on one EventsExecutor in this process."""
    from compliant_arm_control.stiffness_controller_node import StiffnessControllerNode

    context = rclpy.Context()
    args = ["test", "--ros-args"]
    for f in [SHARED_ARM_PARAMS, *node_config_files("stiffness_controller")]:
        args += ["--params-file", str(f)]
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    # status_rate 1 Hz: its timer, which validates streamed messages while no cycle runs, stays out of the way
    controller = StiffnessControllerNode(context=context, parameter_overrides=[
        Parameter("cartesian_stiffness", value=START_K), Parameter("status_rate", value=1.0)])
    probe = rclpy.create_node("stream_probe", context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(controller)
    executor.add_node(probe)
    yield controller, probe, executor
    probe.destroy_node()
    controller.destroy_node()
    rclpy.try_shutdown(context=context)


def _spin_until(executor, condition, timeout=5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.01)
    return condition()


def _limb_state(stamp_ns: int) -> bytes:
    home = [float(v) for v in inverse_kinematics(CONFIG.geometry, CONFIG.geometry.home_pose)]
    return JointStateEncoder(("limb_1", "limb_2", "limb_3"), lengths=(3, 3, 3))(stamp_ns, home, (0.0,) * 3, (0.0,) * 3)


def _k_in_force(controller) -> list[float]:
    return list(controller.core.params["cartesian_stiffness"])


def test_a_streamed_k_is_validated_after_the_cycles_setpoint_reached_its_reader_and_the_parameter_shows_it(loop):
    controller, probe, executor = loop
    k_seen_by_answers: list[list[float]] = []
    limbs = probe.create_publisher(JointState, "limb_states", limb_qos())
    probe.create_subscription(JointState, "actuator_setpoints", lambda _: k_seen_by_answers.append(
        _k_in_force(controller)), limb_qos(), raw=True)
    command = probe.create_publisher(CartesianStiffness, "stiffness_command", 10)
    assert _spin_until(executor, lambda: limbs.get_subscription_count() and command.get_subscription_count())

    limbs.publish(_limb_state(time.monotonic_ns()))  # a first cycle
    assert _spin_until(executor, lambda: k_seen_by_answers)
    msg = CartesianStiffness(stiffness=NEW_K)
    msg.header.frame_id = "arm_base"
    command.publish(msg)  # taken from its reader in a slack (a cycle's, or the status timer's) and validated there
    limbs.publish(_limb_state(time.monotonic_ns()))
    assert _spin_until(executor, lambda: len(k_seen_by_answers) == 2)
    assert k_seen_by_answers == [START_K, START_K]  # the answer came first: the validation waited behind it
    assert _spin_until(executor, lambda: _k_in_force(controller) == NEW_K)
    assert list(controller.get_parameter("cartesian_stiffness").value) == NEW_K
    assert controller.core.streams["stiffness_command"].accepted == 1


def test_bytes_that_do_not_deserialize_are_refused_and_counted_and_the_node_runs_on(loop):
    controller, probe, executor = loop
    command = probe.create_publisher(CartesianStiffness, "stiffness_command", 10)
    assert _spin_until(executor, lambda: command.get_subscription_count())
    command.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a sequence length far past the bytes there are
    counters = controller.core.streams["stiffness_command"]
    assert _spin_until(executor, lambda: counters.refused == 1)  # (the status timer validates: no cycle runs)
    assert counters.last_refusal.startswith("could not be deserialized")
    assert _k_in_force(controller) == START_K

    msg = CartesianStiffness(stiffness=NEW_K)
    msg.header.frame_id = "arm_base"
    command.publish(msg)
    assert _spin_until(executor, lambda: counters.accepted == 1)
    assert list(controller.get_parameter("cartesian_stiffness").value) == NEW_K


def _record_calls(core, name: str, events: list) -> None:
    method = getattr(core, name)

    def recorded(*args, **kwargs):
        events.append((name, core.cycles))
        return method(*args, **kwargs)

    setattr(core, name, recorded)


def test_a_streamed_k_is_checked_in_one_cycles_slack_and_committed_in_the_next_without_checking_twice(loop):
    """Two stages, each after a cycle's setpoint: the core's verdict, then set_parameters_atomically, whose
    callback commits that verdict (no second full check); the parameter shows the K."""
    controller, probe, executor = loop
    events: list = []
    limbs = probe.create_publisher(JointState, "limb_states", limb_qos())
    probe.create_subscription(JointState, "actuator_setpoints", lambda _: events.append(
        ("answer", controller.core.cycles)), limb_qos(), raw=True)
    command = probe.create_publisher(CartesianStiffness, "stiffness_command", 10)
    assert _spin_until(executor, lambda: limbs.get_subscription_count() and command.get_subscription_count())
    limbs.publish(_limb_state(time.monotonic_ns()))
    assert _spin_until(executor, lambda: events)
    for name in ("prevalidate", "request_update", "_check_update"):
        _record_calls(controller.core, name, events)
    msg = CartesianStiffness(stiffness=NEW_K)
    msg.header.frame_id = "arm_base"
    command.publish(msg)  # waits in its reader until a cycle's slack takes it (within IDLE_POLL_INTERVAL)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not any(name == "request_update" for name, _ in events):
        cycles = controller.core.cycles
        limbs.publish(_limb_state(time.monotonic_ns()))
        assert _spin_until(executor, lambda cycles=cycles: ("answer", cycles + 1) in events)
        _spin_until(executor, lambda: False, timeout=0.005)  # the slack's task, as 1 kHz would leave it
    checked = next(c for name, c in events if name == "prevalidate")  # the cycle after whose answer it ran
    after = events[events.index(("answer", checked)):]
    assert after == [("answer", checked), ("prevalidate", checked), ("_check_update", checked),
                     ("answer", checked + 1), ("request_update", checked + 1)]
    assert [e for e in events if e[0] != "answer"] == after[1:3] + after[4:]  # checked once, committed once
    assert _k_in_force(controller) == NEW_K
    assert list(controller.get_parameter("cartesian_stiffness").value) == NEW_K
    assert controller.core.streams["stiffness_command"].accepted == 1
