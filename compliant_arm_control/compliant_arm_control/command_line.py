"""The command-line parser of every executable of the suite: one error form, one `--ros-args` rule.

An error is ONE line on stderr, `PROG: error: MESSAGE` (argparse's own form, as ros2cli prints it,
without the usage block), and exit code 2; `--help` prints the help on stdout and exits 0. The ROS
arguments are split off as rcl reads a command line (rclpy's `remove_ros_args`): everything from
`--ros-args` up to `--` or the end belongs to ROS, and `--ros-args` may appear several times.
Nothing here imports rclpy, so `--help` and usage errors answer before ROS loads.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

USAGE_ERROR = 2  # exit code of a command-line error (as argparse and ros2cli use)
ROS_ARGS, END_OF_ROS_ARGS = "--ros-args", "--"
# Every character str.splitlines() breaks at: a message with one of them would be two lines.
_LINE_BREAKS = str.maketrans({c: repr(c)[1:-1] for c in "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"})


class UsageError(Exception):
    """A bad command line, or a name it gives that does not exist: one line on stderr, exit 2."""


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(own arguments, ROS arguments): everything from `--ros-args` to `--` (or the end) is ROS's, the
    `--` that ends a ROS section dropped, as rclpy's remove_ros_args; several sections may appear."""
    own, ros, in_ros = [], [], False
    for arg in argv:
        if arg == ROS_ARGS:
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == END_OF_ROS_ARGS:
            in_ros = False
        elif in_ros:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def error_line(prog: str, message: object) -> str:
    """`PROG: error: MESSAGE` on one line (line breaks in MESSAGE, e.g. typed by the user, escaped)."""
    return f"{prog}: error: {str(message).translate(_LINE_BREAKS)}"


def fail(prog: str, message: object) -> int:
    """Print the one-line error and return the usage exit code (for errors found after parsing)."""
    print(error_line(prog, message), file=sys.stderr)
    return USAGE_ERROR


def exit_status(stop: SystemExit) -> int:
    """The exit code a parser's SystemExit carries (0 after --help, 2 after a usage error)."""
    return stop.code if isinstance(stop.code, int) else USAGE_ERROR


class OneLineParser(argparse.ArgumentParser):
    """argparse with the suite's error form (see the module docstring). parse_args splits the ROS
    arguments off first and returns them as `ros_args` of the namespace (a list, maybe empty)."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_ERROR, error_line(self.prog, message) + "\n")

    def parse_args(self, args: Sequence[str] | None = None, namespace=None):  # type: ignore[override]
        own, ros = split_ros_args(sys.argv[1:] if args is None else list(args))
        parsed = super().parse_args(own, namespace)
        parsed.ros_args = ros
        return parsed


def finite_number(kind: type, minimum: float | None = None, positive: bool = False) -> Callable[[str], float]:
    """argparse `type=` for a finite int/float, optionally >= minimum or > 0; the error says which."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if positive and not value > 0:
            raise argparse.ArgumentTypeError(f"{text!r} must be positive")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} must be at least {minimum}")
        return value
    parse.__name__ = kind.__name__
    return parse
