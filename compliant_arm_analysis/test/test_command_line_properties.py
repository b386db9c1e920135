"""Every executable's command line goes through the suite's one parser (compliant_arm_control.command_line):
hypothesis feeds hostile argument vectors (random text, unicode, line breaks, empty strings, options of
the other tools, `--ros-args` sections in odd places) to the parsing stage of each entry point, in
process, and checks the one error form: exit 0 (help, or a command line that parses), or exit 2 with
exactly one line `PROG: error: MESSAGE` on stderr; never another exception. The `--ros-args` rule is
pinned against rclpy's own remove_ros_args."""
from __future__ import annotations

import contextlib
import io
from collections.abc import Callable, Sequence

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_analysis import identify, recorder_node, stack_stiffness
from compliant_arm_analysis.ros import player
from compliant_arm_control import executables, node_cli, param_cli, topic_cli
from compliant_arm_control.command_line import UsageError, error_line, exit_status, fail, split_ros_args
from compliant_arm_control.graph_cli import check_ros_args
from compliant_arm_control.ros import container
from compliant_arm_control.ros.node_cli import check_node_arguments
from compliant_arm_sim.executables import describe_limb_driver


def _node(name: str, describe) -> Callable[[Sequence[str]], object]:
    return lambda argv: check_node_arguments(name, describe, argv)


def _graph_tool(prog: str, build_parser) -> Callable[[Sequence[str]], object]:
    """A ROS command-line tool's parsing stage, its ROS arguments checked as run_command (and param's main)
    checks them before rclpy.init."""
    def parse(argv: Sequence[str]) -> object:
        args = build_parser().parse_args(argv)
        try:
            check_ros_args(args.ros_args)
        except UsageError as exc:
            raise SystemExit(fail(prog, exc)) from None
        return args
    return parse


def _player(argv: Sequence[str]) -> object:
    """player's parsing stage as its main runs it (checks after argparse raise UsageError/ValueError)."""
    try:
        args = player.parse_args(argv)
        check_ros_args(player._ros_args(args.ros_args, args.remaps)[1:])
        return args
    except (UsageError, ValueError) as exc:
        raise SystemExit(fail("player", exc)) from None


CONTROL_MODULE = "compliant_arm_control.{}_node"
# (prog, the entry point's parsing stage: argv -> anything, or SystemExit)
ENTRIES: list[tuple[str, Callable[[Sequence[str]], object]]] = [
    ("limb_driver", _node("limb_driver", describe_limb_driver)),
    *[(name, _node(name, executables._describe(CONTROL_MODULE.format(name), table)))
      for name, table in (("wrench_estimator", "WRENCH_ESTIMATOR_PARAMETERS"),
                          ("stiffness_controller", "STIFFNESS_CONTROLLER_PARAMETERS"),
                          ("stiffness_estimator", "STIFFNESS_ESTIMATOR_PARAMETERS"))],
    ("arm_markers", _node("arm_markers", executables._describe_markers)),
    ("arm_container", container.node_factories),
    ("param", _graph_tool("param", param_cli._build_parser)),
    ("topic", _graph_tool("topic", topic_cli.build_parser)),
    ("node", _graph_tool("node", node_cli.build_parser)),
    ("recorder", recorder_node.parse_args),
    ("player", _player),
    ("identify", lambda argv: identify.build_parser().parse_args(argv)),
    ("stack_stiffness", lambda argv: stack_stiffness.build_parser().parse_args(argv)),
]
ENTRY = dict(ENTRIES)

# Words each tool knows (so hostile lines reach past the first check), ROS's, and plain hostile text.
KNOWN = ["--ros-args", "--", "-p", "-r", "--params-file", "rate:=nan", "x:=y", ":=", "__node:=", "-h", "--help",
         "--he", "list", "get", "set", "echo", "hz", "info", "/limb_states", "/nobody", "--timeout", "--spin-time",
         "--once", "--field", "-w", "--window", "-o", "-d", "-b", "-a", "--topics", "--compression", "--chunk-size",
         "--rate", "--loop", "--clock", "--remap", "-x", "-e", "--start-offset", "--read-ahead-queue-size",
         "--json", "--out", "--decimate", "--min-motion", "--settle-time", "--frequency-response", "--tolerance",
         "limb_driver", "stiffness_controller", "nan", "-inf", "1e308", "-1", "0", ".5", "auto"]
HOSTILE = ["", " ", "-", "---", "ü", "名前", "\u2028", "a\nb", "\r", "\udcff", "'", "%s", "%(prog)s", "{}", "-ü",
           "--=", "-p=", "--ros-args=x"]
# argv of a real process holds no NUL (C strings); everything else can arrive
TEXT = st.text(st.characters(exclude_characters="\x00"), max_size=12)
ARGV = st.lists(st.sampled_from(KNOWN) | st.sampled_from(HOSTILE) | TEXT, max_size=8)


def parse_outcome(entry: Callable[[Sequence[str]], object], argv: list[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of the entry's parsing stage; any other exception propagates."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            entry(argv)
            code = 0
        except SystemExit as stop:
            code = exit_status(stop)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("prog, entry", ENTRIES, ids=[prog for prog, _ in ENTRIES])
def test_hostile_argv_exits_0_or_2_with_one_error_line(prog, entry, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative path the line names is looked at here, never in the tree

    @settings(max_examples=150, deadline=None, database=None, suppress_health_check=list(HealthCheck))
    @given(ARGV)
    def check(argv):
        code, _out, err = parse_outcome(entry, argv)
        assert "Traceback" not in err, (argv, err)
        assert code in (0, 2), (argv, code, err)
        if code == 0:
            assert err == "", (argv, err)
        else:
            lines = err.splitlines()
            assert len(lines) == 1 and err.endswith("\n"), (argv, err)
            assert lines[0].startswith(f"{prog}") and ": error: " in lines[0], (argv, lines[0])

    check()


@pytest.mark.parametrize("entry, argv, says", [
    (ENTRY["limb_driver"], ["--bogus"], "limb_driver: error: unrecognised argument '--bogus': a node takes "
                                        "only ROS arguments (--ros-args -p NAME:=VALUE …; --help lists the parameters)"),
    (ENTRY["topic"], ["echo"], "topic echo: error: the following arguments are required: topic_name"),
    (ENTRY["param"], ["--timeout", "nan", "list", "/x"],
     "param: error: argument --timeout: 'nan' is not a finite number"),
    (_player, ["bag", "--rate", "fast"], "player: error: argument -r/--rate: 'fast' is not a number"),
    (ENTRY["identify"], ["bag", "--decimate", "0"],
     "identify: error: argument --decimate: expected an integer >= 1, got '0'"),
    (recorder_node.parse_args, ["-d", "nan"],
     "recorder: error: argument -d/--max-bag-duration: 'nan' is not a finite number"),
])
def test_the_error_line_is_argparse_form_without_the_usage_block(entry, argv, says):
    assert parse_outcome(entry, argv) == (2, "", says + "\n")


def test_bad_ros_arguments_are_one_line_before_ros_starts():
    assert parse_outcome(ENTRY["topic"], ["list", "--ros-args", "-p"]) == (
        2, "", "topic: error: invalid --ros-args: Couldn't parse trailing -p flag. No parameter override rule found.\n")
    assert parse_outcome(ENTRY["node"], ["list", "--ros-args", "foo"]) == (
        2, "", "node: error: invalid --ros-args: unknown ROS arguments ['foo']\n")


def test_a_line_break_in_a_message_is_escaped_not_a_second_line():
    assert error_line("topic", "unrecognized arguments: a\nb\u2028c") == \
        "topic: error: unrecognized arguments: a\\nb\\u2028c"


def test_arguments_after_ros_args_go_to_ros_whatever_the_tool():
    argv = ["echo", "/limb_states", "--ros-args", "-r", "__ns:=/arm", "--", "--once"]
    args = topic_cli.build_parser().parse_args(argv)
    assert (args.topic_name, args.once, args.ros_args) == ("/limb_states", True, ["--ros-args", "-r", "__ns:=/arm"])
    assert identify.build_parser().parse_args(["bag", "--ros-args", "-p", "x:=1"]).ros_args == \
        ["--ros-args", "-p", "x:=1"]


# No `a:=b` among them: rclpy also removes such a word outside --ros-args (a remap rule of ROS 1's form);
# the suite leaves it to the tool (a recorder's TOPIC or a player's --remap may look like one).
OWN_WORDS = st.sampled_from(["a", "b", "-x", "--flag", "--", "-p", "-r", "ü", ""])
ROS_SECTION = st.lists(st.sampled_from([["-r", "x:=y"], ["-p", "q:=1"], ["--log-level", "warn"],
                                        ["--remap", "a:=b"], ["-e", "/enclave"]]), max_size=3)


@settings(max_examples=200, deadline=None, database=None)
@given(st.lists(st.tuples(st.lists(OWN_WORDS, max_size=3), ROS_SECTION, st.booleans()), max_size=4))
def test_the_own_arguments_are_those_rclpy_remove_ros_args_leaves(pieces):
    """Command lines of own words and valid ROS sections (closed by `--` or not: an unclosed one runs
    to the end, so it is only generated last)."""
    from rclpy.utilities import remove_ros_args

    argv: list[str] = []
    for i, (own, section, closed) in enumerate(pieces):
        argv += own
        argv += ["--ros-args", *[w for pair in section for w in pair]]
        if closed or i < len(pieces) - 1:
            argv.append("--")
    own, ros = split_ros_args(argv)
    assert own == remove_ros_args(["prog", *argv])[1:]
    assert ros.count("--ros-args") == len(pieces) and "--" not in ros
