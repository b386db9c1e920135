"""stiffness_controller's modes and parameters over ROS, against numbers worked out here by hand.

limb_driver holds the arm clamped at a known pose, so the limb lengths are constant and the setpoints
the controller reports on controller_status are those of its law at that pose. They are checked
against the paper's closed forms computed in this file from the square arm's pivots (Sugar & Kumar
2002, Fig. 4, eq 3–6, eq 25, eq 41, eq 47) with plain numpy, never through the classes the node runs:
- passive: r = 0;
- single_limb with joint_stiffness k: r_i = (k_i l_oi + (K_act - k_i) l_i - K_act d_i) / K_act (eq 25);
- cartesian_stiffness about a new home_pose: r = l - d - K_act^-1 k (l - l_o), k = B^-1 K B^-T (eq 34, eq 47);
- force with preload_wrench w: the same plus K_act^-1 f_des, f_des = B_home^-1 w (eq 41, eq 47);
- max_condition_number below cond(B) at the pose: status says near-singular, stiffer K refused;
- stiffness_ramp_time: the applied K moves linearly from the old to the new K over that time.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from suite_processes import node_config_files

ARM = ArmConfig.default()  # = config/arm.yaml, which every process reads
SIDE = 0.508  # the square arm: G1 = G2 = (a, 0), G3 = (0, 0); P1, P2 = c +- R(theta) (a/2, 0); P3 = P2
K_ACT = 1751.0  # every limb's spring [N/m]
D = np.array([float(v) for v in ARM.limbs.free_length])
HOME = np.array([0.254, 0.508, 0.0])
CLAMP_POSE = [0.257, 0.505, 0.01]  # 3 mm / 3 mm / 0.01 rad off home
K1 = np.diag([175.0, 350.0, 22.6])  # Table 1 experiment 1 (SI)
# Limb lengths come from 5.08 µm encoders; B and k taken at the clamp pose itself differ from those at the
# measured lengths' pose by about 1e-5 relative, a few nm of setpoint here.
SETPOINT_ATOL = 2e-7  # [m]


def pivots(pose):
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    p1 = np.array([x + c * SIDE / 2, y + s * SIDE / 2])
    p2 = np.array([x - c * SIDE / 2, y - s * SIDE / 2])
    return [p1, p2, p2], [np.array([SIDE, 0.0]), np.array([SIDE, 0.0]), np.array([0.0, 0.0])]


def lengths_by_hand(pose) -> np.ndarray:
    moving, ground = pivots(pose)
    return np.array([np.linalg.norm(p - g) for p, g in zip(moving, ground, strict=True)])


def transmission_by_hand(pose) -> np.ndarray:
    """B: column i = [u_i; (P_i - c) x u_i], u_i the unit vector from ground to moving pivot (eq 6)."""
    moving, ground = pivots(pose)
    c = np.array(pose[:2])
    columns = []
    for p, g in zip(moving, ground, strict=True):
        u = (p - g) / np.linalg.norm(p - g)
        arm = p - c
        columns.append([u[0], u[1], arm[0] * u[1] - arm[1] * u[0]])
    return np.array(columns).T


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Controller:
    """controller_status as it arrives, and the controller's parameter services."""

    def __init__(self, launch, ros_node):
        from rclpy.parameter_client import AsyncParameterClient

        from compliant_arm_msgs.msg import ControllerStatus

        self.ros = ros_node
        self.lock = threading.Lock()
        self.status: list = []
        ros_node.node.create_subscription(ControllerStatus, "controller_status", self._on_status, 200)
        self.driver = launch("limb_driver", param_files=node_config_files("limb_driver"), params={
            "environment.mode": "clamped", "clamp.use_current_pose": False, "clamp.pose": CLAMP_POSE})
        self.process = launch("stiffness_controller", param_files=node_config_files("stiffness_controller"))
        self.params = AsyncParameterClient(ros_node.node, "stiffness_controller")
        assert self.params.wait_for_services(timeout_sec=20.0), self.process.output()[-2000:]
        assert ros_node.wait_for(lambda: self.latest() is not None and self.latest().cycles > 500, 40.0), (
            f"controller not running: {self.process.output()[-2000:]}")

    def _on_status(self, msg):
        with self.lock:
            self.status.append(msg)

    def latest(self):
        with self.lock:
            return self.status[-1] if self.status else None

    def set(self, **values) -> tuple[bool, str]:
        from rclpy.parameter import Parameter

        future = self.params.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
        assert self.ros.wait_for(future.done, 10.0), "no answer from the parameter service"
        result = future.result().result
        return result.successful, result.reason

    def settled(self, after_s: float = 0.8):
        """The first status `after_s` seconds from now (past the 0.5 s blend), not stale, whose setpoints
        are those of the status before it: the blend is timed by the samples the controller answers, so
        on a loaded machine it can still be running `after_s` of wall clock later (the clamped pose and
        noiseless encoders make the settled setpoints exactly constant)."""
        t = time.time_ns() + int(after_s * 1e9)

        def find():
            with self.lock:
                late = [m for m in self.status if _ns(m.header.stamp) > t and not m.input_stale]
            return next((m for prev, m in zip(late, late[1:], strict=False)
                         if list(m.actuator_setpoints) == list(prev.actuator_setpoints)), None)

        assert self.ros.wait_for(lambda: find() is not None, 10.0), "no controller_status"
        return find()


@pytest.fixture
def controller(launch, ros_node):
    return Controller(launch, ros_node)


def test_each_mode_gives_the_papers_setpoints_at_a_clamped_pose(controller):
    # passive: the actuators stay at r = 0 whatever the pose (the springs alone)
    assert controller.set(mode="passive") == (True, "")
    s = controller.settled()
    assert s.mode == "passive" and list(s.actuator_setpoints) == [0.0, 0.0, 0.0]
    l = np.array(s.limb_lengths)
    np.testing.assert_allclose(l, lengths_by_hand(CLAMP_POSE), rtol=0, atol=3e-6)  # the encoders' step

    # single_limb: each limb its own spring law about home, eq 25 with f_des = 0
    k = np.array([400.0, 900.0, 1751.0])
    assert controller.set(mode="single_limb", joint_stiffness=k.tolist()) == (True, "")
    s = controller.settled()
    l, l_o = np.array(s.limb_lengths), lengths_by_hand(HOME)
    expected = (k * l_o + (K_ACT - k) * l - K_ACT * D) / K_ACT
    np.testing.assert_allclose(s.actuator_setpoints, expected, rtol=0, atol=1e-12)

    # cartesian_stiffness about a new home: eq 47 with k = B^-1 K B^-T at the pose
    home = np.array([0.255, 0.507, 0.005])
    assert controller.set(mode="cartesian_stiffness", cartesian_stiffness=K1.ravel().tolist(),
                          home_pose=home.tolist())[0]
    s = controller.settled()
    B = transmission_by_hand(CLAMP_POSE)
    k_joint = np.linalg.inv(B) @ K1 @ np.linalg.inv(B).T
    l, l_o = np.array(s.limb_lengths), lengths_by_hand(home)
    expected = l - D - (k_joint @ (l - l_o)) / K_ACT
    np.testing.assert_allclose(s.actuator_setpoints, expected, rtol=0, atol=SETPOINT_ATOL)
    np.testing.assert_allclose(np.reshape(s.joint_stiffness, (3, 3)), k_joint, rtol=1e-4, atol=1e-5 * np.abs(k_joint).max())

    # force: the preload wrench at home on top, f_des = B_home^-1 w (eq 41, eq 47)
    w = np.array([2.0, -5.0, 0.3])
    assert controller.set(mode="force", preload_wrench=w.tolist())[0]
    s = controller.settled()
    f_des = np.linalg.solve(transmission_by_hand(home), w)
    l = np.array(s.limb_lengths)
    expected = l - D + (f_des - k_joint @ (l - l_o)) / K_ACT
    np.testing.assert_allclose(s.actuator_setpoints, expected, rtol=0, atol=SETPOINT_ATOL)
    assert s.mode == "force" and not any(s.stroke_saturated) and not any(s.speed_saturated)
    assert controller.process.alive()


def test_max_condition_number_and_stiffness_ramp_time_do_what_they_say(controller):
    cond = float(np.linalg.cond(transmission_by_hand(CLAMP_POSE)))
    assert controller.set(cartesian_stiffness=K1.ravel().tolist()) == (True, "")
    s = controller.settled()
    assert s.condition_number == pytest.approx(cond, rel=1e-4)
    assert s.fault == ""
    # a limit below cond(B) at the pose: near-singular, stiffer updates refused, softer ones accepted
    assert controller.set(max_condition_number=0.5 * cond) == (True, "")
    s = controller.settled(0.1)
    assert "near-singular" in s.fault and "max_condition_number" in s.fault
    K = np.reshape(s.target_stiffness, (3, 3))
    ok, reason = controller.set(cartesian_stiffness=(1.1 * K).ravel().tolist())
    assert not ok and "singular" in reason and "max_condition_number" in reason
    assert controller.set(cartesian_stiffness=(0.5 * K).ravel().tolist())[0]
    assert controller.set(max_condition_number=100.0) == (True, "")

    # stiffness_ramp_time 1 s: the applied K is (1 - s) K_old + s K_new with s growing 1 per second of
    # samples (ramps run on the limb states' clock: a 1 kHz driver that falls behind the wall clock on a
    # busy machine stretches the ramp in wall time, not in samples), so judged against `cycles`, the
    # limb states answered, at the driver's 1 ms period
    old = np.reshape(controller.settled().applied_stiffness, (3, 3))
    assert controller.set(stiffness_ramp_time=1.0) == (True, "")
    set_at = time.time_ns()
    assert controller.set(cartesian_stiffness=K1.ravel().tolist())[0]
    controller.settled(1.5)
    with controller.lock:
        during = [(m.cycles, np.reshape(m.applied_stiffness, (3, 3)))
                  for m in controller.status if _ns(m.header.stamp) > set_at]
    fractions = np.array([[c * 1e-3, (a[1, 1] - old[1, 1]) / (K1[1, 1] - old[1, 1])] for c, a in during])
    for (_, a), s_k in zip(during, fractions[:, 1], strict=True):
        np.testing.assert_allclose(a, (1 - s_k) * old + s_k * K1, rtol=1e-9, atol=1e-9)  # on the line
    ramping = fractions[(fractions[:, 1] > 0.05) & (fractions[:, 1] < 0.95)]
    assert len(ramping) > 20, fractions
    slope = np.polyfit(ramping[:, 0], ramping[:, 1], 1)[0]
    assert slope == pytest.approx(1.0, rel=0.1), f"the ramp ran at {slope:.3f} of K's change per 1000 samples"
    assert fractions[-1, 1] == 1.0
