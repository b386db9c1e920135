"""`param get|set|list NODE [NAME [VALUE]]`: the `ros2 param` commands for machines without ros2cli.

Talks to a node's standard parameter services, exactly as `ros2 param` does. VALUE is YAML, as in
`ros2 param set`, with numbers read as a user writes them: `nan`, `-inf`, `1e12`, `.5` and lists of
them are numbers where the node declared a double (array) (YAML 1.1 would read some as strings), and
integers are widened to doubles there, so `"[175, 0, 0, 0, 350, 0, 0, 0, 22.6]"` works for
`cartesian_stiffness`.
Exit codes: 0 done, 1 refused by the node (its reason is printed), 2 usage error, node not found, or
no such parameter.
"""
from __future__ import annotations

import re
import sys

import yaml

from .command_line import OneLineParser, UsageError, fail, finite_number
from .graph_cli import check_ros_args, init_ros

PARAMETER_TYPE_NAMES = {
    1: "bool", 2: "integer", 3: "double", 4: "string", 5: "byte array",
    6: "bool array", 7: "integer array", 8: "double array", 9: "string array",
}
DOUBLE, DOUBLE_ARRAY = 3, 8
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-\.?(inf|infinity|nan)$", re.IGNORECASE)


ParamError = UsageError  # a usage problem (no such node or parameter, a bad VALUE): one line, exit 2


def _as_double(value):
    """A number as the user wrote it -> float; anything else unchanged (the node then says what it wants)."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, str):
        try:
            return float(value.strip().replace(".inf", "inf").replace(".nan", "nan"))
        except ValueError:
            return value
    return value


def parse_value(text: str, declared_type: int | None):
    """YAML text -> Python value; numbers as written become floats where the node declared a double (array)."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        reason = str(exc).splitlines()[0]
        raise ValueError(f"VALUE {text!r} is not valid YAML ({reason})") from None
    if declared_type == DOUBLE:
        return _as_double(value)
    if declared_type == DOUBLE_ARRAY and isinstance(value, list):
        return [_as_double(v) for v in value]
    return value


def _build_parser() -> OneLineParser:
    parser = OneLineParser(prog="param", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name, extra in (("list", ()), ("get", ("name",)), ("set", ("name", "value"))):
        p = sub.add_parser(name)
        # VALUE may be -inf, -1e12 or -.5: a value, not an option (argparse's own pattern knows only -1, -1.5)
        p._negative_number_matcher = NEGATIVE_NUMBER
        p.add_argument("node", help="node name, e.g. /stiffness_controller")
        for arg in extra:
            p.add_argument(arg)
    parser.add_argument("--timeout", type=finite_number(float, positive=True), default=5.0,
                        help="seconds to wait for the node [5]")
    return parser


def _wait(rclpy, node, future, timeout):
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise ParamError("no answer from the node's parameter service")
    return future.result()


class _Session:
    """The node's parameter services, through a client node of our own."""

    def __init__(self, rclpy, node, client, args):
        self.rclpy, self.node, self.client, self.args = rclpy, node, client, args

    def call(self, future):
        return _wait(self.rclpy, self.node, future, self.args.timeout)

    def names(self) -> list[str]:
        return sorted(self.call(self.client.list_parameters()).result.names)

    def require_declared(self, name: str) -> None:
        names = self.names()
        if name not in names:
            raise ParamError(f"{self.args.node} has no parameter {name!r} (not declared); it declares: "
                             + ", ".join(names))


def _list(session: _Session) -> int:
    for name in session.names():
        print(name)
    return 0


def _get(session: _Session) -> int:
    from rclpy.parameter import parameter_value_to_python

    name = session.args.name
    values = session.call(session.client.get_parameters([name])).values
    if not values or values[0].type == 0:
        session.require_declared(name)  # raises with the list of names
        raise ParamError(f"{session.args.node} has no value for {name!r}")
    value = values[0]
    print(f"{PARAMETER_TYPE_NAMES.get(value.type, value.type)} value is: {parameter_value_to_python(value)}")
    return 0


def _set(session: _Session) -> int:
    from rclpy.parameter import Parameter

    name = session.args.name
    session.require_declared(name)
    described = session.call(session.client.describe_parameters([name]))
    declared = described.descriptors[0].type if described.descriptors else None
    try:
        value = parse_value(session.args.value, declared)
        parameter = Parameter(name, value=value)
    except ValueError as exc:
        raise ParamError(str(exc)) from None
    except TypeError:
        raise ParamError(f"VALUE {session.args.value!r} is not a parameter value (a number, string, bool, or a "
                         f"list of one kind of them); {name} is a {PARAMETER_TYPE_NAMES.get(declared, 'value')}") from None
    outcome = session.call(session.client.set_parameters([parameter])).results[0]
    if outcome.successful:
        print("Set parameter successful")
        return 0
    print(f"Setting parameter {name} = {session.args.value} failed: {outcome.reason}", file=sys.stderr)
    return 1


def run(args) -> int:
    import rclpy
    from rclpy.parameter_client import AsyncParameterClient

    init_ros("param", args.ros_args)
    node = rclpy.create_node("param_cli", start_parameter_services=False)
    try:
        client = AsyncParameterClient(node, args.node)
        if not client.wait_for_services(timeout_sec=args.timeout):
            raise ParamError(f"node {args.node} not found (no parameter services within {args.timeout} s)")
        session = _Session(rclpy, node, client, args)
        return {"list": _list, "get": _get, "set": _set}[args.command](session)
    except ParamError as exc:
        said = str(exc)  # name the node once: its own messages ("node X not found", "X has no …") do
        return fail("param", said if said.startswith(("node ", f"{args.node} ")) else f"{args.node}: {said}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    try:
        check_ros_args(args.ros_args)
        return run(args)
    except UsageError as exc:  # ROS arguments rcl refuses (run's own errors name the node)
        return fail("param", exc)
    except KeyboardInterrupt:
        return 0  # Ctrl-C ends the command cleanly, as every executable of the suite


if __name__ == "__main__":
    sys.exit(main())
