"""`recorder`: record ROS 2 topics into a rosbag2-compatible MCAP bag (the stand-in for `ros2 bag record`).

    recorder [-o OUT] [TOPIC ...] [--topics TOPIC ...] [-a] [-b BYTES] [-d SECONDS]
             [--compression zstd|lz4|none] [--chunk-size BYTES] [--flush-interval SECONDS]

OUT ending in `.mcap` is one MCAP file; otherwise a rosbag2 bag directory (OUT/OUT_0.mcap, … and
metadata.yaml), default `rosbag2_<date>-<time>`. Without topics it records the suite's topics
(DEFAULT_TOPICS; relative names resolve in the node's namespace); `-a` records every topic it sees.
Subscriptions are raw (no Python decode) and polled: every TAKE_PERIOD_S the recorder takes what
each reader's queue holds (SUBSCRIPTION_DEPTH messages of headroom) instead of running a callback per
message, which at 1 kHz costs a quarter of a core per topic. Types and publisher QoS come from the
graph, which is polled so topics that appear later are picked up. log_time = when DDS received the
message; publish_time = the header stamp for stamped messages, else the sender's source timestamp;
each batch is written in receive order across topics. Chunks are flushed by size and at least
every --flush-interval seconds, so a killed recorder loses at most the last chunk; SIGINT/SIGTERM
close the bag properly. Prints the messages per topic at exit.
"""
from __future__ import annotations

import argparse
import importlib
import operator
import os
import struct
import sys
import time
from collections.abc import Iterable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from compliant_arm_control.cdr import CdrError, parse_schema, starts_with_header
from compliant_arm_control.command_line import OneLineParser, finite_number
from compliant_arm_control.ros.polled_subscription import PolledSubscription
from compliant_arm_control.ros.spin import spin_node

from . import ros2_schemas
from .bag_writer import MIN_SPLIT_SIZE, Ros2BagWriter

DEFAULT_TOPICS = (
    "limb_states", "actuator_setpoints", "ee_pose", "ee_wrench", "sim/ee_pose", "sim/external_wrench",
    "controller_status", "stiffness_estimate", "arm_markers", "/diagnostics", "/parameter_events",
)
DISCOVERY_PERIOD_S = 0.1  # as rosbag2's topic polling
TAKE_PERIOD_S = 0.02  # 20 messages per take of a 1 kHz topic
SUBSCRIPTION_DEPTH = 1000  # 1 s of a 1 kHz topic: headroom for a late take or a slow chunk compression


# Kernel file systems: nothing there can hold a bag.
VIRTUAL_FILE_SYSTEMS = (Path("/proc"), Path("/sys"))


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    """The recorder's options, validated: a usage error is one line on stderr and exit 2."""
    parser = OneLineParser(prog="recorder", description=__doc__.split("\n\n")[0])
    parser.add_argument("topics_positional", nargs="*", metavar="TOPIC", help="topics to record")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="topics to record")
    parser.add_argument("-a", "--all", action="store_true", help="record every topic discovered")
    parser.add_argument("-o", "--output", help="bag directory, or a file name ending in .mcap")
    parser.add_argument("-b", "--max-bag-size", type=finite_number(int, minimum=0), default=0, metavar="BYTES",
                        help=f"split the bag when a file reaches this size (0: no splitting; else >= {MIN_SPLIT_SIZE})")
    parser.add_argument("-d", "--max-bag-duration", type=finite_number(float, minimum=0), default=0.0,
                        metavar="SECONDS", help="split the bag when a file spans this long (0: no splitting)")
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd",
                        help="chunk compression (default zstd)")
    parser.add_argument("--chunk-size", type=finite_number(int, positive=True), default=256 * 1024, metavar="BYTES",
                        help="uncompressed chunk size (default 262144)")
    parser.add_argument("--flush-interval", type=finite_number(float, positive=True), default=1.0,
                        metavar="SECONDS", help="write the open chunk at least this often (default 1.0)")
    args = parser.parse_args(list(argv))
    args.topics = list(args.topics_positional) + list(args.topics)
    if args.all and args.topics:
        parser.error("give topics or -a/--all, not both")
    if not args.topics and not args.all:
        args.topics = list(DEFAULT_TOPICS)
    if 0 < args.max_bag_size < MIN_SPLIT_SIZE:
        parser.error(f"argument -b/--max-bag-size: {args.max_bag_size} is below the minimum split size "
                     f"{MIN_SPLIT_SIZE} bytes (0: no splitting)")
    if args.output is None:
        args.output = datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    if args.output.endswith(".mcap") and (args.max_bag_size or args.max_bag_duration):
        parser.error(f"argument -o/--output: {args.output} is one file; splitting (-b, -d) needs a bag directory "
                     "(a name without .mcap)")
    problem = output_problem(Path(args.output)) if args.output.strip() else "the path is empty"
    if problem:
        parser.error(f"argument -o/--output: {problem}")
    return args


def output_problem(path: Path) -> str | None:
    """Why a bag cannot be written at `path` (None when it can, as far as can be told before writing)."""
    resolved = path.expanduser().resolve()
    for root in VIRTUAL_FILE_SYSTEMS:
        if resolved == root or root in resolved.parents:
            return f"{path} is under {root}, a kernel file system that cannot hold a bag"
    if path.suffix == ".mcap" and path.exists():
        return f"{path} exists already; not overwriting a bag"
    if path.suffix != ".mcap" and path.exists():
        if not path.is_dir():
            return f"{path} exists and is not a directory"
        if any(path.iterdir()):
            return f"{path} is a directory that is not empty; not overwriting a bag"
    ancestor = resolved if path.suffix != ".mcap" else resolved.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"{path} is under {ancestor}, which is a file, not a directory"
    if not os.access(ancestor, os.W_OK | os.X_OK):
        return f"{ancestor} is not writable"
    return None


def message_class(type_name: str) -> Any:
    """The generated Python class of 'pkg/msg/Name'."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


_LITTLE_STAMP, _BIG_STAMP = struct.Struct("<iI"), struct.Struct(">iI")  # header.stamp after the CDR header
_BY_RECEIVE_TIME = operator.itemgetter(0)


def received_batch(subscriptions: Iterable[tuple[str, tuple[PolledSubscription, bool]]],
                   now: int) -> list[tuple[int, str, bytes, int]]:
    """(received, topic, data, sent) of every message the queues hold, in receive order (stable).
    received = when DDS received it (`now` where the rmw does not say); sent = the header stamp of a
    stamped message (cdr.header_stamp_ns, inlined: it is read once per message) when it is after
    1970 (an MCAP time is unsigned), else the source timestamp, else received."""
    batch = []
    append = batch.append
    for topic, (queue, stamped) in subscriptions:
        for data, info in queue.take_all():
            received = info.get("received_timestamp") or now  # 0 where the rmw does not tell
            sent = 0
            if stamped and len(data) >= 12:
                sec, nanosec = (_LITTLE_STAMP if data[1] == 1 else _BIG_STAMP).unpack_from(data, 4)
                sent = sec * 1_000_000_000 + nanosec
            append((received, topic, data, sent if sent > 0 else info["source_timestamp"] or received))
    batch.sort(key=_BY_RECEIVE_TIME)
    return batch


class Recorder:
    """Subscribes (raw) to the wanted topics as they appear and writes every message to the bag."""

    def __init__(self, node: Node, writer: Ros2BagWriter, topics: Sequence[str] | None, flush_interval: float):
        self.node = node
        self.writer = writer
        self.wanted = None if topics is None else {node.resolve_topic_name(t) for t in topics}
        self.flush_interval = flush_interval
        self.subscriptions: dict[str, tuple[PolledSubscription, bool]] = {}
        self.failed: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # the recorder's own work, not sim time's
        node.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=steady)
        node.create_timer(TAKE_PERIOD_S, self.take, clock=steady)
        node.create_timer(min(flush_interval / 2, 0.25), self.flush_old_chunk, clock=steady)
        self.discover()

    def discover(self) -> None:
        for name, types in self.node.get_topic_names_and_types():
            if name in self.subscriptions or name in self.failed:
                continue
            if self.wanted is not None and name not in self.wanted:
                continue
            publishers = self.node.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # only subscribers so far: wait for an offer
            self.subscribe(name, types[0], publishers)
            if len(types) > 1:
                self.node.get_logger().warning(f"{name} has several types {types}; recording {types[0]}")

    def subscribe(self, name: str, type_name: str, publishers: Sequence[Any]) -> None:
        try:
            msg_type = message_class(type_name)
            schema = ros2_schemas.message_definition(type_name)
            stamped = starts_with_header(parse_schema(type_name, schema), type_name)
        except (ImportError, AttributeError, ValueError, CdrError) as exc:
            self.failed.add(name)
            self.node.get_logger().error(f"cannot record {name} ({type_name}): {exc}")
            return
        hashes = {str(p.topic_type_hash) for p in publishers} - {"INVALID"}
        type_hash = hashes.pop() if len(hashes) == 1 else ros2_schemas.type_hash(type_name)
        qos_yaml = ros2_schemas.offered_qos_yaml(p.qos_profile for p in publishers)
        self.writer.add_topic(name, type_name, schema, qos_yaml, type_hash)
        queue = PolledSubscription(self.node, msg_type, name, self._request_qos(publishers), raw=True)
        self.subscriptions[name] = (queue, stamped)
        self.node.get_logger().info(f"recording {name} ({type_name})")

    @staticmethod
    def _request_qos(publishers: Sequence[Any]) -> QoSProfile:
        """Reliable / transient-local only when every publisher offers it (rosbag2's adaptation)."""
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
        latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)

    def take(self, final: bool = False) -> None:
        """Write what every queue holds, in receive order across topics. Under use_sim_time the
        receive time is the node's clock, as rosbag2 records it, and nothing is taken before the
        clock has started (unless final)."""
        sim_now = None
        if self.node.get_clock().ros_time_is_active:
            sim_now = self.node.get_clock().now().nanoseconds
            if sim_now == 0 and not final:
                return  # no /clock yet: leave the messages queued, as rosbag2 waits for the clock
        batch = received_batch(self.subscriptions.items(), time.time_ns())
        if sim_now:
            batch = [(sim_now, topic, data, sent) for _, topic, data, sent in batch]
        self.writer.write_batch(batch)

    def close(self) -> None:
        """Take what is still queued, then release the subscriptions."""
        self.take(final=True)
        for queue, _ in self.subscriptions.values():
            queue.destroy()
        self.subscriptions.clear()

    def flush_old_chunk(self) -> None:
        if self.writer.pending_age() >= self.flush_interval:
            self.writer.flush()


class RecorderNode(Node):
    """The `recorder` node: opens the bag, records until stopped, closes the bag when destroyed."""

    def __init__(self, args: argparse.Namespace, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        topics = None if args.all else [self._resolved(t) for t in args.topics]
        # a bag directory only once the topics are known good: a refused command line leaves no file
        self.writer = Ros2BagWriter(args.output, compression=args.compression, chunk_size=args.chunk_size,
                                    split_size_bytes=args.max_bag_size or None,
                                    split_duration_s=args.max_bag_duration or None)
        self.recorder = Recorder(self, self.writer, topics, args.flush_interval)
        print(f"recorder: recording to {self.writer.path}; topics: "
              f"{'all' if args.all else ' '.join(args.topics)}", flush=True)

    def _resolved(self, topic: str) -> str:
        try:
            return self.resolve_topic_name(topic)
        except _rclpy.RCLError as exc:
            reason = str(exc).split(": ", 1)[-1].split(", at ")[0]
            raise ValueError(f"{topic!r} is not a valid topic name: {reason}") from None

    def destroy_node(self) -> None:
        self.recorder.close()
        self.writer.close()
        _print_summary(self.writer)
        super().destroy_node()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `recorder` executable: record until SIGINT/SIGTERM (exit 0), 2 on bad usage."""
    args = parse_args(list(sys.argv[1:] if argv is None else argv))
    # only the ROS arguments to rcl: it would read a TOPIC like x:=y as a (deprecated) remap rule
    return spin_node(lambda: RecorderNode(args), ["recorder", *args.ros_args], "recorder")


def _print_summary(writer: Ros2BagWriter) -> None:
    counts = writer.message_counts
    files = ", ".join(str(p) for p in writer.file_paths)
    print(f"recorder: wrote {sum(counts.values())} messages to {files}", flush=True)
    for name in sorted(counts):
        print(f"  {name}: {counts[name]} ({writer.topics[name].type_name})", flush=True)


if __name__ == "__main__":
    sys.exit(main())
