"""The recorder's CPU per message without DDS: its take-and-write path on one second of the suite's traffic.

    python benchmarks/bench_recorder_cpu.py [--seconds 10] [--passes 3]
(with the workspace environment; no ROS graph is used).

The suite's default topics at their rates (limb_states, actuator_setpoints, ee_pose, ee_wrench at 1 kHz,
sim/ee_pose 100 Hz, controller_status 50 Hz, stiffness_estimate 10 Hz, /diagnostics), serialized by
rclpy, are handed to the recorder's code in takes of 20 ms as its polled queues hand them over, and
written to a bag in a temporary directory (zstd chunks of 256 KiB, as the recorder's defaults). CPU time
per message, best of --passes, for:
- floor: the takes only (every message's bytes and info looked at, nothing written);
- mcap_library: mcap.writer.Writer.add_message per message in receive order (the general writer, what
  the recorder wrote with before mcap_writer.ChunkedMcapWriter), flushed by the same chunk size;
- per_message: Ros2BagWriter.write per message after sorting the take (the recorder's loop as it was);
- recorder: recorder_node.received_batch + Ros2BagWriter.write_batch (what the recorder does).
Prints the machine's load average beside the figures (compare within one run only).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

TAKE_S = 0.02
CHUNK = 256 * 1024
BASE_NS = 1_797_000_000_000_000_000
RATES = {"/limb_states": 1000, "/actuator_setpoints": 1000, "/ee_pose": 1000, "/ee_wrench": 1000,
         "/sim/ee_pose": 100, "/controller_status": 50, "/stiffness_estimate": 10, "/diagnostics": 3}


def suite_messages() -> dict[str, tuple[str, list[bytes], bool]]:
    """topic -> (type name, 100 serialized messages with changing numbers, stamped?)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

    def stamped(msg, k: int):
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1_797_000_000 + k // 1000, (k % 1000) * 1_000_000
        msg.header.frame_id = "arm_base"
        return msg

    def limbs(k: int, effort: bool) -> JointState:
        msg = stamped(JointState(name=["limb_1", "limb_2", "limb_3"]), k)
        msg.position = [0.508 + 1e-6 * k, 0.718 - 1e-6 * k, 0.508]
        if effort:
            msg.velocity, msg.effort = [1e-3, -1e-3, 0.0], [1.0 + 1e-3 * k, -2.0, 0.5]
        return msg

    def pose(k: int) -> PoseStamped:
        msg = stamped(PoseStamped(), k)
        msg.pose.position.x, msg.pose.position.y = 0.1 + 1e-6 * k, 0.2
        msg.pose.orientation.z, msg.pose.orientation.w = 0.01, 0.99995
        return msg

    def wrench(k: int) -> WrenchStamped:
        msg = stamped(WrenchStamped(), k)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = 1e-3 * k, -2.0, 0.05
        return msg

    def status(k: int) -> ControllerStatus:
        msg = stamped(ControllerStatus(), k)
        msg.cycles = 20 * k
        msg.target_stiffness = msg.applied_stiffness = [800.0, 0.0, 0.0, 0.0, 800.0, 0.0, 0.0, 0.0, 2.0]
        return msg

    def estimate(k: int) -> StiffnessEstimate:
        msg = stamped(StiffnessEstimate(), k)
        msg.stiffness = msg.stderr = [float("nan")] * 9
        msg.message = "too little motion in x: 1.2e-05 m rms < 0.001"
        return msg

    def diagnostics(k: int) -> DiagnosticArray:
        values = [KeyValue(key=f"key_{n}", value=f"{k * n}") for n in range(8)]
        return stamped(DiagnosticArray(status=[DiagnosticStatus(name="limb_driver: simulation", values=values)]), k)

    makers = {"/limb_states": ("sensor_msgs/msg/JointState", lambda k: limbs(k, True)),
              "/actuator_setpoints": ("sensor_msgs/msg/JointState", lambda k: limbs(k, False)),
              "/ee_pose": ("geometry_msgs/msg/PoseStamped", pose), "/ee_wrench": ("geometry_msgs/msg/WrenchStamped", wrench),
              "/sim/ee_pose": ("geometry_msgs/msg/PoseStamped", pose),
              "/controller_status": ("compliant_arm_msgs/msg/ControllerStatus", status),
              "/stiffness_estimate": ("compliant_arm_msgs/msg/StiffnessEstimate", estimate),
              "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", diagnostics)}
    return {t: (ty, [serialize_message(make(k)) for k in range(100)], True) for t, (ty, make) in makers.items()}


class ReplayQueue:
    """A PolledSubscription stand-in: take_all() hands over the next take's (bytes, message_info)."""

    def __init__(self, takes: list[list[tuple[bytes, dict]]]):
        self.takes = takes
        self.next = 0

    def take_all(self) -> list[tuple[bytes, dict]]:
        taken = self.takes[self.next]
        self.next += 1
        return taken


def takes_of(messages, seconds: float) -> dict[str, list[list[tuple[bytes, dict]]]]:
    """topic -> per take, the messages received in it, with rmw-like message_info."""
    n_takes = int(round(seconds / TAKE_S))
    out = {}
    for k, (topic, rate) in enumerate(RATES.items()):
        _, payloads, _ = messages[topic]
        takes = [[] for _ in range(n_takes)]
        for i in range(int(rate * seconds)):
            received = BASE_NS + int(i * 1e9 / rate) + 1000 * k + 20_000
            info = {"source_timestamp": received - 20_000, "received_timestamp": received}
            takes[min(int(i / rate / TAKE_S), n_takes - 1)].append((payloads[i % len(payloads)], info))
        out[topic] = takes
    return out


def run_floor(takes, messages, bag: Path) -> int:
    queues = [(t, (ReplayQueue(q), True)) for t, q in takes.items()]
    n = 0
    for _ in range(len(next(iter(takes.values())))):
        for _topic, (queue, _stamped) in queues:
            for data, info in queue.take_all():
                n += info["received_timestamp"] > 0 and len(data) > 0
    return n


def run_library(takes, messages, bag: Path) -> int:
    from mcap.writer import CompressionType, Writer

    n = 0
    with open(bag, "wb") as stream:
        writer = Writer(stream, chunk_size=CHUNK, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="bench")
        channels = {}
        for topic, (type_name, _, _) in messages.items():
            schema = writer.register_schema(type_name, "ros2msg", b"")
            channels[topic] = writer.register_channel(topic, "cdr", schema, {})
        queues = [(t, ReplayQueue(q)) for t, q in takes.items()]
        for _ in range(len(next(iter(takes.values())))):
            batch = [(info["received_timestamp"], t, data, info["source_timestamp"])
                     for t, queue in queues for data, info in queue.take_all()]
            batch.sort(key=lambda item: item[0])
            for received, topic, data, sent in batch:
                n += 1
                writer.add_message(channels[topic], received, data, sent, n)
        writer.finish()
    return n


def _bag_writer(messages, bag: Path):
    from compliant_arm_analysis.bag_writer import Ros2BagWriter

    writer = Ros2BagWriter(bag, chunk_size=CHUNK)
    for topic, (type_name, _, _) in messages.items():
        writer.add_topic(topic, type_name)
    return writer


def run_per_message(takes, messages, bag: Path) -> int:
    from compliant_arm_control.cdr import header_stamp_ns

    writer = _bag_writer(messages, bag)
    queues = [(t, ReplayQueue(q)) for t, q in takes.items()]
    n = 0
    for _ in range(len(next(iter(takes.values())))):
        batch = []
        for topic, queue in queues:
            for data, info in queue.take_all():
                received = info.get("received_timestamp")
                batch.append((received, topic, data, header_stamp_ns(data) or info["source_timestamp"] or received))
        batch.sort(key=lambda item: item[0])
        for received, topic, data, sent in batch:
            writer.write(topic, data, received, sent)
        n += len(batch)
    writer.close()
    return n


def run_recorder(takes, messages, bag: Path) -> int:
    from compliant_arm_analysis.recorder_node import received_batch

    writer = _bag_writer(messages, bag)
    queues = [(t, (ReplayQueue(q), True)) for t, q in takes.items()]
    n = 0
    for _ in range(len(next(iter(takes.values())))):
        batch = received_batch(queues, BASE_NS)
        writer.write_batch(batch)
        n += len(batch)
    writer.close()
    return n


PATHS = {"floor": run_floor, "mcap_library": run_library, "per_message": run_per_message, "recorder": run_recorder}


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of suite traffic per pass [10]")
    parser.add_argument("--passes", type=int, default=3, help="passes per path; the best counts [3]")
    parser.add_argument("--paths", nargs="+", choices=list(PATHS), default=list(PATHS))
    args = parser.parse_args(argv)
    messages = suite_messages()
    takes = takes_of(messages, args.seconds)
    total = sum(len(t) for q in takes.values() for t in q)
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; {total} messages "
          f"({total / args.seconds:.0f}/s of suite traffic) per pass, best of {args.passes}")
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        for name in args.paths:
            best = float("inf")
            for k in range(args.passes):
                bag = Path(tmp) / f"{name}_{k}"
                if name == "mcap_library":
                    bag = bag.with_suffix(".mcap")
                start = time.process_time()
                PATHS[name](takes, messages, bag)
                best = min(best, time.process_time() - start)
            us = 1e6 * best / total
            print(f"{name:<13} {us:6.2f} µs CPU per message = {us * total / args.seconds / 1e4:5.2f} % of a core "
                  f"at this traffic", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
