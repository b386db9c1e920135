"""`param get|set|list NODE [NAME [VALUE]]`: the `ros2 param` commands for machines without ros2cli.

Talks to a node's standard parameter services, exactly as `ros2 param` does. VALUE is YAML, as in
`ros2 param set`; integers are widened to doubles when the parameter is declared as a double (array),
so `"[175, 0, 0, 0, 350, 0, 0, 0, 22.6]"` works for `cartesian_stiffness`.
Exit codes: 0 done, 1 refused by the node (its reason is printed), 2 usage error or node not found.
"""
from __future__ import annotations

import argparse
import sys

import yaml

PARAMETER_TYPE_NAMES = {
    1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte array",
    6: "bool array", 7: "integer array", 8: "double array", 9: "string array",
}


def parse_value(text: str, declared_type: int | None):
    """YAML text -> Python value, widened to float where the node declared a double (array)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"VALUE is not valid YAML: {exc}") from None
    if declared_type == 3 and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if declared_type == 8 and isinstance(value, list):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return [float(v) for v in value]
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="param", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, extra in (("list", ()), ("get", ("name",)), ("set", ("name", "value"))):
        p = sub.add_parser(name)
        p.add_argument("node", help="node name, e.g. /stiffness_controller")
        for arg in extra:
            p.add_argument(arg)
    parser.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the node [5]")
    return parser


def _wait(rclpy, node, future, timeout):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise TimeoutError("no answer from the node's parameter service")
    return future.result()


def run(args) -> int:
    import rclpy
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    rclpy.init()
    node = rclpy.create_node("param_cli", start_parameter_services=False)
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            print(f"param: node {args.node} not found (no parameter services within {args.timeout} s)",
                  file=sys.stderr)
            return 2
        if args.command == "list":
            result = _wait(rclpy, node, client.list_parameters(), args.timeout)
            for name in sorted(result.result.names):
                print(name)
            return 0
        if args.command == "get":
            result = _wait(rclpy, node, client.get_parameters([args.name]), args.timeout)
            value = result.values[0]
            if value.type == 0:
                print(f"param: {args.node} has no parameter {args.name}", file=sys.stderr)
                return 2
            print(f"{PARAMETER_TYPE_NAMES.get(value.type, value.type)} value is: "
                  f"{parameter_value_to_python(value)}")
            return 0
        described = _wait(rclpy, node, client.describe_parameters([args.name]), args.timeout)
        declared = described.descriptors[0].type if described.descriptors else None
        try:
            value = parse_value(args.value, declared)
        except ValueError as exc:
            print(f"param: {exc}", file=sys.stderr)
            return 2
        result = _wait(rclpy, node, client.set_parameters([Parameter(args.name, value=value)]), args.timeout)
        outcome = result.results[0]
        if outcome.successful:
            print("Set parameter successful")
            return 0
        print(f"Setting parameter failed: {outcome.reason}", file=sys.stderr)
        return 1
    except TimeoutError as exc:
        print(f"param: {args.node}: {exc}", file=sys.stderr)
        return 2
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
