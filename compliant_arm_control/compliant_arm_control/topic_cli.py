"""`topic list|echo|hz|info`: the `ros2 topic` commands for machines without ros2cli, same output.

    topic list [-t] [-c] [-v] [--include-hidden-topics]
    topic echo TOPIC [TYPE] [--once] [--field F] [--timeout S] [--no-arr] [--no-str] [--flow-style]
               [--truncate-length N | --full-length]
    topic hz TOPIC [--window N] [--wall-time]
    topic info TOPIC [-v]

echo prints each message as YAML followed by `---` (any type the graph names and this install has
built; TYPE, e.g. sensor_msgs/msg/JointState, when the topic has no publisher yet), subscribing with
the publishers' reliability and durability as ros2cli does. hz prints once a second of message time
`average rate / min / max / std dev / window` of the last N intervals (receive times; ROS time unless
--wall-time). Ctrl-C ends with exit 0; an unknown topic, type or field is one line on stderr, exit 2.
All commands wait --spin-time seconds for discovery first.
"""
from __future__ import annotations

import importlib
import sys
import threading
from collections.abc import Sequence
from typing import Any

from .command_line import OneLineParser, UsageError
from .graph_cli import add_spin_time, is_hidden, run_command, spin_for, wait_for
from .message_yaml import (
    DEFAULT_TRUNCATE_LENGTH,
    RateMeter,
    field_of,
    format_rate,
    is_message,
    message_to_yaml,
)


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="topic", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    p = sub.add_parser("list", help="topics in the graph")
    p.add_argument("-t", "--show-types", action="store_true", help="also show each topic's type")
    p.add_argument("-c", "--count-topics", action="store_true", help="only the number of topics")
    p.add_argument("-v", "--verbose", action="store_true", help="publisher and subscriber counts")
    p.add_argument("--include-hidden-topics", action="store_true", help="hidden topics too")
    p = sub.add_parser("echo", help="print the messages of a topic")
    p.add_argument("topic_name")
    p.add_argument("message_type", nargs="?", help="e.g. sensor_msgs/msg/JointState (else from the graph)")
    p.add_argument("--once", action="store_true", help="print the first message and exit")
    p.add_argument("--field", help="print only this field, e.g. header.stamp")
    p.add_argument("--timeout", type=float, help="exit after this many seconds")
    p.add_argument("--no-arr", action="store_true", help="do not print array fields")
    p.add_argument("--no-str", action="store_true", help="do not print string fields")
    p.add_argument("--flow-style", action="store_true", help="YAML flow style")
    p.add_argument("-l", "--truncate-length", type=int, default=DEFAULT_TRUNCATE_LENGTH,
                   help=f"truncate arrays, bytes and strings to this length [{DEFAULT_TRUNCATE_LENGTH}]")
    p.add_argument("-f", "--full-length", action="store_true", help="do not truncate")
    p = sub.add_parser("hz", help="print the rate of a topic")
    p.add_argument("topic_name")
    p.add_argument("-w", "--window", type=int, default=10000, help="intervals averaged over [10000]")
    p.add_argument("--wall-time", action="store_true", help="use wall time, not ROS time")
    p = sub.add_parser("info", help="type and endpoints of a topic")
    p.add_argument("topic_name")
    p.add_argument("-v", "--verbose", action="store_true", help="every endpoint with its QoS")
    for p in sub.choices.values():
        add_spin_time(p)
    return parser


def message_class(type_name: str) -> Any:
    """The generated class of 'pkg/msg/Name' (also 'pkg/Name'); UsageError when not built here."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    try:
        pkg, kind, name = parts
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise UsageError(f"message type {type_name!r} is not available in this install") from None


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def _topic_types(node: Any, topic: str, seconds: float) -> list[str] | None:
    found: dict[str, list[str]] = {}

    def present() -> bool:
        found.update(dict(node.get_topic_names_and_types()))
        return topic in found

    return found[topic] if wait_for(node, present, seconds) else None


# ---------------------------------------------------------------------- list, info

def cmd_list(node: Any, args) -> int:
    spin_for(node, args.spin_time)
    topics = [(n, t) for n, t in sorted(node.get_topic_names_and_types())
              if args.include_hidden_topics or not is_hidden(n)]
    if args.count_topics:
        print(len(topics))
        return 0
    if args.verbose:
        for publishers in (True, False):
            print(("Published" if publishers else "Subscribed") + " topics:")
            for name, types in topics:
                n = node.count_publishers(name) if publishers else node.count_subscribers(name)
                if n:
                    what = "publisher" if publishers else "subscriber"
                    print(f" * {name} [{', '.join(types)}] {n} {what}{'s' if n > 1 else ''}")
            print()
        return 0
    for name, types in topics:
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


def cmd_info(node: Any, args) -> int:
    topic = _absolute(args.topic_name)
    spin_for(node, args.spin_time)  # all of the graph, not only the first endpoint seen
    types = dict(node.get_topic_names_and_types()).get(topic)
    if types is None:
        raise UsageError(f"Unknown topic '{topic}'")
    end = "\n\n" if args.verbose else "\n"
    print(f"Type: {types[0] if len(types) == 1 else types}", end=end)
    print(f"Publisher count: {node.count_publishers(topic)}", end=end)
    if args.verbose:
        for info in node.get_publishers_info_by_topic(topic):
            print(info, end=end)
    print(f"Subscription count: {node.count_subscribers(topic)}", end=end)
    if args.verbose:
        for info in node.get_subscriptions_info_by_topic(topic):
            print(info, end=end)
    return 0


# ---------------------------------------------------------------------- echo, hz

def subscriber_qos(node: Any, topic: str, depth: int = 10) -> Any:
    """ros2cli's choice: reliable / transient-local only when every publisher offers it."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    pubs = node.get_publishers_info_by_topic(topic)
    reliable = bool(pubs) and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
    latched = bool(pubs) and all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _resolve_type(node: Any, topic: str, given: str | None, seconds: float) -> Any:
    if given:
        return message_class(given)
    types = _topic_types(node, topic, seconds)
    if types is None:
        raise UsageError(f"Unknown topic '{topic}' (not in the graph after {seconds:g} s; "
                         f"give its type: topic echo {topic} pkg/msg/Type)")
    return message_class(types[0])


def _spin_until(node: Any, done: threading.Event, timeout: float | None) -> None:
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    if timeout is not None:
        node.create_timer(timeout, done.set)
    try:
        while not done.is_set():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def cmd_echo(node: Any, args) -> int:
    topic = _absolute(args.topic_name)
    msg_type = _resolve_type(node, topic, args.message_type, args.spin_time)
    if args.field:
        _check_field(msg_type, args.field)
    truncate = None if args.full_length else args.truncate_length
    done = threading.Event()

    def on_message(msg) -> None:
        value = field_of(msg, args.field) if args.field else msg
        if is_message(value):
            text = message_to_yaml(value, truncate, args.no_arr, args.no_str, args.flow_style)
            sys.stdout.write(text + "---\n")
        else:
            sys.stdout.write(f"{value}\n---\n")
        sys.stdout.flush()
        if args.once:
            done.set()

    node.create_subscription(msg_type, topic, on_message, subscriber_qos(node, topic))
    _spin_until(node, done, args.timeout)
    return 0


def _check_field(msg_type: Any, path: str) -> None:
    try:
        field_of(msg_type(), path)
    except AttributeError as exc:
        raise UsageError(f"Invalid field '{path}': {exc}") from None


def cmd_hz(node: Any, args) -> int:
    from rclpy.clock import Clock, ClockType

    topic = _absolute(args.topic_name)
    msg_type = _resolve_type(node, topic, None, args.spin_time)
    if args.window < 1:
        raise UsageError(f"--window {args.window} must be at least 1")
    meter = RateMeter(args.window)
    clock = Clock(clock_type=ClockType.SYSTEM_TIME) if args.wall_time else node.get_clock()
    lock = threading.Lock()

    def on_message(_data) -> None:
        with lock:
            meter.add(clock.now().nanoseconds)

    def show() -> None:
        with lock:
            report = meter.report()
        if report is not None:
            print(format_rate(report), flush=True)

    from rclpy.qos import qos_profile_sensor_data

    node.create_subscription(msg_type, topic, on_message, qos_profile_sensor_data, raw=True)
    node.create_timer(0.1, show)
    _spin_until(node, threading.Event(), None)
    return 0


COMMANDS = {"list": cmd_list, "info": cmd_info, "echo": cmd_echo, "hz": cmd_hz}


def main(argv: Sequence[str] | None = None) -> int:
    return run_command("topic", build_parser(), argv, lambda node, args: COMMANDS[args.command](node, args))


if __name__ == "__main__":
    sys.exit(main())
