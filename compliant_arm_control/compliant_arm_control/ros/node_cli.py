"""Command lines of the suite's executables: `--help` without starting ROS, one-line errors (exit 2).

A node takes only ROS arguments (`--ros-args … [--]`, as `ros2 run` passes them); anything else on
its command line is an error. `--help` lists the node's parameters with units and ranges from its
spec table. Nothing here imports rclpy: `--help` and argument errors answer before ROS loads.
"""
from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Iterable, Sequence
from typing import NoReturn

from ..parameter_help import parameter_lines

USAGE_ERROR = 2  # exit code of a command-line error (as argparse and ros2cli use)


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse that reports a usage error as ONE line on stderr (no usage block), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_ERROR, f"{self.prog}: {message} (--help shows the usage)\n")


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(own arguments, ROS arguments): everything between `--ros-args` and `--` (or the end) is ROS's,
    as rcl reads a command line; `--ros-args` may appear several times."""
    own, ros, in_ros = [], [], False
    for arg in argv:
        if arg == "--ros-args":
            in_ros = True
            ros.append(arg)
        elif in_ros and arg == "--":
            in_ros = False
        elif in_ros:
            ros.append(arg)
        else:
            own.append(arg)
    return own, ros


def node_help(name: str, summary: str, specs: Iterable) -> str:
    """`NAME --help`: how to run the node and each parameter with units, range and default."""
    lines = [
        f"usage: {name} [--ros-args [-r FROM:=TO] [-p NAME:=VALUE] [--params-file FILE] …]",
        "",
        summary.strip(),
        "",
        "Parameters (set at start-up with -p NAME:=VALUE or --params-file FILE; those changeable at run",
        f"time with `param set /{name} NAME VALUE`):",
        *parameter_lines(specs),
    ]
    return "\n".join(lines) + "\n"


def check_node_arguments(name: str, describe: Callable[[], tuple[str, Iterable]],
                         argv: Sequence[str] | None = None) -> None:
    """Answer `--help`/`-h` (exit 0) and refuse anything that is not a ROS argument (exit 2), before ROS
    starts. `describe()` -> (summary, parameter specs) is called only for `--help` (it loads the node's
    module and numpy)."""
    own, _ros = split_ros_args(sys.argv[1:] if argv is None else argv)
    if any(arg in ("-h", "--help") for arg in own):
        summary, specs = describe()
        sys.stdout.write(node_help(name, summary, specs))
        raise SystemExit(0)
    if own:
        sys.stderr.write(f"{name}: unrecognised argument {own[0]!r}: a node takes only ROS arguments "
                         f"(--ros-args -p NAME:=VALUE …; --help lists the parameters)\n")
        raise SystemExit(USAGE_ERROR)


def module_summary(module_name: str) -> str:
    """First paragraph of a module's docstring (the node's one-line description and its topics)."""
    import importlib

    doc = importlib.import_module(module_name).__doc__ or ""
    return doc.strip().split("\n\n")[0]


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
