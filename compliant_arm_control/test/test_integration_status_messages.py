"""The suite's own messages between real processes: compliant_arm_msgs/ControllerStatus from
stiffness_controller and compliant_arm_msgs/StiffnessEstimate from stiffness_estimator, with
limb_driver and wrench_estimator feeding them, checked for contents that mean something.

With the arm still the estimator must refuse to give a number ("too little motion"); once the simulated
operator moves it in x, y and theta, it must give the commanded K (Table 1 experiment 1) with standard
errors. The status must carry that K, the joint stiffness of eq 34 at the pose, cond(B) and counters.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import joint_stiffness
from compliant_arm_control.transmission import condition_number, force_transmission_matrix

K1 = TABLE1[0].desired
ARM = ArmConfig.default()  # = config/arm.yaml, which every process reads
HOME = ARM.geometry.home_pose
# The live estimate against the commanded K, entry-wise relative to sqrt(K_ii K_jj) as in `make demo`
# (whose offline identification gets 1.2 %); the estimator's 4 s window of operator motion gets 0.4 %
# when the loop keeps perfect time (batch simulation), and 0.3-0.4 % over ROS with the loop real-time, one
# core each (5 runs on the 2-core CI machine, 2026-12-16). At normal priority the same machine's timing
# jitter cost up to 16 %. The default (motors-still) K would be off by 400 %. The demo's bar: 3 %.
ESTIMATE_TOLERANCE = 0.03
ESTIMATES_OVER = 2.0  # [s] of consecutive estimates whose median is checked


def _scaled_error(estimate: np.ndarray, desired: np.ndarray) -> float:
    d = np.sqrt(np.abs(np.diag(desired)))
    return float(np.max(np.abs(estimate - desired) / np.outer(d, d)))


class Messages:
    """The latest ControllerStatus messages and StiffnessEstimate messages."""

    def __init__(self, node):
        from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

        self.lock = threading.Lock()
        self.status: list = []
        self.estimates: list = []
        node.create_subscription(ControllerStatus, "controller_status", self._keep(self.status), 100)
        node.create_subscription(StiffnessEstimate, "stiffness_estimate", self._keep(self.estimates), 100)

    def _keep(self, into):
        def callback(msg):
            with self.lock:
                into.append(msg)
        return callback

    def last(self, which: str, predicate=lambda m: True):
        with self.lock:
            return next((m for m in reversed(getattr(self, which)) if predicate(m)), None)


@pytest.fixture
def suite(live_estimate_arm, ros_node):
    """The live-estimate arm (conftest: the 1 kHz loop real-time, one core each; real-time on any core,
    1 run in 4 stalled the input for 100 ms, "hold": two real-time processes on one core can pass the
    kernel's real-time share, 95 % of each second, and are then stopped for the rest of it), up."""
    processes = live_estimate_arm
    messages = Messages(ros_node.node)
    up = ros_node.wait_for(lambda: messages.last("status", lambda m: m.cycles > 500) is not None
                           and messages.last("estimates") is not None, 40.0)
    assert up, ", ".join(f"{p.name} alive={p.alive()}" for p in processes)
    clients = ros_node.parameter_clients("stiffness_controller", "limb_driver")
    yield ros_node, messages, clients, processes


def test_status_and_estimate_messages_carry_the_controlled_stiffness(suite):
    ros_node, messages, clients, processes = suite
    ros_node.set_parameter(clients["stiffness_controller"], "cartesian_stiffness", [float(v) for v in K1.ravel()])
    set_at = time.time_ns()
    # arm still at home: status describes K1 at home; the estimator refuses to estimate
    _assert_status_describes_k1_at_home(ros_node, messages, set_at + 600_000_000)  # after the 0.5 s ramp
    _assert_estimator_refuses_a_still_arm(ros_node, messages)
    # the operator moves the arm: the estimate becomes K1, with standard errors
    ros_node.set_parameter(clients["limb_driver"], "environment.mode", "operator")
    _assert_estimate_is_k1_under_motion(ros_node, messages, time.time_ns() + 700_000_000)  # after the fade-in
    moving = messages.last("status")
    assert moving.dropped_inputs == 0 and moving.fault == "" and not any(moving.stroke_saturated)
    assert all(p.alive() for p in processes)


def _assert_status_describes_k1_at_home(ros_node, messages: Messages, after_ramp: int) -> None:
    def steady_after(t_ns):
        """The first status after t_ns with K1 in force; a stall of the machine (input stale: hold,
        then the ramp again) delays it, and a controller that never gets there fails the wait."""
        def steady(m):
            return (_ns(m) > t_ns and m.mode == "cartesian_stiffness" and not m.input_stale
                    and list(m.applied_stiffness) == list(K1.ravel()))
        assert ros_node.wait_for(lambda: messages.last("status", steady) is not None, 10.0), messages.last("status")
        with messages.lock:
            return next(m for m in messages.status if steady(m))

    a = steady_after(after_ramp)
    b = steady_after(_ns(a) + 500_000_000)
    for s in (a, b):
        assert s.mode == "cartesian_stiffness" and s.fault == "" and not s.input_stale
        assert list(s.target_stiffness) == list(K1.ravel()) and list(s.applied_stiffness) == list(K1.ravel())
        assert s.dropped_inputs == 0 and not any(s.stroke_saturated) and not any(s.speed_saturated)
    np.testing.assert_allclose(b.limb_lengths, inverse_kinematics(ARM.geometry, HOME), rtol=0, atol=2e-5)
    np.testing.assert_allclose(b.limb_forces, 0.0, atol=0.05)
    np.testing.assert_allclose(b.actuator_setpoints, 0.0, atol=2e-5)
    B = force_transmission_matrix(ARM.geometry, HOME)
    # Sugar & Kumar 2002, eq 34 at (very nearly) home
    np.testing.assert_allclose(np.reshape(b.joint_stiffness, (3, 3)), joint_stiffness(B, K1), rtol=1e-3, atol=1e-2)
    assert b.condition_number == pytest.approx(condition_number(B), rel=1e-3)
    rate = (b.cycles - a.cycles) / ((_ns(b) - _ns(a)) * 1e-9)
    # one cycle per limb state (test_integration_parameters checks each is answered); a loaded
    # machine slows limb_driver's 1 kHz, never speeds it up
    assert 300.0 < rate < 1050.0, f"controller ran {rate:.0f} cycles/s on 1 kHz limb states"


def _assert_estimator_refuses_a_still_arm(ros_node, messages: Messages) -> None:
    # the estimator's first windows may still be filling on a busy machine: wait for one of 50 samples
    assert ros_node.wait_for(lambda: messages.last("estimates", lambda m: m.samples >= 50) is not None, 10.0)
    still = messages.last("estimates", lambda m: m.samples >= 50)
    assert not still.valid
    assert "too little motion" in still.message, still.message
    assert all(math.isnan(v) for v in still.stiffness)


def _assert_estimate_is_k1_under_motion(ros_node, messages: Messages, moving_from: int) -> None:
    def moving_estimates(valid_only: bool = True):
        with messages.lock:
            return [m for m in messages.estimates
                    if (m.valid or not valid_only) and _ns(m.window_start) > moving_from]

    assert ros_node.wait_for(lambda: len(moving_estimates()) > 0, 15.0), messages.last("estimates").message
    time.sleep(ESTIMATES_OVER)
    estimates, published = moving_estimates(), moving_estimates(valid_only=False)
    # Judged against what was published (a busy 2-core machine slows the 10 Hz timer, not the verdict).
    assert len(estimates) >= 5 and len(estimates) >= 0.8 * len(published), (
        f"only {len(estimates)} of {len(published)} estimates under motion were valid")
    # the median of the estimates over ESTIMATES_OVER seconds, so one window hit by a stall does not decide
    K_hat = np.median([np.reshape(m.stiffness, (3, 3)) for m in estimates], axis=0)
    err = _scaled_error(K_hat, K1)
    assert err <= ESTIMATE_TOLERANCE, f"live estimate {K_hat} vs K1 {K1}: {100 * err:.1f} %"
    for est in estimates:
        stderr = np.reshape(est.stderr, (3, 3))
        assert np.all(np.isfinite(stderr)) and np.all(stderr > 0.0)
        assert est.samples > 2000 and 3.5 < (_ns(est.window_end) - _ns(est.window_start)) * 1e-9 <= 4.01
        assert all(e > 1e-3 for e in est.excitation) and est.message == ""
    # the errors it claims are small (whether they are right: the test below)
    assert _scaled_error(K1 + np.median([m.stderr for m in estimates], axis=0).reshape(3, 3), K1) < 0.05


def _ns(msg_or_time) -> int:
    stamp = getattr(msg_or_time, "header", None)
    stamp = stamp.stamp if stamp is not None else msg_or_time
    return stamp.sec * 1_000_000_000 + stamp.nanosec
