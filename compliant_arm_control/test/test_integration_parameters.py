"""stiffness_controller as a separate process, driven by limb_driver: runtime K updates through the
standard parameter services, refused updates, an update flood, stale input and a restart.

- A refused update changes nothing: the parameter read back, the status and the setpoints stay as they
  were (the arm is clamped off home, so the setpoints depend on K and are otherwise constant).
- 100 valid updates per second for 5 s: all answered and accepted, the loop never stale, the last K in
  force (the loop real-time, a core each; the throughput figure is benchmarks/bench_parameter_updates.py).
- impossible home poses and the "scale K by at most X" claim.
- limb_driver stopped: the controller holds the last setpoint and reports ERROR on /diagnostics.
- controller restarted mid-run: it starts from the actuators' present position, so they do not jump.
"""
from __future__ import annotations

import math
import signal
import struct
import threading
import time

import numpy as np
import pytest

import suite_processes
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import ArmConfig
from suite_processes import node_config_files

K2 = [float(v) for v in TABLE1[1].desired.ravel()]  # Table 1 experiment 2, SI
K3 = [float(v) for v in TABLE1[2].desired.ravel()]
LIMBS = ArmConfig.default().limbs  # = config/arm.yaml, which every process reads
# Clamped 3 mm / 3 mm / 0.01 rad off home: there the setpoints depend on K (eq 47) and are constant.
CLAMP_POSE = [0.257, 0.505, 0.01]


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _raw_stamp(raw: bytes) -> int:
    """Header stamp of a serialized (CDR, little-endian) stamped message: sec, nanosec after 4 bytes."""
    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


class Suite:
    """The test's view of the running processes: recorded topics and the controller's parameters.

    The 1 kHz topics are taken raw (stamp parsed, message decoded only when a test needs it) into a
    deep reader history, so this Python executor lagging behind does not lose or reorder samples;
    tests select samples by stamp (the limb state a setpoint answers), never by arrival time.
    """

    def __init__(self, launch, ros_node, record_limbs: bool = True):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_parameters
        from sensor_msgs.msg import JointState

        from compliant_arm_msgs.msg import ControllerStatus

        self.launch, self.ros = launch, ros_node
        node = ros_node.node
        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.lock = threading.RLock()
        self.states: dict[int, bytes] = {}  # limb_states by stamp
        self.setpoints: list[tuple[int, bytes]] = []  # actuator_setpoints (stamp, raw) in arrival order
        self.status: list = []
        self.diagnostics: list = []  # stiffness_controller's DiagnosticStatus
        self.driver_counts: list[tuple[int, dict]] = []  # limb_driver's (stamp, values) on /diagnostics
        if record_limbs:
            node.create_subscription(JointState, "limb_states", self._on_state, deep, raw=True)
            node.create_subscription(JointState, "actuator_setpoints", self._on_setpoint, deep, raw=True)
        node.create_subscription(ControllerStatus, "controller_status", self._on_status, 100)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
        # depth 1000 (as the parameter services themselves): answers to a flood wait for this executor
        self.params = AsyncParameterClient(node, "stiffness_controller", qos_profile=qos_profile_parameters)
        self.processes = {}
        self.recording = record_limbs

    def _on_state(self, raw):
        with self.lock:
            self.states[_raw_stamp(raw)] = raw

    def _on_setpoint(self, raw):
        with self.lock:
            self.setpoints.append((_raw_stamp(raw), raw))

    def _on_status(self, msg):
        with self.lock:
            self.status.append(msg)

    def _on_diagnostics(self, msg):
        with self.lock:
            self.diagnostics.extend(s for s in msg.status if s.name.startswith("stiffness_controller"))
            self.driver_counts.extend((_stamp_ns(msg.header), {kv.key: kv.value for kv in s.values})
                                      for s in msg.status if s.name.startswith("limb_driver"))

    def start(self, name: str, scheduling: suite_processes.Scheduling | None = None, **params):
        """`scheduling`: as `ros2 run` starts a node unless given."""
        extra = {} if scheduling is None else {"scheduling": scheduling}
        self.processes[name] = self.launch(name, param_files=node_config_files(name), params=params or None, **extra)
        return self.processes[name]

    def stop(self, name: str) -> None:
        """SIGINT (Ctrl-C) and wait for the exit."""
        proc = self.processes[name].popen
        proc.send_signal(signal.SIGINT)
        proc.wait(10.0)

    def wait_running(self) -> None:
        ok = self.ros.wait_for(lambda: len(self.status) > 5 and self.status[-1].cycles > 300 and (
            not self.recording or (len(self.setpoints) > 300 and len(self.states) > 300)), 40.0)
        assert ok, "no actuator_setpoints: " + ", ".join(f"{n} alive={p.alive()}" for n, p in self.processes.items())
        assert self.params.wait_for_services(timeout_sec=10.0)

    def drained(self, quiet: float = 0.3, timeout: float = 10.0) -> None:
        """Wait until no setpoint has arrived for `quiet` seconds (this executor has caught up)."""
        def settled():
            n = len(self.setpoints)
            time.sleep(quiet)
            return len(self.setpoints) == n
        assert suite_processes.wait_until(settled, timeout), "actuator_setpoints kept arriving"

    def set(self, name: str, value):
        """(successful, reason) of one set_parameters call."""
        from rclpy.parameter import Parameter

        future = self.params.set_parameters([Parameter(name, value=value)])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        result = future.result().results[0]
        return result.successful, result.reason

    def get(self, name: str):
        future = self.params.get_parameters([name])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        return list(future.result().values[0].double_array_value)

    def get_value(self, name: str):
        """The parameter's value as Python (any type)."""
        from rclpy.parameter import parameter_value_to_python

        future = self.params.get_parameters([name])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        value = parameter_value_to_python(future.result().values[0])
        return list(value) if not isinstance(value, (str, bool, int, float)) else value

    def setpoints_flowing(self, timeout: float = 5.0) -> bool:
        """More than 100 new actuator_setpoints arrive within `timeout` (the loop is running)."""
        with self.lock:
            n = len(self.setpoints)
        return self.ros.wait_for(lambda: len(self.setpoints) > n + 100, timeout)

    def driver_counts_after(self, wall_ns: int) -> dict:
        """limb_driver's first /diagnostics values stamped after `wall_ns` (waits for them)."""
        def find():
            with self.lock:
                return next((v for stamp, v in self.driver_counts if stamp > wall_ns), None)
        assert self.ros.wait_for(lambda: find() is not None, 10.0), "no /diagnostics from limb_driver"
        return find()

    def status_after(self, wall_ns: int):
        """The first controller_status stamped after `wall_ns` (waits for it)."""
        def find():
            with self.lock:
                return next((m for m in self.status if _stamp_ns(m.header) > wall_ns), None)
        assert self.ros.wait_for(lambda: find() is not None, 10.0), "no controller_status"
        return find()


def _joint_state(raw: bytes):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    return deserialize_message(raw, JointState)


@pytest.fixture
def suite(launch, ros_node):
    return Suite(launch, ros_node)


INVALID_UPDATES = [
    ("8 values", K2[:8], "9 values"),
    ("NaN", K2[:4] + [math.nan] + K2[5:], "finite"),
    ("asymmetric", [K2[0], K2[1] + 50.0] + K2[2:], "symmetric"),
    ("indefinite", [175.0, 400.0, 0.0, 400.0, 350.0, 0.0, 0.0, 0.0, 22.6], "positive definite"),
    ("unachievable", [175.0, 0.0, 0.0, 0.0, 35000.0, 0.0, 0.0, 0.0, 22.6], "spring"),
]


def test_refused_updates_leave_stiffness_and_setpoints_unchanged(suite):
    suite.start("limb_driver", **{"environment.mode": "clamped", "clamp.use_current_pose": False,
                                  "clamp.pose": CLAMP_POSE})
    suite.start("stiffness_controller")
    suite.wait_running()
    assert suite.set("cartesian_stiffness", K2) == (True, "")
    time.sleep(1.0)  # the 0.5 s ramp into K2
    before = suite.status_after(time.time_ns())
    assert list(before.applied_stiffness) == K2

    for what, value, words in INVALID_UPDATES:
        ok, reason = suite.set("cartesian_stiffness", value)
        assert not ok, f"{what} update was accepted"
        assert words in reason, f"{what}: reason {reason!r} does not say {words!r}"

    assert suite.get("cartesian_stiffness") == K2
    after = suite.status_after(time.time_ns() + 200_000_000)
    assert list(after.target_stiffness) == K2 and list(after.applied_stiffness) == K2
    assert after.cycles > before.cycles + 100
    with suite.lock:
        between = [m for m in suite.status if _stamp_ns(before.header) <= _stamp_ns(m.header) <= _stamp_ns(after.header)]
    stale = [m for m in between if m.input_stale]
    assert not stale, f"the loop stalled meanwhile (a restart blends the setpoints anew): {stale[0].fault}"
    # the arm is clamped, so unchanged K means bit-identical setpoints
    assert list(after.actuator_setpoints) == list(before.actuator_setpoints)

    # ... and they do depend on K: an accepted update moves them
    assert suite.set("cartesian_stiffness", K3) == (True, "")
    moved = suite.status_after(time.time_ns() + 1_000_000_000)
    assert np.abs(np.subtract(moved.actuator_setpoints, before.actuator_setpoints)).max() > 1e-4


# The sequences of issue 12 that killed the controller (numpy LinAlgError in the set-parameters
# callback) or were refused for the wrong reason: (name, value, accepted, words of the reason).
CRASH_SEQUENCE = [
    ("mode", "passive", True, ""),
    ("home_pose", [0.0, 0.0, 0.0], False, "singular"),
    ("joint_stiffness", [1.0, 2.0], False, "exactly 3 values"),
    ("home_pose", [0.0, 0.0, 0.0], False, "singular"),
    ("mode", "cartesian_stiffness", True, ""),
    ("home_pose", [10.0, 10.0, 0.0], False, "outside its stroke"),
    ("home_pose", [0.254, 0.508, 3.0], False, "outside its stroke"),
    ("home_pose", [0.0, 0.0, 0.0], False, "singular"),
]


def test_impossible_home_poses_are_refused_for_their_real_reason_and_the_loop_runs_on(suite):
    suite.start("limb_driver")
    controller = suite.start("stiffness_controller")
    suite.wait_running()
    for name, value, accepted, words in CRASH_SEQUENCE:
        before = suite.get_value(name)
        ok, reason = suite.set(name, value)
        assert ok == accepted, f"{name} = {value}: {reason}"
        if not accepted:
            assert words in reason and "K_act" not in reason, f"{name} = {value}: {reason}"
            assert suite.get_value(name) == before
        assert controller.alive(), controller.output()[-3000:]
    assert suite.setpoints_flowing(), "actuator_setpoints stopped"
    assert "Traceback" not in controller.output() and "bug in the parameter update path" not in controller.output()


def test_scale_k_by_at_most_x_holds_over_ros(launch, ros_node):
    """X from the refusal: X K accepted, 1.01 X K refused (no limb_driver: the pose stays home)."""
    import re

    suite = Suite(launch, ros_node, record_limbs=False)
    suite.start("stiffness_controller")
    assert suite.params.wait_for_services(timeout_sec=20.0)
    K = [3.0 * v for v in K2]
    ok, reason = suite.set("cartesian_stiffness", K)
    found = re.search(r"Scale K by at most ([0-9.e+-]+) ", reason)
    assert not ok and found, reason
    x = float(found.group(1))
    assert suite.set("cartesian_stiffness", [1.01 * x * v for v in K])[0] is False
    assert suite.set("cartesian_stiffness", [x * v for v in K]) == (True, "")
    assert suite.get("cartesian_stiffness") == [x * v for v in K]


def _assert_real_time(process, name: str) -> None:
    """The scheduling this test needs: SCHED_FIFO (root or CAP_SYS_NICE), asserted."""
    suite_processes.assert_real_time([process], f"the loop as on a robot set up for it ({name})")


def test_update_flood_is_answered_and_the_loop_never_stalls(launch, ros_node):
    """500 valid updates at 100 per second, alternating Table 1 experiments 2 and 3, into the loop
    running as on a robot set up for it (real-time, a core each): every update is answered and accepted,
    the controller never goes stale, drops nothing, keeps answering limb states, and ends on the last K.
    (How many updates per second the loop takes without a missed cycle: benchmarks/bench_parameter_updates.py.)"""
    from rclpy.parameter import Parameter

    suite = Suite(launch, ros_node, record_limbs=False)
    for name in ("limb_driver", "stiffness_controller"):
        suite.start(name, scheduling=suite_processes.measured_loop_scheduling(name))
        _assert_real_time(suite.processes[name], name)
    suite.wait_running()
    before = suite.driver_counts_after(time.time_ns())
    flood_start = time.time_ns()
    futures = []
    start = time.monotonic()
    for i in range(500):
        while time.monotonic() < start + i / 100.0:
            time.sleep(0.001)
        futures.append(suite.params.set_parameters([Parameter("cartesian_stiffness", value=K2 if i % 2 else K3)]))
    flood_end = time.time_ns()
    after = suite.driver_counts_after(flood_end)
    assert suite.ros.wait_for(lambda: all(f.done() for f in futures), 30.0), (
        f"{sum(not f.done() for f in futures)} of 500 updates unanswered")
    refused = [f.result().results[0].reason for f in futures if not f.result().results[0].successful]
    assert not refused, f"{len(refused)} valid updates refused, e.g. {refused[0]}"

    steps = round((float(after["sim_time"]) - float(before["sim_time"])) * 1000.0)
    answered = int(after["setpoints_received"]) - int(before["setpoints_received"])
    assert steps >= 4500, f"limb_driver published only {steps} limb states over the 5 s flood"
    # the loop kept answering (how close to every state is the benchmark's figure, not a pass mark)
    assert answered >= 0.5 * steps, f"only {answered} of {steps} limb states answered during the flood"
    with suite.lock:
        during = [m for m in suite.status if flood_start <= _stamp_ns(m.header) <= flood_end]
    assert len(during) > 100, f"only {len(during)} controller_status messages during the flood"
    stale = [m for m in during if m.input_stale or m.mode == "hold"]
    assert not stale, f"the controller went stale {len(stale)} times during the flood: {stale[0].fault}"
    last = suite.status_after(time.time_ns() + 700_000_000)  # after the 0.5 s ramp into the last K
    assert list(last.target_stiffness) == K2 and list(last.applied_stiffness) == K2
    assert last.dropped_inputs == 0 and last.mode == "cartesian_stiffness"


def test_stale_input_holds_the_actuators_and_reports_error(suite):
    suite.start("limb_driver")
    suite.start("stiffness_controller")
    suite.wait_running()
    suite.stop("limb_driver")

    def error_reported():
        with suite.lock:
            return any(s.level == b"\x02" and "stale" in s.message for s in suite.diagnostics)

    assert suite.ros.wait_for(error_reported, 5.0), [s.message for s in suite.diagnostics[-3:]]
    with suite.lock:
        # limb_driver stamps on a 1 ms grid; the controller's answers echo those stamps, its hold
        # setpoints carry its clock. The grid, not this process's copy of the states, marks the last
        # state: a process that lags may miss the driver's final states (lost when it exits) but not
        # the controller's answers to them.
        grid = next(iter(suite.states)) % 1_000_000
        on_grid = [s for s, _ in suite.setpoints if s % 1_000_000 == grid]
        last_state = max([*suite.states, *on_grid])

    def hold():
        with suite.lock:
            return [(s, r) for s, r in suite.setpoints if s > last_state and s % 1_000_000 != grid]

    assert suite.ros.wait_for(lambda: len(hold()) >= 5, 5.0), "no hold setpoints while the input is stale"
    with suite.lock:
        answers = {s: r for s, r in suite.setpoints if s % 1_000_000 == grid}
        status = suite.status[-1]
    last_answer = _joint_state(answers[max(answers)]).position
    first_hold = min(s for s, _ in hold())
    # held after the 0.1 s input_timeout, exactly where the actuators were last sent
    assert 0.09e9 < first_hold - last_state < 1.0e9
    assert all(list(_joint_state(r).position) == list(last_answer) for _, r in hold())
    assert status.input_stale and status.mode == "hold"


def _actuator_positions(raw: bytes) -> np.ndarray:
    """Where the actuators are, from one limb state: r = l - d + F / K_act (eq 23 solved for r)."""
    # Sugar & Kumar 2002, eq 23
    msg = _joint_state(raw)
    return np.array(msg.position) - LIMBS.free_length + np.array(msg.effort) / LIMBS.spring_stiffness


def test_controller_restart_moves_the_actuators_without_a_jump(suite):
    """The restart blend is timed by the limb states' stamps, so a controller that stalls meanwhile
    (a loaded machine, the hypervisor) works off its queue without running ahead."""
    from geometry_msgs.msg import WrenchStamped

    # the loop as on a robot set up for it (real-time, a core each): late answers, which limb_driver
    # then applies in a burst, would be a step of the loop's timing, not of the blend
    for name in ("limb_driver", "stiffness_controller"):
        suite.start(name, scheduling=suite_processes.measured_loop_scheduling(name))
        _assert_real_time(suite.processes[name], name)
    suite.wait_running()
    # Load the arm under K2 so the actuators sit away from where the restarted controller's default
    # (motors-still) stiffness wants them: the restart then has a real transfer to make.
    pub = suite.ros.node.create_publisher(WrenchStamped, "sim/external_wrench", 10)
    assert suite.ros.wait_for(lambda: pub.get_subscription_count() >= 1, 10.0)
    assert suite.set("cartesian_stiffness", K2) == (True, "")
    msg = WrenchStamped()
    msg.header.frame_id = "arm_base"
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = 1.5, -5.0, 1.5
    for _ in range(5):
        pub.publish(msg)
        time.sleep(0.5)

    suite.stop("stiffness_controller")
    suite.drained()
    with suite.lock:
        stopped_at = max(suite.states)
        old_last = _joint_state(max(suite.setpoints)[1]).position
    held = _actuator_positions(suite.states[stopped_at])
    assert np.abs(held).max() > 5e-4, f"the load should move the actuators, they are at {held}"
    np.testing.assert_allclose(held, old_last, rtol=0, atol=2e-5)  # the servos hold the last setpoint

    _assert_real_time(suite.start("stiffness_controller", scheduling=suite_processes.measured_loop_scheduling(
        "stiffness_controller")), "stiffness_controller")
    # Judged from the limb states alone (where the actuators are, eq 23), from the first state in which
    # they have left the held position: this process, recording 2 kHz in Python on a loaded machine,
    # lags and may drop messages, so neither its clock nor its copy of the setpoints can anchor the
    # window; a step is judged only between states one 1 ms step apart.
    def moved_at():
        with suite.lock:
            later = sorted(s for s in suite.states if s > stopped_at)
            return next((s for s in later if np.abs(_actuator_positions(suite.states[s]) - held).max() > 2e-5), None)

    assert suite.ros.wait_for(lambda: moved_at() is not None, 40.0), "the restarted controller moves nothing"
    start = moved_at() - 50_000_000
    end = start + 850_000_000
    assert suite.ros.wait_for(lambda: max(suite.states) >= end, 10.0), "limb_states stopped"
    with suite.lock:
        stamps = np.array(sorted(s for s in suite.states if start <= s <= end))
        r = np.array([_actuator_positions(suite.states[s]) for s in stamps])
    consecutive = np.diff(stamps) == 1_000_000
    assert consecutive.sum() > 600, (
        f"this process recorded only {consecutive.sum()} pairs of consecutive limb states of the 0.85 s judged "
        "(too loaded to judge the steps)")
    # The new law (motors-still K about home) wants the actuators elsewhere; the restart blends them
    # there over the 0.5 s ramp, starting from where they are, so no 1 ms sample moves them much: a start
    # at the law itself would run the servos at their 0.25 m/s speed limit (0.25 mm per sample) for many
    # samples; the blend needs about 15 µm per sample here, plus a few encoder steps (5.08 µm).
    change = np.abs(r[-1] - r[0]).max()
    steps = np.abs(np.diff(r, axis=0)).max(axis=1)[consecutive]
    assert change > 5e-4, f"the actuators moved only {change} m after the restart"
    assert steps.max() < 1e-4, f"actuators jumped {steps.max()} m in one sample ({change} m in all)"
