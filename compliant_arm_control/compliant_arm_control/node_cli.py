"""`node list|info`: the `ros2 node` commands for machines without ros2cli, same output.

    node list [-a] [-c]
    node info NODE [--include-hidden]

Both wait --spin-time seconds for discovery first. An unknown node is one line on stderr, exit 2.
"""
from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import Any

from .command_line import OneLineParser, UsageError
from .graph_cli import add_spin_time, is_hidden, run_command, spin_for, wait_for


def build_parser() -> OneLineParser:
    parser = OneLineParser(prog="node", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    p = sub.add_parser("list", help="nodes in the graph")
    p.add_argument("-a", "--all", action="store_true", help="hidden nodes too")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only the number of nodes")
    p = sub.add_parser("info", help="a node's topics and services")
    p.add_argument("node_name", help="e.g. /stiffness_controller")
    p.add_argument("--include-hidden", action="store_true", help="hidden topics and services too")
    for p in sub.choices.values():
        add_spin_time(p)
    return parser


def node_names(node: Any, include_hidden: bool = False) -> list[str]:
    """Full names (namespace + name) of the nodes in the graph, as ros2node's get_node_names."""
    names = []
    for name, namespace in node.get_node_names_and_namespaces():
        if include_hidden or (name and not name.startswith("_")):
            names.append(namespace + ("" if namespace.endswith("/") else "/") + name)
    return names


def split_node_name(full_name: str) -> tuple[str, str]:
    """'/ns/name' -> ('name', '/ns'); 'name' -> ('name', '/')."""
    full = full_name if full_name.startswith("/") else "/" + full_name
    namespace, name = full.rsplit("/", 1)
    return name, namespace or "/"


def cmd_list(node: Any, args) -> int:
    spin_for(node, args.spin_time)
    names = sorted(node_names(node, args.all))
    if args.count_nodes:
        print(len(names))
        return 0
    if len(set(names)) < len(names):
        print("WARNING: Be aware that there are nodes in the graph that share an exact name, which can "
              "have unintended side effects.", file=sys.stderr)
    for n in names:
        print(n)
    return 0


def _section(title: str, names_and_types, include_hidden: bool) -> None:
    print(f"  {title}:")
    for name, types in sorted(names_and_types):
        if include_hidden or not is_hidden(name):
            print(f"    {name}: {', '.join(types)}")


def cmd_info(node: Any, args) -> int:
    full = args.node_name if args.node_name.startswith("/") else "/" + args.node_name
    if not wait_for(node, lambda: full in node_names(node, True), args.spin_time):
        raise UsageError(f"Unable to find node '{full}'")
    name, namespace = split_node_name(full)
    spin_for(node, 0.2)  # the node's endpoints arrive just after the node itself
    count = node_names(node, True).count(full)
    if count > 1:
        print(f"There are {count} nodes in the graph with the exact name \"{full}\". You are seeing "
              "information about only one of them.", file=sys.stderr)
    print(full)
    hidden = args.include_hidden
    _section("Subscribers", node.get_subscriber_names_and_types_by_node(name, namespace), hidden)
    _section("Publishers", node.get_publisher_names_and_types_by_node(name, namespace), hidden)
    _section("Service Servers", node.get_service_names_and_types_by_node(name, namespace), hidden)
    _section("Service Clients", node.get_client_names_and_types_by_node(name, namespace), hidden)
    from rclpy.action.graph import (
        get_action_client_names_and_types_by_node,
        get_action_server_names_and_types_by_node,
    )

    _section("Action Servers", get_action_server_names_and_types_by_node(node, name, namespace), hidden)
    _section("Action Clients", get_action_client_names_and_types_by_node(node, name, namespace), hidden)
    return 0


COMMANDS = {"list": cmd_list, "info": cmd_info}


def main(argv: Sequence[str] | None = None) -> int:
    return run_command("node", build_parser(), argv, lambda node, args: COMMANDS[args.command](node, args))


if __name__ == "__main__":
    sys.exit(main())
