"""arm_container: limb_driver, stiffness_controller and wrench_estimator in one process answer limb
states with setpoints and poses, take parameter updates, keep their own names under per-node remaps,
report one node's bad configuration by its name (exit 2) and stop on SIGINT/SIGTERM with exit 0."""
from __future__ import annotations

import re
import signal
import threading
import time
from pathlib import Path

import pytest

import suite_processes

ROOT = Path(__file__).resolve().parents[2]
CONTROL = ["limb_driver", "stiffness_controller", "wrench_estimator"]
FILES = [ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
         ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml",
         ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml"]


@pytest.fixture
def group(ros_domain, tmp_path):
    processes = suite_processes.ProcessGroup(ros_domain, tmp_path / "logs")
    yield processes
    processes.stop_all()


def _counter(node, msg_type, topic):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    count = [0]
    node.create_subscription(msg_type, topic, lambda _m: count.__setitem__(0, count[0] + 1),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE), raw=True)
    return count


def _set(ros_node, target: str, name: str, value):
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros_node.node, target)
    assert client.wait_for_services(timeout_sec=20.0), f"{target} has no parameter services"
    done = threading.Event()
    future = client.set_parameters([Parameter(name, value=value)])
    future.add_done_callback(lambda _f: done.set())
    assert done.wait(10.0), f"{target} did not answer"
    return future.result().results[0]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_composed_control_loop_runs_answers_parameters_and_stops_cleanly(group, ros_node, sig):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    proc = group.start_container(CONTROL, param_files=FILES)
    states = _counter(ros_node.node, JointState, "limb_states")
    setpoints = _counter(ros_node.node, JointState, "actuator_setpoints")
    poses = _counter(ros_node.node, PoseStamped, "ee_pose")
    assert ros_node.wait_for(lambda: min(states[0], setpoints[0], poses[0]) > 500, 40.0), (
        f"limb_states {states[0]}, actuator_setpoints {setpoints[0]}, ee_pose {poses[0]}\n{proc.output()[-2000:]}")
    names = {name for name, _ns in ros_node.node.get_node_names_and_namespaces()}
    assert set(CONTROL) <= names, names

    result = _set(ros_node, "/stiffness_controller", "stiffness_ramp_time", 0.3)
    assert result.successful, result.reason
    assert _set(ros_node, "/limb_driver", "environment.mode", "clamped").successful
    # the driver's and wrench_estimator's set_parameters are taken in the loop's slack: answered as rclpy's
    refused = _set(ros_node, "/limb_driver", "environment.mode", "no_such_mode")
    assert not refused.successful and "no_such_mode" in refused.reason, refused.reason
    refused = _set(ros_node, "/wrench_estimator", "batch_period", 0.0)
    assert not refused.successful and "read-only" in refused.reason, refused.reason
    refused = _set(ros_node, "/stiffness_controller", "stiffness_ramp_time", -1.0)
    assert not refused.successful and "stiffness_ramp_time" in refused.reason
    seen = setpoints[0]
    assert ros_node.wait_for(lambda: setpoints[0] > seen + 500, 10.0), "the loop stopped after the updates"

    proc.popen.send_signal(sig)
    assert proc.popen.wait(20.0) == 0, proc.output()[-3000:]
    assert "Traceback" not in proc.output()


def test_one_nodes_bad_configuration_is_reported_by_its_name(group):
    proc = group.start_container(CONTROL, param_files=FILES,
                                 params={"stiffness_controller": {"stiffness_ramp_time": -1.0}})
    assert proc.popen.wait(60.0) == 2, proc.output()[-3000:]
    text = proc.output()
    assert "stiffness_controller: configuration error: parameter stiffness_ramp_time = -1.0" in text, text
    assert "Traceback" not in text


def test_node_specific_remaps_rename_and_move_one_node_only(group, ros_node):
    proc = group.start_container(CONTROL, param_files=FILES, ros_args=[
        "-r", "limb_driver:__node:=driver", "-r", "wrench_estimator:__ns:=/observer"])

    def graph():
        return set(ros_node.node.get_node_names_and_namespaces())
    expected = {("driver", "/"), ("stiffness_controller", "/"), ("wrench_estimator", "/observer")}
    assert ros_node.wait_for(lambda: expected <= graph(), 40.0), (graph(), proc.output()[-2000:])
    assert ("limb_driver", "/") not in graph()


def _environment_of(pid: int) -> dict[str, str]:
    raw = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    return dict(item.decode(errors="replace").split("=", 1) for item in raw if b"=" in item)


# dds.asyn.* senders (one for the built-in endpoints, one more once its writers publish
# asynchronously), dds.shm.PORT / dds.udp.PORT listeners, dds.shm.wdog, dds.ev.*
_fastdds_threads = suite_processes.fastdds_threads
_shared_memory_listeners = suite_processes.shared_memory_listeners


def test_the_udp_loopback_profile_leaves_a_process_no_shared_memory_port(group, ros_node, monkeypatch):
    """config/fastdds_udp_loopback.xml as FASTRTPS_DEFAULT_PROFILES_FILE is honoured under
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (where rmw_fastrtps replaces a profile's transports): the
    process has no dds.shm.PORT listener, and it still talks to other processes: this test gets its
    setpoints, and its parameter service answers (the request can only have come over UDP)."""
    from sensor_msgs.msg import JointState

    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    plain = group.start_container(CONTROL[:2], param_files=FILES[:2], name="plain")
    profiled = group.start_container(CONTROL[:2], param_files=FILES[:2], name="profiled", ros_args=[
        "-r", "__ns:=/profiled"], environment=(("FASTRTPS_DEFAULT_PROFILES_FILE",
                                               str(suite_processes.udp_loopback_profile())),))
    setpoints = _counter(ros_node.node, JointState, "/profiled/actuator_setpoints")
    assert ros_node.wait_for(lambda: setpoints[0] > 50, 40.0), group.report()
    assert _shared_memory_listeners(profiled.popen.pid) == [], _fastdds_threads(profiled.popen.pid)
    assert _shared_memory_listeners(plain.popen.pid) != [], _fastdds_threads(plain.popen.pid)
    assert any(name.startswith("dds.udp.") for name in _fastdds_threads(profiled.popen.pid))
    assert _set(ros_node, "/profiled/stiffness_controller", "stiffness_ramp_time", 0.3).successful


def test_udp_observers_have_no_shared_memory_port_and_the_container_keeps_its_own(ros_domain, tmp_path, ros_node,
                                                                                  monkeypatch):
    """Observer transport "udp": stiffness_estimator, arm_markers and the recorder run on the UDP-loopback
    profile (no dds.shm.PORT listener), the container keeps its shared-memory listeners, and the
    observers still receive the loop's topics (estimates come, the recorder's bag fills)."""
    from compliant_arm_control.suite_layout import simulated_arm_nodes
    from compliant_arm_msgs.msg import StiffnessEstimate

    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    udp = suite_processes.ProcessGroup(ros_domain, tmp_path / "logs", observer_transport="udp")
    try:
        procs = udp.start_layout(simulated_arm_nodes(), compose=True)
        procs.append(udp.start("recorder", "-o", str(tmp_path / "bag"), ros_args=False))
        estimates = _counter(ros_node.node, StiffnessEstimate, "stiffness_estimate")
        assert ros_node.wait_for(lambda: estimates[0] > 5 and "recorder" in {
            n for n, _ in ros_node.node.get_node_names_and_namespaces()}, 40.0), udp.report()
        profile = str(suite_processes.udp_loopback_profile())
        given = {p.name: _environment_of(p.popen.pid).get("FASTRTPS_DEFAULT_PROFILES_FILE") for p in procs}
        assert given == {"arm_container": None, "stiffness_estimator": profile, "arm_markers": profile,
                         "recorder": profile}
        listeners = {p.name: suite_processes.shared_memory_listeners(p.popen.pid) for p in procs}
        assert listeners["arm_container"] != [] and all(
            listeners[n] == [] for n in ("stiffness_estimator", "arm_markers", "recorder")), listeners
        recorder = procs[-1]
        # a UDP reader is matched later than the node appears: record 1.5 s from its first limb state on
        assert ros_node.wait_for(lambda: "recording /limb_states" in recorder.output(), 20.0), recorder.output()
        time.sleep(1.5)
        assert udp.stop(recorder) == 0, recorder.output()
        recorded = re.search(r"^\s+\S*limb_states: (\d+) \(", recorder.output(), re.M)
        assert recorded and int(recorded.group(1)) > 1000, recorder.output()  # > 1 s of the 1 kHz loop
    finally:
        udp.stop_all()


def test_the_runner_starts_the_composed_simulated_layout(group, ros_node, monkeypatch):
    """suite_layout.processes(compose=True) through the process runner: the container and the two
    observers, all five nodes, the estimate fed by the container's limb_states; the container (only)
    publishes asynchronously where it gets its real-time priority, its sends done by one more Fast DDS
    thread (at normal priority, as `ros2 run` would start it: synchronously)."""
    from compliant_arm_control.suite_layout import simulated_arm_nodes
    from compliant_arm_msgs.msg import StiffnessEstimate

    monkeypatch.delenv("RMW_FASTRTPS_PUBLICATION_MODE", raising=False)  # the layout's own setting applies
    procs = group.start_layout(simulated_arm_nodes(), compose=True,
                               params={"stiffness_controller": {"stiffness_ramp_time": 0.2}})
    assert [p.name for p in procs] == ["arm_container", "stiffness_estimator", "arm_markers"]
    estimates = _counter(ros_node.node, StiffnessEstimate, "stiffness_estimate")
    names = {"limb_driver", "stiffness_controller", "wrench_estimator", "stiffness_estimator", "arm_markers"}
    assert ros_node.wait_for(
        lambda: names <= {n for n, _ in ros_node.node.get_node_names_and_namespaces()} and estimates[0] > 5, 40.0), \
        group.report()
    container, estimator = procs[0].popen.pid, procs[1].popen.pid
    real_time = suite_processes.scheduling_of(container).startswith("SCHED_FIFO")
    assert real_time == suite_processes.real_time_permitted()
    assert _environment_of(container).get("RMW_FASTRTPS_PUBLICATION_MODE") == ("ASYNCHRONOUS" if real_time else None)
    assert "RMW_FASTRTPS_PUBLICATION_MODE" not in _environment_of(estimator)
    senders = [sum(n.startswith("dds.asyn") for n in _fastdds_threads(pid)) for pid in (container, estimator)]
    assert senders == [2 if real_time else 1, 1], [_fastdds_threads(pid) for pid in (container, estimator)]
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros_node.node, "/stiffness_controller")
    assert client.wait_for_services(timeout_sec=10.0)
    done = threading.Event()
    future = client.get_parameters(["stiffness_ramp_time"])
    future.add_done_callback(lambda _f: done.set())
    assert done.wait(10.0) and future.result().values[0].double_value == 0.2  # the override reached its node
    for proc in procs:
        proc.popen.send_signal(signal.SIGINT)
    assert [p.popen.wait(20.0) for p in procs] == [0, 0, 0], group.report()
