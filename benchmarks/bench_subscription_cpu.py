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

import argparse
import json
import os
import subprocess
import sys
import time

READERS = ("callback", "callback_raw", "polled_100ms")
TOPIC = "bench_limb_states"


def _qos(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _spin(node, seconds: float | None) -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    executor.add_node(node)
    end = None if seconds is None else time.monotonic() + seconds
    try:
        while rclpy.ok() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass


def run_publisher() -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pub = node.create_publisher(JointState, TOPIC, _qos(100))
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
    _spin(node, None)


def run_reader(kind: str, seconds: float) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from compliant_arm_control.joint_state_cdr import JointStateDecoder
    from compliant_arm_control.polled_subscription import PolledSubscription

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
        node.create_subscription(JointState, TOPIC, on_message, _qos())
    elif kind == "callback_raw":
        node.create_subscription(JointState, TOPIC, on_raw, _qos(), raw=True)
    else:
        queue = PolledSubscription(node, JointState, TOPIC, _qos(1000), raw=True)
        node.create_timer(0.1, lambda: [on_raw(data) for data, _ in queue.take_all()])
    _spin(node, 2.0)  # discovery and warm-up
    received[0] = 0
    cpu, wall = time.process_time(), time.monotonic()
    _spin(node, seconds)
    cpu, wall = time.process_time() - cpu, time.monotonic() - wall
    print(json.dumps({"kind": kind, "cpu_percent": 100.0 * cpu / wall, "rate_hz": received[0] / wall,
                      "cpu_us_per_message": 1e6 * cpu / max(received[0], 1)}), flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="measuring time per reader [10]")
    parser.add_argument("--role", choices=("publisher", *READERS), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == "publisher":
        run_publisher()
        return 0
    if args.role:
        run_reader(args.role, args.seconds)
        return 0
    me = [sys.executable, os.path.abspath(__file__)]
    publisher = subprocess.Popen([*me, "--role", "publisher"])
    results = []
    try:
        for kind in READERS:
            out = subprocess.run([*me, "--role", kind, "--seconds", str(args.seconds)], capture_output=True,
                                 text=True, timeout=args.seconds + 60)
            lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
            if out.returncode or not lines:
                print(f"reader {kind} failed:\n{out.stdout}\n{out.stderr}", file=sys.stderr)
                return 1
            results.append(json.loads(lines[-1]))
    finally:
        publisher.send_signal(2)
        publisher.wait(10)
    base = results[0]["cpu_percent"]
    print(f"Reading a 1 kHz JointState topic ({args.seconds:g} s per reader, one reader at a time):")
    print(f"  {'reader':14s} {'CPU % of a core':>16s} {'µs CPU / msg':>13s} {'rate Hz':>9s} {'vs callback':>12s}")
    for r in results:
        print(f"  {r['kind']:14s} {r['cpu_percent']:16.1f} {r['cpu_us_per_message']:13.0f} {r['rate_hz']:9.1f} "
              f"{r['cpu_percent'] / base:11.2f}×")
    return 0


if __name__ == "__main__":
    sys.exit(main())
