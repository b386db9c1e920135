"""CPU a process spends reading a 1 kHz JointState topic: rclpy's callback per message vs the suite's ways.

    python benchmarks/bench_subscription_cpu.py [--seconds S]
(inside tools/isolated.sh with the workspace environment; `make bench` does both).

A publisher process sends limb_states-like JointStates at 1 kHz (EventsExecutor timer). One reader
process at a time, each for --seconds, counts and decodes every message and reports its own CPU time:
- callback: create_subscription + a Python callback per message (rclpy's usual way; the baseline);
- callback_raw: the same with raw=True and compliant_arm_control.joint_state_cdr.JointStateDecoder
  (what stiffness_controller does);
- polled_100ms: PolledSubscription, raw, taken every 100 ms and decoded (stiffness_estimator's way;
  the recorder and wrench_estimator take every 20 / 10 ms).
"""
from __future__ import annotations

import sys

from topic_cpu import benchmark_main, reliable_qos, report_cpu, spin_for

READERS = ("callback", "callback_raw", "polled_100ms")
TOPIC = "bench_limb_states"


def run_publisher() -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pub = node.create_publisher(JointState, TOPIC, reliable_qos(100))
    msg = JointState()
    msg.name = ["limb_1", "limb_2", "limb_3"]
    count = [0]

    def tick() -> None:
        count[0] += 1
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.position = [0.508 + 1e-6 * (count[0] % 100), 0.718, 0.508]
        msg.velocity = [0.0, 0.001, 0.0]
        msg.effort = [1.0, -2.0, 0.5]
        pub.publish(msg)

    node.create_timer(0.001, tick)
    spin_for(node, None)


def run_reader(kind: str, seconds: float) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from compliant_arm_control.joint_state_cdr import JointStateDecoder
    from compliant_arm_control.ros.polled_subscription import PolledSubscription

    rclpy.init()
    node = rclpy.create_node(f"bench_{kind}")
    decode = JointStateDecoder()
    received = [0]

    def on_message(msg) -> None:
        received[0] += 1
        _ = (msg.header.stamp, msg.position, msg.effort)

    def on_raw(data: bytes) -> None:
        received[0] += 1
        decode(data)

    if kind == "callback":
        node.create_subscription(JointState, TOPIC, on_message, reliable_qos())
    elif kind == "callback_raw":
        node.create_subscription(JointState, TOPIC, on_raw, reliable_qos(), raw=True)
    else:
        queue = PolledSubscription(node, JointState, TOPIC, reliable_qos(1000), raw=True)
        node.create_timer(0.1, lambda: [on_raw(data) for data, _ in queue.take_all()])
    spin_for(node, 2.0)  # discovery and warm-up
    report_cpu(node, kind, seconds, received)


main = benchmark_main(__file__, __doc__, ("publisher", run_publisher),
                      {kind: (lambda seconds, kind=kind: run_reader(kind, seconds)) for kind in READERS},
                      "Reading a 1 kHz JointState topic ({seconds:g} s per reader, one reader at a time):", "reader")


if __name__ == "__main__":
    sys.exit(main())
