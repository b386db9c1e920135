"""The nodes' command line: `--help` without starting ROS, anything but ROS arguments one line (exit 2).

A node takes only ROS arguments (`--ros-args … [--]`, as `ros2 run` passes them); anything else on
its command line is an error. `--help` lists the node's parameters with units and ranges from its
spec table. Nothing here imports rclpy: `--help` and argument errors answer before ROS loads.
"""
from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Sequence

from ..command_line import USAGE_ERROR, OneLineParser, error_line, split_ros_args
from ..parameter_help import parameter_lines

# The suite's one parser (command_line) under the name ros/container.py imports it by.
OneLineArgumentParser = OneLineParser
__all__ = ["OneLineArgumentParser", "check_node_arguments", "module_summary", "node_help", "split_ros_args"]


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
        sys.stderr.write(error_line(name, f"unrecognised argument {own[0]!r}: a node takes only ROS arguments "
                                          f"(--ros-args -p NAME:=VALUE …; --help lists the parameters)") + "\n")
        raise SystemExit(USAGE_ERROR)


def module_summary(module_name: str) -> str:
    """First paragraph of a module's docstring (the node's one-line description and its topics)."""
    import importlib

    doc = importlib.import_module(module_name).__doc__ or ""
    return doc.strip().split("\n\n")[0]
