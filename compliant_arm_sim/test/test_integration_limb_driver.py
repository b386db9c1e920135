"""`limb_driver` as a separate process, talked to over ROS: limb states, external wrench, setpoints,
malformed input and run-time environment switches.

Expected values come from the pure core (compliant_arm_control: kinematics, B, K_act B B^T; the
simulator's static solver), never from the node itself.
"""
from __future__ import annotations

import math
import threading
from collections import deque
from pathlib import Path

import numpy as np
import pytest

import suite_processes
from compliant_arm_control.arm_config import load_arm_config
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.mechanism import static_equilibrium

DRIVER_PARAMS = Path(__file__).resolve().parents[1] / "config" / "limb_driver.yaml"
CONFIG = load_arm_config(suite_processes.SHARED_ARM_PARAMS)
HOME = CONFIG.geometry.home_pose
K_ACT = CONFIG.limbs.spring_stiffness
COUNT = CONFIG.limbs.encoder_resolution  # one encoder step [m]
LIMBS = ["limb_1", "limb_2", "limb_3"]
STEP_NS = 1_000_000  # limb_states period at the default 1 kHz


class DriverLink:
    """Test-side publishers and subscribers of one running limb_driver."""

    def __init__(self, ros_node, proc):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.ros_node, self.proc = ros_node, proc
        node = ros_node.node
        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        self.states: deque = deque(maxlen=10000)  # (stamp_ns, names, l, l', F)
        self.poses: deque = deque(maxlen=2000)  # (stamp_ns, frame, x, y, theta)
        self.diagnostics: deque = deque(maxlen=200)
        self._lock = threading.Lock()
        node.create_subscription(JointState, "limb_states", self._on_state, qos)
        node.create_subscription(PoseStamped, "sim/ee_pose", self._on_pose, qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.setpoint_pub = node.create_publisher(JointState, "actuator_setpoints", qos)
        self.wrench_pub = node.create_publisher(WrenchStamped, "sim/external_wrench", qos)
        self.params = AsyncParameterClient(node, "limb_driver")
        self._joint_state, self._wrench = JointState, WrenchStamped
        ready = ros_node.wait_for(lambda: (len(self.states) > 100 and len(self.poses) > 0 and len(self.diagnostics) > 0
                                           and self.setpoint_pub.get_subscription_count() > 0
                                           and self.wrench_pub.get_subscription_count() > 0)
                                  or not proc.alive(), timeout=40.0)
        assert ready and proc.alive(), f"limb_driver did not come up:\n{proc.output()}"

    # --- callbacks (executor thread) --------------------------------------------------------------
    def _on_state(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self._lock:
            self.states.append((stamp, list(msg.name), tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)))

    def _on_pose(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        q = msg.pose.orientation
        theta = 2.0 * math.atan2(q.z, q.w)
        with self._lock:
            self.poses.append((stamp, msg.header.frame_id, msg.pose.position.x, msg.pose.position.y, theta))

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith("limb_driver"):
                self.diagnostics.append((status.level, status.message, {kv.key: kv.value for kv in status.values}))

    # --- inputs -----------------------------------------------------------------------------------
    def send_setpoints(self, positions, names=LIMBS):
        self.setpoint_pub.publish(self._joint_state(name=list(names), position=[float(v) for v in positions]))

    def send_wrench(self, wrench, frame="arm_base"):
        msg = self._wrench()
        msg.header.frame_id = frame
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = (float(v) for v in wrench)
        self.wrench_pub.publish(msg)

    def set_parameter(self, name, value):
        from rclpy.parameter import Parameter

        assert self.params.wait_for_services(timeout_sec=10.0), "limb_driver offers no parameter services"
        future = self.params.set_parameters([Parameter(name, value=value)])
        assert self.ros_node.wait_for(future.done, timeout=10.0), f"setting {name} was not answered"
        result = future.result().results[0]
        return result.successful, result.reason

    def get_parameter(self, name):
        future = self.params.get_parameters([name])
        assert self.ros_node.wait_for(future.done, timeout=10.0), f"getting {name} was not answered"
        return future.result().values[0]

    # --- observations -----------------------------------------------------------------------------
    def states_since(self, stamp_ns):
        """limb_states with stamps after stamp_ns (from the newest back: cheap while the executor runs)."""
        out = []
        with self._lock:
            for state in reversed(self.states):
                if state[0] <= stamp_ns:
                    break
                out.append(state)
        return out[::-1]

    def collect(self, stamp_ns, seconds, timeout=30.0):
        """limb_states after stamp_ns, once they span `seconds` of stamps (however many got through)."""
        def spanned():
            with self._lock:
                return self.states[-1][0] - stamp_ns >= seconds * 1e9

        done = self.ros_node.wait_for(lambda: spanned() or not self.proc.alive(), timeout=timeout)
        assert done and self.proc.alive(), f"limb_states stopped:\n{self.proc.output()}"
        return self.states_since(stamp_ns)

    def last_stamp(self):
        with self._lock:
            return self.states[-1][0]

    def pose_state_pairs(self, seconds):
        """(sim/ee_pose X, limb_states sample) published for the same step, over the last `seconds`."""
        by_stamp = {s[0]: s for s in self.states_since(self.last_stamp() - seconds * 1e9)}
        with self._lock:
            return [(np.array(p[2:]), by_stamp[p[0]]) for p in self.poses if p[0] in by_stamp]

    def mean_state(self, seconds):
        """Mean (l, l', F) over the last `seconds` of limb_states (by stamp)."""
        window = self.states_since(self.last_stamp() - seconds * 1e9)
        return tuple(np.mean([s[k] for s in window], axis=0) for k in (2, 3, 4))

    def fresh_diagnostics(self, predicate=lambda level, message, values: True, timeout=5.0):
        """The first /diagnostics report published from now on that satisfies predicate."""
        seen = len(self.diagnostics)
        found = []

        def check():
            for report in list(self.diagnostics)[seen:]:
                if predicate(*report):
                    found.append(report)
                    return True
            return False

        assert self.ros_node.wait_for(check, timeout=timeout), (
            f"no matching /diagnostics report; last: {list(self.diagnostics)[-1:]}")
        return found[0]


def second_order_step(tau, wn, zeta):
    """Unit step response of K2 / (m2 s^2 + b2 s + K2) (zero before the step)."""
    wd = wn * np.sqrt(1.0 - zeta**2)
    y = 1.0 - np.exp(-zeta * wn * tau) * (np.cos(wd * tau) + zeta / np.sqrt(1.0 - zeta**2) * np.sin(wd * tau))
    return np.where(tau > 0.0, y, 0.0)


def first_departure(driver, since, force, timeout=10.0):
    """Stamp of the first limb_states after `since` whose F_1 is half a count or more away from `force`."""
    def departed():
        return [s[0] for s in driver.states_since(since) if abs(s[4][0] - force) > 0.5 * K_ACT[0] * COUNT]

    assert driver.ros_node.wait_for(lambda: bool(departed()), timeout=timeout), "F_1 never moved"
    return departed()[0]


def fit_servo_step(driver, step, attempts=5):
    """Step limb 1's setpoint from 0 to `step` [m] and fit a second-order step response to F_1.

    Uses whatever samples arrived in the first 120 ms (messages lost on a busy machine only thin them
    out; the driver runs with a large catch-up so its stamps stay exact simulated time). The step start
    is on the 1 ms grid between the last sample seen unmoved and the first moved one; every candidate is
    fitted and the best kept. Returns (natural frequency [Hz], damping ratio, rms residual, settled
    response) of the first attempt with enough samples in the rise and around the peak.
    """
    from scipy.optimize import least_squares

    for _ in range(attempts):
        driver.send_setpoints([0.0, 0.0, 0.0])  # from rest at r = 0
        driver.collect(driver.last_stamp(), seconds=0.3)
        before = driver.last_stamp()
        driver.send_setpoints([step, 0.0, 0.0])
        moved = first_departure(driver, before, 0.0)
        states = driver.collect(before, seconds=(moved - before) * 1e-9 + 0.4)
        stamps = np.array([s[0] for s in states])
        response = np.array([s[4][0] for s in states]) / (K_ACT[0] * step)
        first = int(np.searchsorted(stamps, moved))
        last_still = stamps[first - 1] if first > 0 else before
        tau_all = (stamps - stamps[first]) * 1e-9
        if np.sum((tau_all >= 0.0) & (tau_all < 0.015)) < 3 or np.sum((tau_all > 0.018) & (tau_all < 0.035)) < 3:
            continue  # too little of the rise or of the peak got through: step again
        best = None
        # the first 1 ms of the response may still round to no count: allow the start 2 steps earlier
        for t0 in range(max(int(before), int(last_still) - 2 * STEP_NS), int(stamps[first]), STEP_NS):
            tau = (stamps - t0) * 1e-9
            keep = (tau > 0.0) & (tau < 0.12)
            fit = least_squares(lambda p, tau=tau[keep], y=response[keep]: second_order_step(tau, *p) - y,
                                x0=[2 * math.pi * 20.0, 0.5], bounds=([10.0, 0.05], [1000.0, 0.95]))
            if best is None or fit.cost < best.cost:
                best, samples = fit, int(np.sum(keep))
        rms = math.sqrt(2.0 * best.cost / samples)
        settled = response[stamps > stamps[first] + 300 * STEP_NS]
        return best.x[0] / (2 * math.pi), best.x[1], rms, settled
    pytest.fail(f"none of {attempts} steps delivered enough of its first 35 ms")


@pytest.fixture
def driver(launch, ros_node):
    # a large catch-up: after a stall on a busy machine the driver runs the missed steps instead of
    # skipping time, so limb_states stamps stay exactly simulated time
    proc = launch("limb_driver", param_files=[DRIVER_PARAMS],
                  params={"diagnostics_period": 0.2, "max_catch_up_steps": 1000})
    return DriverLink(ros_node, proc)


def test_limb_states_report_home_in_si_and_hold_the_start_without_setpoints(driver):
    start = driver.last_stamp()
    states = driver.collect(start, seconds=1.0)
    assert all(s[1] == LIMBS for s in states)
    lengths = np.array([s[2] for s in states])
    # positions are limb lengths in metres: the home lengths of the shared geometry, to one count
    np.testing.assert_allclose(lengths, np.broadcast_to(inverse_kinematics(CONFIG.geometry, HOME), lengths.shape),
                               atol=COUNT)
    # no setpoint, no wrench: the actuators stay at r = 0, so nothing moves and no spring is loaded
    assert np.ptp(lengths, axis=0).max() == 0.0
    assert np.abs([s[3] for s in states]).max() == 0.0
    assert np.abs([s[4] for s in states]).max() <= K_ACT.max() * COUNT
    # stamps are simulated time on the ROS clock: whole steps apart, increasing
    gaps = np.diff([s[0] for s in states])
    assert gaps.min() >= STEP_NS and np.all(np.abs(gaps / STEP_NS - np.round(gaps / STEP_NS)) < 1e-6)
    pose = driver.poses[-1]
    assert pose[1] == "arm_base"
    np.testing.assert_allclose(pose[2:], HOME, atol=1e-12)
    _, _, values = driver.fresh_diagnostics()  # its level also reflects the rate on a busy machine: not checked
    assert values["mode"] == "free" and values["last_fault"] == "" and values["setpoints_rejected"] == "0"
    assert [float(v) for v in values["actuator_setpoints"].split(",")] == [0.0, 0.0, 0.0]


def test_external_wrench_settles_where_the_passive_stiffness_says(driver):
    wrench = np.array([2.0, -3.0, 0.05])  # N, N, N m
    driver.send_wrench(wrench)  # a step: the lightly damped 2.4 Hz mode rings down (tau 1.7 s)
    driver.collect(driver.last_stamp(), seconds=7.0)
    pairs = driver.pose_state_pairs(seconds=3.0)  # its mean over 4-7 s is the equilibrium to 0.1 %
    assert len(pairs) > 20
    poses = np.array([pose for pose, _ in pairs])
    displacement = poses.mean(axis=0) - HOME
    # Sugar & Kumar 2002, eq 34, motors still: K = K_act B B^T at home, Delta X = K^-1 W
    K = passive_stiffness(force_transmission_matrix(CONFIG.geometry, HOME), K_ACT)
    linear = np.linalg.solve(K, wrench)
    np.testing.assert_allclose(displacement, linear, rtol=0.02)
    # and the exact nonlinear statics (0.7 % away from the linear answer at this load) closer still
    exact = static_equilibrium(CONFIG, [0.0, 0.0, 0.0], wrench) - HOME
    np.testing.assert_allclose(displacement, exact, rtol=0.005, atol=2e-6)
    # the encoders see the same step: lengths are those of the pose, to the encoder's rounding
    for pose, state in pairs:
        np.testing.assert_allclose(state[2], inverse_kinematics(CONFIG.geometry, pose), atol=0.5 * COUNT + 1e-12)
    # and at rest -B F = W: efforts are the limb forces in newtons (eq 41)
    balance = np.mean([-force_transmission_matrix(CONFIG.geometry, pose) @ state[4] for pose, state in pairs], axis=0)
    np.testing.assert_allclose(balance, wrench, rtol=0.01, atol=5 * K_ACT.max() * COUNT)


def test_clamped_mode_setpoint_response_and_refused_mode_keeps_the_old(driver):
    assert driver.set_parameter("environment.mode", "clamped") == (True, "")
    assert driver.get_parameter("environment.mode").string_value == "clamped"
    home_lengths = inverse_kinematics(CONFIG.geometry, HOME)
    # second-order step response of the 24 Hz, zeta = 0.545 servo (Sugar & Kumar 2002, sec 3.1.1)
    m2, b2, k2 = CONFIG.limbs.servo_mass, CONFIG.limbs.servo_damping, CONFIG.limbs.servo_stiffness
    zeta, wn = b2 / (2.0 * math.sqrt(k2 * m2)), math.sqrt(k2 / m2)
    # 0.25 mm: the servo's reference takes it in one step (max_speed x 1 ms), a plain step for the loop
    step = CONFIG.limbs.max_speed * 1e-3
    frequency, damping, rms, settled = fit_servo_step(driver, step)
    assert rms < COUNT / step  # the second-order model explains the samples to an encoder count
    assert frequency == pytest.approx(wn / (2 * math.pi), abs=1.0)  # 24 Hz
    assert damping == pytest.approx(zeta, abs=0.05)
    assert np.mean(settled) == pytest.approx(1.0, abs=COUNT / step)  # F_1 = K_act r_1: the spring at l = d
    # the clamp holds the limb ends: the lengths never moved
    np.testing.assert_allclose(driver.mean_state(0.3)[0], home_lengths, atol=COUNT)

    setpoints = np.array([0.002, -0.003, 0.004])
    driver.send_setpoints(setpoints)
    driver.collect(driver.last_stamp(), seconds=0.5)
    lengths, _, forces = driver.mean_state(0.1)
    np.testing.assert_allclose(forces, K_ACT * setpoints, atol=K_ACT.max() * COUNT)  # eq 23 at l = d

    ok, reason = driver.set_parameter("environment.mode", "underwater")
    assert not ok and "free, clamped, contact, operator, base_error" in reason
    assert driver.get_parameter("environment.mode").string_value == "clamped"
    driver.send_wrench([5.0, -5.0, 0.1])
    driver.collect(driver.last_stamp(), seconds=0.3)
    np.testing.assert_allclose(driver.mean_state(0.1)[0], home_lengths, atol=COUNT)  # still clamped
    assert driver.fresh_diagnostics()[2]["mode"] == "clamped"

    # released, the loaded springs and the wrench move the end effector at once
    assert driver.set_parameter("environment.mode", "free") == (True, "")
    driver.collect(driver.last_stamp(), seconds=0.3)
    assert np.max(np.abs(driver.mean_state(0.05)[0] - home_lengths)) > 100 * COUNT


def test_malformed_setpoints_are_refused_or_clamped_counted_and_survived(driver):
    home_lengths = inverse_kinematics(CONFIG.geometry, HOME)
    refused = [
        (["limb_1", "limb_2", "limb_4"], [0.001, 0.0, 0.0]),  # wrong name
        (["limb_1", "limb_2"], [0.001, 0.0]),  # a limb missing
        (LIMBS, [0.001, math.nan, 0.0]),  # NaN
        (LIMBS, [math.inf, 0.0, 0.0]),  # infinite
        (LIMBS, [0.001, 0.0]),  # fewer positions than names
    ]
    for names, positions in refused:
        driver.send_setpoints(positions, names)
    level, message, values = driver.fresh_diagnostics(lambda level, message, values: int(
        values["setpoints_received"]) >= len(refused))
    assert values["setpoints_rejected"] == str(len(refused)) and values["setpoints_clamped"] == "0"
    assert [float(v) for v in values["actuator_setpoints"].split(",")] == [0.0, 0.0, 0.0]
    # the report in whose period the last of them arrived warns about refused input
    assert level == b"\x01" and "refused" in message, message
    driver.collect(driver.last_stamp(), seconds=0.3)
    np.testing.assert_allclose(driver.mean_state(0.2)[0], home_lengths, atol=COUNT)  # nothing was applied

    stroke_max = CONFIG.limbs.stroke_max
    driver.send_setpoints([0.2, 0.0, -0.001])  # limb 1 far beyond the stroke: clamped, the rest applied
    _, _, values = driver.fresh_diagnostics(lambda level, message, values: values["setpoints_clamped"] == "1")
    assert [float(v) for v in values["actuator_setpoints"].split(",")] == [stroke_max, 0.0, -0.001]
    assert values["stroke_saturated"] == "true, false, false"
    assert values["setpoints_rejected"] == str(len(refused))
    assert "limb_1" in values["last_rejection"]
    # wrenches in another frame or not finite are refused too
    driver.send_wrench([50.0, 0.0, 0.0], frame="world")
    driver.send_wrench([math.nan, 0.0, 0.0])
    _, _, values = driver.fresh_diagnostics(lambda level, message, values: values["wrenches_received"] == "2")
    assert values["wrenches_rejected"] == "2" and values["external_wrench"] == "0, 0, 0"
    # still alive and streaming
    driver.collect(driver.last_stamp(), seconds=0.3)
    assert driver.proc.alive()
