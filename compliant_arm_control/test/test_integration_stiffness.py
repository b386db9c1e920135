"""The paper's claim, measured over ROS: limb_driver (free mode) + wrench_estimator + stiffness_controller
as separate processes hold each desired K of Table 1, i.e. a step of external wrench ΔW on
`sim/external_wrench` moves the end effector by ΔX = K⁻¹ΔW (Sugar & Kumar 2002, eq 33, sec 4).

One process group serves all three matrices: K is changed at runtime through the parameter service,
as a user would. ΔX comes from the simulator's ground truth `sim/ee_pose`; the wrench_estimator's
`ee_pose` / `ee_wrench` are checked against that ground truth and the applied wrench on the way.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque

import numpy as np
import pytest

import suite_processes
from compliant_arm_analysis.paper_table1 import TABLE1
from suite_processes import node_config_files

TOLERANCE = 0.03  # the paper's 3 %
# Each wrench step is sized to move the arm by about this much along its own axis (m, m, rad):
# large against the 5 µm encoder step, small against the stroke and the controller's envelope.
STEP_DISPLACEMENT = np.array([0.003, 0.003, 0.015])
# The arm rings (damping ratio about 0.1 with the paper's bearing damping), so each step is ramped in
# over RAMP_TIME with a raised cosine, and "steady" means spread below 1 % of a step over SETTLE_WINDOW.
RAMP_TIME = 1.0  # [s]
SETTLE_WINDOW = 0.3  # [s]
SETTLE_BAND = 0.01 * STEP_DISPLACEMENT
SETTLE_TIMEOUT = 8.0  # [s]
# Forward kinematics of lengths quantised to the 5.08 µm encoder step (m, m, rad: about 3 counts), and
# -B F with F from the spring-deflection encoder (1751 N/m x 5.08 µm = 9 mN per count), averaged at rest.
POSE_ATOL = np.array([1.5e-5, 1.5e-5, 3e-5])
WRENCH_ATOL = np.array([0.02, 0.02, 0.006])


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _yaw(q) -> float:
    return 2.0 * math.atan2(q.z, q.w)


class ArmWatcher:
    """Ground truth pose, estimated pose and estimated wrench, keyed by the limb-state stamp."""

    def __init__(self, node):
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        # A deep reader history: the 1 kHz estimator topics wait there while this Python executor lags.
        qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
        self.lock = threading.Lock()
        # (stamp, x, y, theta) at 100 Hz; stamps in ns since the first one, so that they stay exact as
        # floats and match the estimator's stamps (keys of pose / wrench) exactly. limb_driver stamps
        # follow the wall clock, so "after now" is judged by stamp, not by when this executor got there.
        self.truth: deque = deque(maxlen=2000)
        self._base: int | None = None
        self.pose: dict[int, tuple] = {}
        self.wrench: dict[int, tuple] = {}
        self._order: deque = deque()
        node.create_subscription(PoseStamped, "sim/ee_pose", self._on_truth, qos)
        node.create_subscription(PoseStamped, "ee_pose", self._on_pose, qos)
        node.create_subscription(WrenchStamped, "ee_wrench", self._on_wrench, qos)

    def _on_truth(self, msg):
        p = msg.pose.position
        with self.lock:
            if self._base is None:
                self._base = _stamp_ns(msg.header)
            self.truth.append((_stamp_ns(msg.header) - self._base, p.x, p.y, _yaw(msg.pose.orientation)))

    def _remember(self, table, stamp, value):
        with self.lock:
            table[stamp] = value
            self._order.append(stamp)
            while len(self._order) > 20000:  # keep about 10 s of both 1 kHz topics
                old = self._order.popleft()
                self.pose.pop(old, None)
                self.wrench.pop(old, None)

    def _on_pose(self, msg):
        p = msg.pose.position
        self._remember(self.pose, _stamp_ns(msg.header), (p.x, p.y, _yaw(msg.pose.orientation)))

    def _on_wrench(self, msg):
        w = msg.wrench
        self._remember(self.wrench, _stamp_ns(msg.header), (w.force.x, w.force.y, w.torque.z))

    def since(self, wall_ns: int) -> int:
        """The truth stamp (ns since the first) of wall-clock time `wall_ns`."""
        return wall_ns - self._base

    def settle(self, since: int) -> np.ndarray:
        """Rows (stamp, x, y, theta) of the first SETTLE_WINDOW from stamp `since` on over which every
        coordinate stayed within SETTLE_BAND."""
        deadline = time.monotonic() + SETTLE_TIMEOUT
        spread = None
        while time.monotonic() < deadline:
            time.sleep(0.05)
            with self.lock:
                rows = np.array([r for r in self.truth if r[0] >= since] or np.empty((0, 4)))
            if len(rows) == 0:
                continue
            rows = rows[rows[:, 0] >= rows[-1, 0] - SETTLE_WINDOW * 1e9]
            if len(rows) < 0.8 * SETTLE_WINDOW * 100 or rows[-1, 0] - rows[0, 0] < 0.9 * SETTLE_WINDOW * 1e9:
                continue
            spread = rows[:, 1:].max(axis=0) - rows[:, 1:].min(axis=0)
            if np.all(spread <= SETTLE_BAND):
                return rows
        raise AssertionError(f"the arm did not come to rest within {SETTLE_TIMEOUT} s: spread {spread}")

    def estimates_at_rest(self, since: int, count: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ground-truth poses, estimated poses, estimated wrenches) at `count` stamps from `since` on.

        Matched by stamp; the arm stays at rest meanwhile. Under CPU load some estimator samples are
        late or lost (a busy process misses limb states), so this takes the first stamps both have.
        """
        def matched():
            with self.lock:
                return [(r[1:], self.pose[s], self.wrench[s]) for r in self.truth
                        if r[0] >= since and (s := r[0] + self._base) in self.pose and s in self.wrench]

        suite_processes.wait_until(lambda: len(matched()) >= count, 10.0)
        rows = matched()[:count]
        assert len(rows) >= count // 2, f"wrench_estimator answered only {len(rows)} ground-truth stamps in 10 s"
        return tuple(np.array([r[i] for r in rows]) for i in range(3))


def _wrench_steps(K: np.ndarray) -> list[np.ndarray]:
    """Wrenches to apply in turn under K: x force, + y force, + moment.

    Each axis' wrench is K_ii times STEP_DISPLACEMENT_i, with mixed signs so the couplings of
    experiments 2 and 3 pull the arm both ways. The first step starts from the load left by the
    previous matrix, so it moves all three directions at once.
    """
    scale = np.diag(K) * STEP_DISPLACEMENT
    w1 = np.array([scale[0], 0.0, 0.0])
    w2 = w1 + np.array([0.0, -scale[1], 0.0])
    w3 = w2 + np.array([0.0, 0.0, scale[2]])
    return [w1, w2, w3]


def _energy_error(dx: np.ndarray, expected: np.ndarray, K: np.ndarray) -> float:
    """|ΔX - K⁻¹ΔW| relative to |K⁻¹ΔW|, both in the K-norm sqrt(v·Kv) (unit-free: N·m of work)."""
    e = dx - expected
    return math.sqrt(e @ K @ e) / math.sqrt(expected @ K @ expected)


@pytest.fixture
def arm(launch, ros_node):
    """The three processes up, limb_states flowing, and a handle to talk to them."""
    from geometry_msgs.msg import WrenchStamped
    from rclpy.parameter_client import AsyncParameterClient
    from sensor_msgs.msg import JointState

    processes = [launch(name, param_files=node_config_files(name))
                 for name in ("limb_driver", "wrench_estimator", "stiffness_controller")]
    node = ros_node.node
    watcher = ArmWatcher(node)
    setpoints = []
    counter = node.create_subscription(JointState, "actuator_setpoints", lambda m: setpoints.append(1), 10)
    wrench_pub = node.create_publisher(WrenchStamped, "sim/external_wrench", 10)
    params = AsyncParameterClient(node, "stiffness_controller")
    up = ros_node.wait_for(lambda: len(setpoints) > 200 and len(watcher.truth) > 20
                           and wrench_pub.get_subscription_count() >= 1, 40.0)
    assert up, "suite did not come up: " + ", ".join(f"{p.name} alive={p.alive()}" for p in processes)
    assert params.wait_for_services(timeout_sec=10.0)
    node.destroy_subscription(counter)  # the controller is answering; spare this executor 1 kHz
    yield ros_node, watcher, wrench_pub, params, processes


def _set_stiffness(ros_node, params, K: np.ndarray) -> None:
    from rclpy.parameter import Parameter

    future = params.set_parameters([Parameter("cartesian_stiffness", value=[float(v) for v in K.ravel()])])
    assert ros_node.wait_for(future.done, 10.0), "no answer from the parameter service"
    result = future.result().results[0]
    assert result.successful, f"K refused: {result.reason}"


def _apply(pub, start: np.ndarray, target: np.ndarray) -> None:
    """Move the external wrench from `start` to `target` along a raised cosine over RAMP_TIME (200 Hz)."""
    from geometry_msgs.msg import WrenchStamped

    msg = WrenchStamped()
    msg.header.frame_id = "arm_base"
    t0 = time.monotonic()
    while True:
        s = min((time.monotonic() - t0) / RAMP_TIME, 1.0)
        w = start + (target - start) * 0.5 * (1.0 - math.cos(math.pi * s))
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = (float(v) for v in w)
        pub.publish(msg)
        if s >= 1.0:
            return
        time.sleep(0.005)


def test_table1_stiffness_holds_under_wrench_steps(arm):
    ros_node, watcher, wrench_pub, params, processes = arm
    report = []
    wrench = np.zeros(3)
    for experiment in TABLE1:
        K = experiment.desired
        _set_stiffness(ros_node, params, K)  # under the previous matrix' last load
        rest = watcher.settle(watcher.since(time.time_ns() + 500_000_000))  # after the 0.5 s ramp into K
        for target in _wrench_steps(K):
            _apply(wrench_pub, wrench, target)
            steady = watcher.settle(watcher.since(time.time_ns()))
            dw = target - wrench
            dx = steady[:, 1:].mean(axis=0) - rest[:, 1:].mean(axis=0)
            expected = np.linalg.solve(K, dw)
            err = _energy_error(dx, expected, K)
            report.append(f"exp {experiment.number} ΔW {np.round(dw, 3)}: ΔX {dx} expected {expected}, "
                          f"error {100 * err:.2f} %")
            assert err <= TOLERANCE, "\n".join(report)

            # the wrench_estimator reads the same steady state from the limb sensors (5 µm encoders)
            truth, pose, est = watcher.estimates_at_rest(int(steady[-1, 0]))
            pose_error = np.abs(pose - truth).max(axis=0)
            assert np.all(pose_error <= POSE_ATOL), f"ee_pose off the ground truth by {pose_error}"
            wrench_error = np.abs(est.mean(axis=0) - target)
            assert np.all(wrench_error <= WRENCH_ATOL), (
                f"ee_wrench {est.mean(axis=0)} at rest, applied {target}")
            report[-1] += f"; estimator off by {pose_error} (pose), {wrench_error} (wrench)"
            wrench, rest = target, steady
    print("\n".join(report))
    assert all(p.alive() for p in processes)
