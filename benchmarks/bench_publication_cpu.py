"""CPU a process spends publishing a 1 kHz JointState topic: rclpy's message vs the suite's raw bytes.

    python benchmarks/bench_publication_cpu.py [--seconds S]
(inside tools/isolated.sh with the workspace environment; `make bench` does both).

A reader process takes the topic raw throughout. One publisher process at a time, each for --seconds,
publishes limb_states-like JointStates (3 names, position, velocity, effort) from a 1 kHz
EventsExecutor timer and reports its own CPU time:
- message: fill a JointState and publish it (rclpy converts it to C and serializes it; the baseline);
- raw_encoder: compliant_arm_control.joint_state_cdr.JointStateEncoder's bytes through the raw
  publish (what limb_driver and stiffness_controller do).
"""
from __future__ import annotations

import sys
import time

from topic_cpu import benchmark_main, reliable_qos, report_cpu, spin_for

PUBLISHERS = ("message", "raw_encoder")
TOPIC = "bench_published_states"
NAMES = ("limb_1", "limb_2", "limb_3")


def run_reader() -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_reader")
    node.create_subscription(JointState, TOPIC, lambda _data: None, reliable_qos(), raw=True)
    spin_for(node, None)


def run_publisher(kind: str, seconds: float) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from compliant_arm_control.joint_state_cdr import JointStateEncoder

    rclpy.init()
    node = rclpy.create_node(f"bench_{kind}")
    pub = node.create_publisher(JointState, TOPIC, reliable_qos(100))
    msg = JointState()
    msg.name = list(NAMES)
    encode = JointStateEncoder(NAMES, lengths=(3, 3, 3))
    clock = node.get_clock()
    sent = [0]

    def tick() -> None:
        sent[0] += 1
        position = (0.508 + 1e-6 * (sent[0] % 100), 0.718, 0.508)
        velocity, effort = (0.0, 0.001, 0.0), (1.0, -2.0, 0.5)
        if kind == "message":
            msg.header.stamp = clock.now().to_msg()
            msg.position, msg.velocity, msg.effort = list(position), list(velocity), list(effort)
            pub.publish(msg)
        else:
            pub.publish(encode(clock.now().nanoseconds, position, velocity, effort))

    node.create_timer(0.001, tick)
    deadline = time.monotonic() + 20.0
    while pub.get_subscription_count() < 1:  # discovery
        if time.monotonic() > deadline:
            raise SystemExit(f"{kind}: the reader was not matched in 20 s")
        spin_for(node, 0.1)
    spin_for(node, 1.0)  # warm-up
    report_cpu(node, kind, seconds, sent)


main = benchmark_main(__file__, __doc__, ("reader", run_reader),
                      {kind: (lambda seconds, kind=kind: run_publisher(kind, seconds)) for kind in PUBLISHERS},
                      "Publishing a 1 kHz JointState topic ({seconds:g} s per publisher, one at a time, "
                      "one reader):", "publisher")


if __name__ == "__main__":
    sys.exit(main())
