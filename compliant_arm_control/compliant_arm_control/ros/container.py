"""`arm_container NODE [NODE …] [--ros-args …]`: several nodes in one process on one EventsExecutor.

The rclpy counterpart of rclcpp_components' component_container. Nodes that share a process share
one DDS participant, and Fast DDS delivers between them in-process: no shared-memory port, no
second interpreter (limb_driver + stiffness_controller take about half the CPU of two processes).

Nodes are found by name in the entry-point group `compliant_arm.nodes` (name = module:factory, the
factory called with no arguments returns an rclpy Node), so a package of the user's own (a hardware
driver) adds a node with one line in its setup.py:
    entry_points={"compliant_arm.nodes": ["my_driver = my_pkg.my_driver_node:MyDriver"]}
ROS arguments apply as in any ROS process: global ones (`-r __ns:=/arm`, `--params-file FILE`,
`-p NAME:=VALUE`) to every node; node-specific remaps with the node's name first
(`-r limb_driver:__node:=driver`, `-r stiffness_controller:limb_states:=raw`); parameter files give
each node its values under its name (`/**/limb_driver: ros__parameters: …`), as the suite's files do.
"""
from __future__ import annotations

import argparse
import importlib.metadata
import sys
from collections.abc import Callable, Sequence
from typing import Any

from .node_cli import OneLineArgumentParser, split_ros_args

NODE_GROUP = "compliant_arm.nodes"
PROG = "arm_container"


def registered_nodes() -> dict[str, importlib.metadata.EntryPoint]:
    """Node name -> entry point, over every installed package."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=NODE_GROUP)}


def _parser(available: Sequence[str]) -> OneLineArgumentParser:
    parser = OneLineArgumentParser(
        prog=PROG, usage=f"{PROG} NODE [NODE ...] [--ros-args ...]",
        description=__doc__.split("\n\n")[0] + f" Registered nodes: {', '.join(sorted(available))}.",
        epilog="\n\n".join(__doc__.split("\n\n")[1:]), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("nodes", nargs="+", metavar="NODE", help="nodes to run, by registered name")
    return parser


def node_factories(argv: Sequence[str]) -> tuple[list[tuple[str, Callable[[], Any]]], list[str]]:
    """(label, factory) of the nodes named on the command line and the ROS arguments; a usage error
    (unknown or repeated node) exits 2 with one line."""
    own, ros = split_ros_args(argv)
    available = registered_nodes()
    parser = _parser(available)
    args = parser.parse_args(own)
    unknown = [n for n in args.nodes if n not in available]
    if unknown:
        parser.error(f"no node named {unknown[0]!r} is registered (entry points {NODE_GROUP}: "
                     f"{', '.join(sorted(available)) or 'none'})")
    repeated = sorted({n for n in args.nodes if args.nodes.count(n) > 1})
    if repeated:
        parser.error(f"node {repeated[0]!r} given twice: one process holds each node once "
                     "(run a second container for a second instance)")
    return [(name, _factory(available[name])) for name in args.nodes], ros


def _factory(entry_point: importlib.metadata.EntryPoint) -> Callable[[], Any]:
    def build() -> Any:
        return entry_point.load()()
    return build


def main(argv: Sequence[str] | None = None) -> int:
    """Run the named nodes until SIGINT/SIGTERM (exit 0); 2 when a node refuses its configuration."""
    from .spin import spin_nodes

    argv = list(sys.argv[1:] if argv is None else argv)
    factories, ros = node_factories(argv)
    return spin_nodes(factories, [PROG, *ros])
