"""What the `topic` and `node` commands share: one-line usage errors (the suite's parser of
compliant_arm_control.command_line), a hidden node that has looked at the graph for a moment (ros2cli's
direct node without a daemon: `--spin-time`), and Ctrl-C or SIGTERM ending the command with exit code 0.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from typing import Any

from .command_line import UsageError, exit_status, fail

DEFAULT_SPIN_TIME = 1.0  # s of discovery before answering (ros2cli: 0.5 s; a loaded machine needs more)
NODE_NAME_PREFIX = "_ros2cli"  # a leading underscore hides the node from `node list`, as ros2cli's


def add_spin_time(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--spin-time", type=float, default=DEFAULT_SPIN_TIME,
                        help=f"seconds to wait for discovery [{DEFAULT_SPIN_TIME}]")


def run_command(prog: str, parser: argparse.ArgumentParser, argv: Sequence[str] | None,
                body: Callable[[Any, argparse.Namespace], int]) -> int:
    """Parse, start rclpy with a hidden node (given the ROS arguments), run body(node, args); a usage
    error or a UsageError of the body is one line, exit 2; Ctrl-C exit 0."""
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else list(argv))
    except SystemExit as stop:  # --help (0) or a usage error (2, already said on one line)
        return exit_status(stop)
    try:
        check_ros_args(args.ros_args)
        with graph_node(prog, args.ros_args) as node:
            return body(node, args)
    except UsageError as exc:
        return fail(prog, exc)
    except KeyboardInterrupt:
        return 0


def check_ros_args(ros_args: Sequence[str]) -> None:
    """UsageError naming what rcl cannot parse in the ROS arguments, found before ROS starts."""
    if ros_args:
        from rclpy.utilities import remove_ros_args

        _refused_as_usage_error(lambda: remove_ros_args(["prog", *ros_args]))


def init_ros(prog: str, ros_args: Sequence[str], **init_options: Any) -> None:
    """rclpy.init(args=[prog, *ros_args], **init_options); UsageError when rcl refuses the arguments
    (an enclave name, say, is only checked here)."""
    import rclpy

    _refused_as_usage_error(lambda: rclpy.init(args=[prog, *ros_args], **init_options))


def _refused_as_usage_error(parse: Callable[[], Any]) -> None:
    """Run `parse`; rcl's refusal of ROS arguments becomes one UsageError, and what rcl logs on stderr
    (file descriptor 2) meanwhile is dropped then, else passed on to sys.stderr."""
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    from .ros.spin import _rcl_reason  # the nodes' start-up words rcl's refusals the same way

    failure = None
    with tempfile.TemporaryFile() as held:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        try:
            parse()
        except _rclpy.UnknownROSArgsError as exc:
            failure = f"unknown ROS arguments {exc}"
        except _rclpy.RCLError as exc:
            failure = _rcl_reason(str(exc)).removeprefix("Failed to parse ROS arguments: ")
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        logged = held.read().decode(errors="replace")
    if failure is not None:
        raise UsageError(f"invalid --ros-args: {failure}")
    sys.stderr.write(logged)


@contextmanager
def graph_node(prog: str, ros_args: Sequence[str] = ()):
    """A hidden rclpy node in its own context; SIGINT / SIGTERM raise KeyboardInterrupt.

    Both handlers are installed whatever the process inherited, as the nodes' are (ros.shutdown): a
    process started in the background of a script inherits SIGINT ignored, and Python then installs
    no handler of its own, so Ctrl-C (or a supervisor's SIGINT) would not stop `topic hz`."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    init_ros(prog, ros_args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    previous = {s: signal.signal(s, signal.default_int_handler) for s in (signal.SIGINT, signal.SIGTERM)}
    node = rclpy.create_node(f"{NODE_NAME_PREFIX}_{prog}_{os.getpid()}", context=context,
                             start_parameter_services=False)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def spin_for(node: Any, seconds: float) -> None:
    """Let discovery (and any subscription) run for `seconds`."""
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))
    finally:
        executor.remove_node(node)
        executor.shutdown()


def wait_for(node: Any, predicate: Callable[[], bool], seconds: float) -> bool:
    """Poll the graph until predicate() or `seconds` have passed."""
    end = time.monotonic() + seconds
    while True:
        if predicate():
            return True
        if time.monotonic() >= end:
            return False
        time.sleep(0.05)


def is_hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/"))
