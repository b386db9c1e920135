"""The suite's topology without its work: bare rclpy nodes that move the same messages at the same rates.

    python benchmarks/bare_topology.py ROLE [ROLE ...]      (roles: driver controller wrench estimator recorder)
Several roles in one process share one EventsExecutor, as arm_container's nodes do. No maths, no
decoding: what is left is the floor that rclpy and Fast DDS cost for this topology
(bench_suite_cpu.py measures the suite against it in the same run):
- driver: a 1 ms timer, paced like limb_driver (its Pacer: catch-up of 5 steps, then skip), publishes a
  pre-serialized limb_states and takes actuator_setpoints from its queue each tick; its publication
  lateness goes to /diagnostics every second as limb_driver's does (its TimingMonitor);
- controller: a callback per limb_states (raw), answers each with a pre-serialized actuator_setpoints;
  controller_status with its cycle count at 50 Hz;
- wrench: limb_states taken every 10 ms, a pre-serialized ee_pose and ee_wrench published per sample;
- estimator: limb_states taken every 100 ms, a stiffness_estimate published at 10 Hz;
- recorder: every topic above taken every 20 ms (nothing written).
"""
from __future__ import annotations

import sys
import time

ROLES = ("driver", "controller", "wrench", "estimator", "recorder")


def _serialized(msg) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


def _joint_state(n_fields: int) -> bytes:
    from sensor_msgs.msg import JointState

    msg = JointState(name=["limb_1", "limb_2", "limb_3"], position=[0.5] * 3)
    if n_fields == 3:
        msg.velocity, msg.effort = [0.0] * 3, [1.0] * 3
    return _serialized(msg)


def _qos(depth: int):
    from compliant_arm_control.ros.qos import limb_qos

    return limb_qos(depth)


def add_driver(node) -> None:
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from sensor_msgs.msg import JointState

    from compliant_arm_control.ros.polled_subscription import PolledSubscription
    from compliant_arm_sim.driver_core import Pacer, TimingMonitor

    period = 1e-3
    state = _joint_state(3)
    pub = node.create_publisher(JointState, "limb_states", _qos(100))
    setpoints = PolledSubscription(node, JointState, "actuator_setpoints", _qos(10), raw=True)
    pacer, timing = Pacer(period, time.monotonic()), TimingMonitor(period, 2000)
    diag = node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def tick() -> None:
        count = pacer.due(time.monotonic())
        if count:
            setpoints.take_all()
        for _ in range(count):
            pacer.done()
            pub.publish(state)
            timing.record(time.monotonic(), pacer.ideal_time(pacer.steps))

    def report() -> None:
        t = timing.summary()
        values = [KeyValue(key=k, value=f"{t[s] * 1e6:.0f}") for k, s in
                  (("lateness_p99_us", "lateness_p99"), ("lateness_max_us", "lateness_max"))]
        diag.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"{node.get_name()}: simulation", values=values)]))

    node.create_timer(period, tick)
    node.create_timer(1.0, report)


def add_controller(node) -> None:
    from sensor_msgs.msg import JointState

    from compliant_arm_msgs.msg import ControllerStatus

    answer = _joint_state(1)
    pub = node.create_publisher(JointState, "actuator_setpoints", _qos(100))
    status = node.create_publisher(ControllerStatus, "controller_status", 10)
    cycles = [0]

    def on_state(_data: bytes) -> None:
        cycles[0] += 1
        pub.publish(answer)

    node.create_subscription(JointState, "limb_states", on_state, _qos(10), raw=True)
    node.create_timer(0.02, lambda: status.publish(ControllerStatus(cycles=cycles[0])))


def add_wrench(node) -> None:
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    from compliant_arm_control.ros.polled_subscription import PolledSubscription

    pose, wrench = _serialized(PoseStamped()), _serialized(WrenchStamped())
    pose_pub = node.create_publisher(PoseStamped, "ee_pose", _qos(100))
    wrench_pub = node.create_publisher(WrenchStamped, "ee_wrench", _qos(100))
    states = PolledSubscription(node, JointState, "limb_states", _qos(1000), raw=True)

    def batch() -> None:
        for _ in states.take_all():
            pose_pub.publish(pose)
            wrench_pub.publish(wrench)

    node.create_timer(0.01, batch)


def add_estimator(node) -> None:
    from sensor_msgs.msg import JointState

    from compliant_arm_control.ros.polled_subscription import PolledSubscription
    from compliant_arm_msgs.msg import StiffnessEstimate

    estimate = _serialized(StiffnessEstimate())
    pub = node.create_publisher(StiffnessEstimate, "stiffness_estimate", 10)
    states = PolledSubscription(node, JointState, "limb_states", _qos(1000), raw=True)

    def fit() -> None:
        states.take_all()
        pub.publish(estimate)

    node.create_timer(0.1, fit)


def add_recorder(node) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from sensor_msgs.msg import JointState

    from compliant_arm_control.ros.polled_subscription import PolledSubscription
    from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

    topics = {"limb_states": JointState, "actuator_setpoints": JointState, "ee_pose": PoseStamped,
              "ee_wrench": WrenchStamped, "controller_status": ControllerStatus,
              "stiffness_estimate": StiffnessEstimate, "/diagnostics": DiagnosticArray}
    queues = [PolledSubscription(node, t, name, _qos(1000), raw=True) for name, t in topics.items()]

    def take() -> None:
        for q in queues:
            q.take_all()

    node.create_timer(0.02, take)


def main(argv: list[str]) -> int:
    unknown = [r for r in argv if r not in ROLES]
    if not argv or unknown:
        print(f"bare_topology: roles are {', '.join(ROLES)}; got {' '.join(argv) or 'none'}", file=sys.stderr)
        return 2
    from compliant_arm_control.ros import callback_trace
    from compliant_arm_control.ros.shutdown import stop_on_signals

    stop = stop_on_signals()  # as the suite's nodes: SIGINT/SIGTERM set a flag the loop reads
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor()
    adders = {"driver": add_driver, "controller": add_controller, "wrench": add_wrench,
              "estimator": add_estimator, "recorder": add_recorder}
    nodes = []
    for role in argv:
        node = rclpy.create_node(f"bare_{role}")
        adders[role](node)
        executor.add_node(node)
        nodes.append(node)
    trace = callback_trace.install(nodes)  # off unless COMPLIANT_ARM_CALLBACK_TRACE is set, as in the suite
    try:
        while rclpy.ok() and not stop.requested:  # spin_once in a loop, as the suite's nodes (ros/spin.py)
            executor.spin_once(timeout_sec=0.1)
    except rclpy.executors.ExternalShutdownException:
        pass
    finally:
        callback_trace.write(trace)
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
