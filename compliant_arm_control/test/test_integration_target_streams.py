"""Driving the arm by topics, from outside as a user would: target_pose, target_wrench, stiffness_command.

limb_driver (free environment unless a test changes it) + stiffness_controller (+ wrench_estimator for
ee_wrench) as separate processes; this test's node publishes on the controller's topics and reads the
simulator's ground truth `sim/ee_pose`, `controller_status`, `/diagnostics` and the parameters.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from suite_processes import node_config_files

HOME = np.array([0.254, 0.508, 0.0])
POSE_TOLERANCE = (0.3e-3, 2e-3)  # [m], [rad] after settling
SETTLE_WINDOW = 0.3  # [s] of sim/ee_pose (100 Hz) that must all be within tolerance
SETTLE_TIMEOUT = 8.0  # [s]
# The controller starts softer than the motors-still stiffness: that one sits exactly on the springs'
# limit k_ii = K_act at home, and a few micrometres away the controller's re-check of K (which every
# home_pose, preload or mode change runs) refuses it.
START_K = 0.8 * np.array(default_parameters(ArmConfig.default())["cartesian_stiffness"])


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


class ArmProbe:
    """Publishers on the controller's streamed topics and the latest of what the suite reports."""

    def __init__(self, ros_node):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rclpy.parameter_client import AsyncParameterClient

        from compliant_arm_msgs.msg import CartesianStiffness, ControllerStatus

        node = self.node = ros_node.node
        self.ros_node = ros_node
        self.lock = threading.Lock()
        self.truth: deque = deque(maxlen=500)  # (receive time, x, y, theta) of sim/ee_pose
        self.wrench: deque = deque(maxlen=500)  # (receive time, fx, fy, mz) of ee_wrench
        self.status = None
        self.diagnostics = {}
        node.create_subscription(PoseStamped, "sim/ee_pose", self._on_truth, 50)
        node.create_subscription(ControllerStatus, "controller_status", self._on_status, 10)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.pose_pub = node.create_publisher(PoseStamped, "target_pose", 10)
        self.wrench_pub = node.create_publisher(WrenchStamped, "target_wrench", 10)
        self.command_pub = node.create_publisher(CartesianStiffness, "stiffness_command", 10)
        self.external_pub = node.create_publisher(WrenchStamped, "sim/external_wrench", 10)
        self.controller = AsyncParameterClient(node, "stiffness_controller")
        self.driver = AsyncParameterClient(node, "limb_driver")

    def _on_truth(self, msg):
        p = msg.pose.position
        with self.lock:
            self.truth.append((time.monotonic(), p.x, p.y, _yaw(msg.pose.orientation)))

    def _on_wrench(self, msg):
        w = msg.wrench
        with self.lock:
            self.wrench.append((time.monotonic(), w.force.x, w.force.y, w.torque.z))

    def _on_status(self, msg):
        self.status = msg

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if "stiffness control" in status.name:
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    # ---- publishing ---------------------------------------------------------------------------
    def _header(self, msg, frame: str):
        msg.header.frame_id = frame
        msg.header.stamp = self.node.get_clock().now().to_msg()

    def send_pose(self, pose, frame: str = "arm_base") -> None:
        from geometry_msgs.msg import PoseStamped

        msg = PoseStamped()
        self._header(msg, frame)
        msg.pose.position.x, msg.pose.position.y = float(pose[0]), float(pose[1])
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(pose[2] / 2.0), math.cos(pose[2] / 2.0)
        self.pose_pub.publish(msg)

    def _wrench_msg(self, w, frame: str = "arm_base"):
        from geometry_msgs.msg import WrenchStamped

        msg = WrenchStamped()
        self._header(msg, frame)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = (float(v) for v in w)
        return msg

    def send_wrench(self, w, frame: str = "arm_base") -> None:
        self.wrench_pub.publish(self._wrench_msg(w, frame))

    def apply_external(self, start, target, ramp: float = 1.0) -> None:
        """sim/external_wrench from `start` to `target` along a raised cosine (the arm rings otherwise)."""
        t0 = time.monotonic()
        while True:
            s = min((time.monotonic() - t0) / ramp, 1.0)
            w = np.asarray(start) + (np.asarray(target) - np.asarray(start)) * 0.5 * (1.0 - math.cos(math.pi * s))
            self.external_pub.publish(self._wrench_msg(w))
            if s >= 1.0:
                return
            time.sleep(0.005)

    def send_stiffness(self, K, frame: str = "arm_base") -> None:
        from compliant_arm_msgs.msg import CartesianStiffness

        msg = CartesianStiffness()
        self._header(msg, frame)
        msg.stiffness = [float(v) for v in np.ravel(K)]
        self.command_pub.publish(msg)

    # ---- reading ------------------------------------------------------------------------------
    def wait(self, predicate, timeout: float, what: str) -> None:
        assert self.ros_node.wait_for(predicate, timeout), f"timed out after {timeout} s waiting for {what}"

    def rest_pose(self, near=None, tol=None) -> np.ndarray:
        """Mean sim/ee_pose over the first SETTLE_WINDOW, from now on, in which it stays within `tol`
        of `near` (or, without `near`, within 50 µm / 100 µrad of its own mean: at rest; the encoders'
        5 µm steps and the 9 mN force steps they imply dither a soft axis by tens of µm)."""
        tol = np.array([tol[0], tol[0], tol[1]]) if tol is not None else np.array([5e-5, 5e-5, 1e-4])
        t_from = time.monotonic()
        deadline = t_from + SETTLE_TIMEOUT
        rows = np.empty((0, 3))
        while time.monotonic() < deadline:
            time.sleep(0.05)
            with self.lock:
                rows = np.array([r[1:] for r in self.truth if r[0] >= max(t_from, time.monotonic() - SETTLE_WINDOW)])
            if len(rows) < 0.8 * SETTLE_WINDOW * 100 or time.monotonic() - t_from < SETTLE_WINDOW:
                continue
            centre = np.asarray(near) if near is not None else rows.mean(axis=0)
            if np.all(np.abs(rows - centre) <= tol):
                return rows.mean(axis=0)
        raise AssertionError(f"sim/ee_pose did not settle {'at ' + str(near) if near is not None else ''} "
                             f"within {SETTLE_TIMEOUT} s: {len(rows)} poses in the last {SETTLE_WINDOW} s, last "
                             f"{rows[-1] if len(rows) else None}, spread {np.ptp(rows, axis=0) if len(rows) else None}; "
                             f"{self.streams()}")

    def streams(self) -> str:
        s = self.status
        return "; ".join(f"{t}: {getattr(s, t + '_accepted')} accepted, {getattr(s, t + '_refused')} refused "
                         f"({getattr(s, t + '_last_refusal')!r})" for t in ("target_pose", "target_wrench",
                                                                             "stiffness_command")
                         ) + f"; equilibrium {list(s.equilibrium_pose)}, mode {s.mode}"

    def mean_wrench(self, seconds: float = 0.3) -> np.ndarray:
        """Mean ee_wrench over `seconds` (subscribed only meanwhile: 1 kHz would starve this executor)."""
        from geometry_msgs.msg import WrenchStamped

        sub = self.node.create_subscription(WrenchStamped, "ee_wrench", self._on_wrench, 200)
        time.sleep(0.2)
        t0 = time.monotonic()
        time.sleep(seconds)
        self.node.destroy_subscription(sub)
        with self.lock:
            rows = np.array([r[1:] for r in self.wrench if r[0] >= t0])
        assert len(rows) > 10, f"only {len(rows)} ee_wrench samples in {seconds} s"
        return rows.mean(axis=0)

    def set(self, client, **values) -> None:
        from rclpy.parameter import Parameter

        future = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
        self.wait(future.done, 10.0, f"the parameter service ({list(values)})")
        for r in future.result().results:
            assert r.successful, r.reason

    def get(self, client, name):
        future = client.get_parameters([name])
        self.wait(future.done, 10.0, f"get {name}")
        return future.result().values[0]


@pytest.fixture
def probe(launch, ros_node, request):
    executables = ["limb_driver", "stiffness_controller"] + list(getattr(request, "param", []))
    own = {"stiffness_controller": {"cartesian_stiffness": [float(v) for v in START_K]}}
    processes = [launch(name, param_files=node_config_files(name), params=own.get(name)) for name in executables]
    probe = ArmProbe(ros_node)
    probe.wait(lambda: probe.status is not None and probe.status.cycles > 200 and len(probe.truth) > 20
               and probe.pose_pub.get_subscription_count() >= 1, 40.0,
               "the suite: " + ", ".join(f"{p.name} alive={p.alive()}" for p in processes))
    assert probe.controller.wait_for_services(timeout_sec=10.0)
    assert probe.driver.wait_for_services(timeout_sec=10.0)
    probe.processes = processes
    yield probe
    assert all(p.alive() for p in processes), "a node died"


def _stream(probe, pose, seconds: float, rate: float = 100.0) -> None:
    """Publish `pose` on target_pose at `rate` for `seconds` (a stream, as an application sends it)."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        probe.send_pose(pose)
        time.sleep(1.0 / rate)


def test_a_stream_of_target_poses_moves_the_arm_to_each_target(probe):
    targets = [HOME + [0.005, 0.0, 0.0], HOME + [0.0, -0.004, 0.02], HOME + [-0.003, 0.003, -0.01]]
    report = []
    for target in targets:
        _stream(probe, target, 0.5)  # then the stream stops: the last accepted target stays in force
        reached = probe.rest_pose(near=target, tol=POSE_TOLERANCE)
        report.append(f"target {target}: at rest {reached}, off by {reached - target}")
    print("\n".join(report))
    s = probe.status
    assert s.target_pose_refused == 0 and s.target_pose_accepted >= 3 * 20
    assert list(s.equilibrium_pose) == pytest.approx(list(targets[-1]), abs=1e-12)


def test_a_1khz_stream_is_validated_at_most_at_100hz_and_ends_at_its_last_target(probe):
    n, t0 = 500, time.monotonic()
    for i in range(n):  # a 2 mm sweep in x, one message a millisecond
        probe.send_pose(HOME + [0.002 * i / (n - 1), 0.0, 0.0])
        time.sleep(max(0.0, t0 + (i + 1) * 1e-3 - time.monotonic()))
    elapsed = time.monotonic() - t0
    last = HOME + [0.002, 0.0, 0.0]
    # the newest message always arrives (a busy reader's queue, depth 10, drops the oldest), so the stream
    # ends at its last target; every message that arrived is validated or counted as superseded
    probe.wait(lambda: np.allclose(probe.status.target_pose, last, rtol=0.0, atol=1e-12), 5.0,
               f"the last target {last}; {probe.streams()}")
    s = probe.status
    assert s.target_pose_refused == 0 and s.target_pose_superseded > 0 and _counted(s) <= n
    assert s.target_pose_accepted <= elapsed / 0.01 + 3, f"{s.target_pose_accepted} validations in {elapsed:.2f} s"
    probe.rest_pose(near=last, tol=POSE_TOLERANCE)


def test_a_target_in_another_frame_or_out_of_reach_moves_nothing_and_is_reported(probe):
    start = probe.rest_pose()
    probe.send_pose(HOME + [0.004, 0.0, 0.0], frame="world")
    probe.wait(lambda: probe.status.target_pose_refused == 1, 5.0, "the refusal of a target in 'world'")
    assert "'world'" in probe.status.target_pose_last_refusal
    probe.send_pose(HOME + [0.0, 0.08, 0.0])  # 80 mm up: limbs 1 and 3 would need 80 mm of a 50 mm stroke
    probe.wait(lambda: probe.status.target_pose_refused == 2, 5.0, "the refusal of an unreachable target")
    assert "stroke" in probe.status.target_pose_last_refusal
    after = probe.rest_pose()
    assert np.all(np.abs(after - start) <= [5e-5, 5e-5, 1e-4]), f"the arm moved from {start} to {after}"
    assert probe.status.target_pose_accepted == 0
    assert list(probe.status.equilibrium_pose) == pytest.approx(list(HOME))
    probe.wait(lambda: probe.diagnostics.get("target_pose.refused") == "2", 5.0, "/diagnostics to report it")
    assert "stroke" in probe.diagnostics["target_pose.last_refusal"]


def test_stiffness_command_holds_k_and_the_parameter_shows_it(probe):
    K = TABLE1[0].desired  # the paper's experiment 1, SI
    probe.send_stiffness(K)
    probe.wait(lambda: probe.status.stiffness_command_accepted == 1, 5.0, "the command to be accepted")
    shown = probe.get(probe.controller, "cartesian_stiffness").double_array_value
    assert list(shown) == pytest.approx(list(np.ravel(K)), rel=1e-12)
    time.sleep(0.6)  # the 0.5 s ramp into K
    rest = probe.rest_pose()
    dw = np.diag(K) * [0.003, 0.003, 0.015] * [1.0, -1.0, 1.0]  # about 3 mm / 15 mrad per axis
    probe.apply_external(np.zeros(3), dw)
    dx = probe.rest_pose() - rest
    expected = np.linalg.solve(K, dw)
    error = math.sqrt((dx - expected) @ K @ (dx - expected)) / math.sqrt(expected @ K @ expected)
    print(f"ΔW {dw}: ΔX {dx}, K⁻¹ΔW {expected}, error {100 * error:.2f} %")
    assert error <= 0.03

    asymmetric = np.array(K, dtype=float)
    asymmetric[0, 1] = 50.0
    probe.send_stiffness(asymmetric)
    probe.wait(lambda: probe.status.stiffness_command_refused == 1, 5.0, "the refusal of an asymmetric K")
    assert "symmetric" in probe.status.stiffness_command_last_refusal
    shown = probe.get(probe.controller, "cartesian_stiffness").double_array_value
    assert list(shown) == pytest.approx(list(np.ravel(K)), rel=1e-12)
    assert list(probe.status.target_stiffness) == pytest.approx(list(np.ravel(K)), rel=1e-12)


@pytest.mark.parametrize("probe", [["wrench_estimator"]], indirect=True)
def test_target_wrench_in_force_mode_moves_the_free_arm_and_loads_the_clamp(probe):
    K = np.reshape(probe.status.target_stiffness, (3, 3))
    W = np.array([5.0, -10.0, 0.5])
    probe.set(probe.controller, mode="force")
    rest = probe.rest_pose()
    probe.send_wrench(W)
    dx = probe.rest_pose() - rest
    expected = np.linalg.solve(K, W)
    error = math.sqrt((dx - expected) @ K @ (dx - expected)) / math.sqrt(expected @ K @ expected)
    print(f"W {W}: free ΔX {dx}, K⁻¹W {expected}, error {100 * error:.2f} %")
    assert error <= 0.05

    probe.send_wrench(np.zeros(3))
    probe.rest_pose(near=rest, tol=(1e-4, 2e-4))
    probe.set(probe.driver, **{"clamp.use_current_pose": False, "clamp.pose": [float(v) for v in HOME],
                               "environment.mode": "clamped"})
    time.sleep(0.5)
    probe.send_wrench(W)
    probe.wait(lambda: np.allclose(probe.status.preload_wrench, W), 5.0, "the 50 N/s ramp to W")
    deadline = time.monotonic() + SETTLE_TIMEOUT  # then the servos and the estimator settle (slower under load)
    measured = probe.mean_wrench()
    while not np.all(np.abs(measured + W) <= 0.03 * np.abs(W)) and time.monotonic() < deadline:
        measured = probe.mean_wrench()
    print(f"clamped: ee_wrench {measured}, -W {-W}")
    assert np.all(np.abs(measured + W) <= 0.03 * np.abs(W)), f"ee_wrench {measured}, expected {-W} within 3 %"
    assert probe.status.target_wrench_accepted == 3 and probe.status.target_wrench_refused == 0


_hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.01, 0.01),
                     st.sampled_from([0.0, 1e308, -1e308, math.nan, math.inf]))
_frames = st.sampled_from(["arm_base", "arm_base", "", "world", "arm_base/"])
_stamps = st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(0, 999_999_999))
_messages = st.tuples(st.sampled_from(["pose", "wrench", "stiffness"]), _frames, _stamps,
                      st.lists(_hostile, min_size=9, max_size=9), st.lists(_hostile, min_size=7, max_size=7))


def _publish_hostile(probe, kind, frame, stamp, a, b) -> None:
    from geometry_msgs.msg import PoseStamped, WrenchStamped

    from compliant_arm_msgs.msg import CartesianStiffness

    msg = {"pose": PoseStamped, "wrench": WrenchStamped, "stiffness": CartesianStiffness}[kind]()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    if kind == "pose":
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = HOME[0] + a[0], HOME[1] + a[1], a[2]
        q.x, q.y, q.z, q.w = a[3], a[4], a[5], 1.0 + a[6]
        probe.pose_pub.publish(msg)
    elif kind == "wrench":
        f, m = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z, m.x, m.y, m.z = (100.0 * v for v in a[:6])
        probe.wrench_pub.publish(msg)
    else:
        K = START_K.reshape(3, 3) * (1.0 + np.reshape(a, (3, 3)))
        msg.stiffness = [float(v) for v in K.ravel()]
        msg.preload_wrench = [float(v) for v in b[:3]]
        msg.home_pose = [0.0, 0.0, 0.0] if b[6] >= 0 else [float(HOME[i] + b[3 + i]) for i in range(3)]
        probe.command_pub.publish(msg)


def _counted(status) -> int:
    return sum(getattr(status, f"{t}_{k}") for t in ("target_pose", "target_wrench", "stiffness_command")
               for k in ("accepted", "refused", "superseded"))


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(batch=st.lists(_messages, min_size=1, max_size=8))
def test_hostile_streamed_messages_are_each_counted_and_nothing_dies(probe, batch):
    before = _counted(probe.status)
    for message in batch:
        _publish_hostile(probe, *message)
    probe.wait(lambda: _counted(probe.status) >= before + len(batch), 10.0,
               f"{len(batch)} messages to be counted (from {before}); {probe.streams()}")
    assert _counted(probe.status) == before + len(batch)
    assert all(p.alive() for p in probe.processes), "a node died"
    shown = probe.get(probe.controller, "cartesian_stiffness").double_array_value
    assert list(shown) == pytest.approx(list(probe.status.target_stiffness), rel=1e-12)
    assert np.all(np.isfinite(probe.status.equilibrium_pose)) and np.all(np.isfinite(probe.status.target_wrench))
