"""`topic` and `node` against live nodes of the suite (limb_driver, wrench_estimator), over ROS."""
from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

import suite_processes

ROOT = Path(__file__).resolve().parents[2]
SPIN = ["--spin-time", "3"]  # discovery on a loaded machine (list and info spin this long)
# echo and hz stop waiting as soon as the topic is in the graph: a long limit costs nothing when
# discovery is quick, and a loaded machine took more than 3 s to discover a running publisher
FIND = ["--spin-time", "15"]


@pytest.fixture
def suite(launch, ros_domain):
    """limb_driver and wrench_estimator running; run(cmd, *args) -> CompletedProcess of a CLI."""
    launch("limb_driver")
    launch("wrench_estimator",
           param_files=[ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml"])
    env = suite_processes.ros_environment(ros_domain)

    def run(exe, *args, timeout=60):
        return subprocess.run([str(suite_processes.executable_path(exe)), *args], capture_output=True,
                              text=True, timeout=timeout, env=env)

    # both nodes up, with their topics (a loaded machine discovers a node's endpoints one by one)
    wanted = {"/limb_states", "/sim/ee_pose", "/ee_pose", "/ee_wrench"}
    assert suite_processes.wait_until(lambda: wanted <= set(run("topic", "list", *SPIN).stdout.split()), 60)
    run.env = env
    return run


def until(run, accepted, *command, timeout=60.0):
    """Run a graph CLI until its output is `accepted`: each run is a new process that discovers the
    graph afresh, as ros2cli without its daemon, and one run can miss an endpoint another saw."""
    result = run(*command)
    deadline = time.monotonic() + timeout
    while not accepted(result) and time.monotonic() < deadline:
        result = run(*command)
    return result


def test_topic_list_info_and_node_list_info(suite):
    expected = {"/limb_states [sensor_msgs/msg/JointState]", "/ee_wrench [geometry_msgs/msg/WrenchStamped]"}
    listed = until(suite, lambda r: expected <= set(r.stdout.splitlines()), "topic", "list", "-t", *SPIN)
    assert listed.returncode == 0, listed.stderr
    lines = listed.stdout.splitlines()
    assert expected <= set(lines), lines
    assert not any("_ros2cli" in line for line in lines)

    info = until(suite, lambda r: "Subscription count: 0" not in r.stdout, "topic", "info", "/limb_states", *SPIN)
    assert info.returncode == 0, info.stderr
    assert info.stdout.splitlines()[:2] == ["Type: sensor_msgs/msg/JointState", "Publisher count: 1"]
    assert int(info.stdout.splitlines()[2].split(": ")[1]) >= 1  # wrench_estimator subscribes
    verbose = until(suite, lambda r: "Node name: wrench_estimator" in r.stdout,
                    "topic", "info", "limb_states", "-v", *SPIN).stdout
    assert "Node name: limb_driver" in verbose and "Node name: wrench_estimator" in verbose
    assert "Reliability: RELIABLE" in verbose

    nodes = until(suite, lambda r: {"/limb_driver", "/wrench_estimator"} <= set(r.stdout.split()), "node", "list", *SPIN)
    assert nodes.returncode == 0 and {"/limb_driver", "/wrench_estimator"} <= set(nodes.stdout.split())
    assert not any(n.startswith("/_") for n in nodes.stdout.split())
    node_info = until(suite, lambda r: "/ee_pose: geometry_msgs/msg/PoseStamped" in r.stdout,
                      "node", "info", "/wrench_estimator", *SPIN)
    assert node_info.returncode == 0, node_info.stderr
    text = node_info.stdout
    assert text.startswith("/wrench_estimator\n  Subscribers:\n")
    subs, pubs = text.split("  Publishers:\n")[0], text.split("  Publishers:\n")[1].split("  Service Servers:")[0]
    assert "    /limb_states: sensor_msgs/msg/JointState" in subs
    assert "    /ee_pose: geometry_msgs/msg/PoseStamped" in pubs
    assert "    /wrench_estimator/set_parameters: rcl_interfaces/srv/SetParameters" in text


def test_topic_echo_prints_yaml_documents(suite):
    once = suite("topic", "echo", "/ee_pose", "--once", *FIND)
    assert once.returncode == 0, once.stderr
    assert once.stdout.endswith("\n---\n")
    doc = yaml.safe_load(once.stdout[: -len("---\n")])
    assert doc["header"]["frame_id"] == "arm_base"
    assert set(doc["pose"]) == {"position", "orientation"}
    names = suite("topic", "echo", "/limb_states", "--once", "--field", "name", *FIND)
    assert names.stdout == "['limb_1', 'limb_2', 'limb_3']\n---\n"
    several = suite("topic", "echo", "/ee_wrench", "--timeout", "1.5", *FIND)
    assert several.returncode == 0 and several.stdout.count("\n---\n") > 100  # 1 kHz for 1.5 s


@pytest.mark.parametrize("inherited", [signal.SIG_DFL, signal.SIG_IGN], ids=["sigint_default", "sigint_ignored"])
def test_topic_hz_reports_the_1khz_rate_and_ctrl_c_exits_zero(suite, inherited):
    """Started as from a terminal (SIGINT default) and as from a script's background (SIGINT ignored,
    as a shell leaves it for `cmd &`): SIGINT stops it with exit 0 in both."""
    proc = subprocess.Popen([str(suite_processes.executable_path("topic")), "hz", "/limb_states", *FIND],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=suite.env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, inherited))
    time.sleep(7.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0, err
    rates = [float(line.split(": ")[1]) for line in out.splitlines() if line.startswith("average rate: ")]
    assert rates, out + err
    assert 500 < rates[-1] < 1100  # limb_driver's 1 kHz, as received on a loaded machine
    assert "\tmin: " in out and " std dev: " in out and " window: " in out


@pytest.mark.parametrize("args, says", [
    (("topic", "echo", "/no_such_topic"), "Unknown topic '/no_such_topic'"),
    (("topic", "info", "/no_such_topic"), "Unknown topic '/no_such_topic'"),
    (("topic", "hz", "/no_such_topic"), "Unknown topic '/no_such_topic'"),
    (("topic", "echo", "/limb_states", "--field", "header.nope", *FIND), "Invalid field 'header.nope'"),
    (("topic", "echo", "/x", "no_pkg/msg/Nothing"), "not available"),
    (("node", "info", "/no_such_node"), "Unable to find node '/no_such_node'"),
    (("topic", "frobnicate"), "invalid choice"),
    (("node",), "required"),
])
def test_unknown_names_are_one_line_and_exit_two(suite, args, says):
    result = suite(*args, "--spin-time", "1") if len(args) > 1 and "--spin-time" not in args else suite(*args)
    assert result.returncode == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], result.stderr
    assert lines[0].startswith(f"{args[0]}") and ": error: " in lines[0], lines[0]  # `topic echo: error: …`
