"""ArmClient: drive a running compliant arm from a Python script or notebook.

    from compliant_arm_control import ArmClient   # (the module: compliant_arm_control.ros.client)

    with ArmClient(namespace="") as arm:          # the arm's namespace, as its nodes were started
        arm.wait_until_ready()
        reason = arm.set_stiffness(K)             # None when accepted, else why not (nothing changed)
        reason = arm.set_damping(D)               # Cartesian damping D beside K, the same way
        arm.move_equilibrium([0.259, 0.508, 0.0], duration=1.0)
        arm.set_mode("force"); arm.apply_wrench([0.0, -5.0, 0.0])
        print(arm.state().pose, arm.live_estimate())

Each client has its own ROS context, node and executor thread, so several clients (one per arm, each in
its namespace) work side by side in one script. It talks to the stiffness_controller only through the
suite's public interface: the parameter services (cartesian_stiffness, cartesian_damping, mode), the streamed topics
(target_pose, target_wrench), controller_status (50 Hz) and stiffness_estimate. The pose and wrench of
state() are computed from controller_status' limb lengths and forces (Sugar & Kumar 2002, eq 1–5 and
eq 41), so the client never subscribes to a 1 kHz topic.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

from ..arm_config import ArmConfig
from ..pose_wrench import PoseWrenchEstimator
from ..target_streams import FRAME

CONTROLLER = "stiffness_controller"
STREAM_RATE = 100.0  # [Hz] of move_equilibrium's target_pose stream
VERDICT_TIMEOUT = 2.0  # [s] to wait for controller_status to show a streamed target or its refusal


@dataclass
class ArmState:
    """What the controller reports (SI, arm_base): the measured pose X and external wrench W on the end
    effector, the stiffness applied and its target (3x3), mode, fault (empty when healthy), the clamps hit
    in the last cycle, the equilibrium X_o and the force-mode wrench in effect, the actuator setpoints,
    the status' stamp (s, the controller's clock) and the damping D in force."""

    pose: np.ndarray
    wrench: np.ndarray
    stiffness: np.ndarray
    target_stiffness: np.ndarray
    mode: str
    fault: str
    stroke_saturated: list[bool]
    speed_saturated: list[bool]
    equilibrium_pose: np.ndarray
    preload_wrench: np.ndarray
    input_stale: bool
    actuator_setpoints: np.ndarray
    stamp: float
    damping: np.ndarray  # the Cartesian damping D in force (3x3, SI; the ramp's target)


@dataclass
class LiveEstimate:
    """The stiffness_estimator's latest fit: K (3x3, SI), its standard errors, and whether it is valid."""

    stiffness: np.ndarray
    stderr: np.ndarray
    valid: bool
    message: str
    samples: int


class ArmClient:
    """A handle on one arm (its nodes in `namespace`); see the module docstring."""

    def __init__(self, namespace: str = "", domain_id: int | None = None, config: ArmConfig | None = None) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        name = "arm_client_" + (namespace.strip("/").replace("/", "_") or "root")
        self.node = rclpy.create_node(name, namespace=namespace or "/", context=self.context)
        self._estimator = PoseWrenchEstimator(config or ArmConfig.default())
        self._lock = threading.Lock()
        self._status: ControllerStatus | None = None
        self._estimate: StiffnessEstimate | None = None
        self.node.create_subscription(ControllerStatus, "controller_status", self._on_status, 10)
        self.node.create_subscription(StiffnessEstimate, "stiffness_estimate", self._on_estimate, 10)
        self._pose_pub = self.node.create_publisher(PoseStamped, "target_pose", 10)
        self._wrench_pub = self.node.create_publisher(WrenchStamped, "target_wrench", 10)
        self._params = AsyncParameterClient(self.node, CONTROLLER)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    # ---- life cycle ----------------------------------------------------------------------------
    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # the context shutting down ends the spin
            pass

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)

    def __enter__(self) -> ArmClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _on_status(self, msg: ControllerStatus) -> None:
        with self._lock:
            self._status = msg

    def _on_estimate(self, msg: StiffnessEstimate) -> None:
        with self._lock:
            self._estimate = msg

    def _wait(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.01)
        return True

    def wait_until_ready(self, timeout: float = 30.0) -> None:
        """Block until the controller runs on live limb states and answers parameter requests."""
        def ready():
            s = self._status
            return s is not None and s.cycles > 0 and not s.input_stale
        if not self._wait(ready, timeout):
            seen = "no controller_status" if self._status is None else f"controller_status says {self._status.fault!r}"
            raise TimeoutError(f"{self._where()}: the arm is not running after {timeout} s ({seen})")
        if not self._params.wait_for_services(timeout_sec=max(timeout, 1.0)):
            raise TimeoutError(f"{self._where()}: no parameter services of {CONTROLLER}")

    def _where(self) -> str:
        return f"arm {self.node.get_namespace()!r}"

    # ---- commands --------------------------------------------------------------------------------
    def _set(self, name: str, value) -> str | None:
        future = self._params.set_parameters([Parameter(name, value=value)])
        if not self._wait(future.done, 10.0):
            return f"no answer from {CONTROLLER}'s parameter service in 10 s"
        result = future.result().results[0]
        return None if result.successful else result.reason

    def _set_together(self, values: dict) -> str | None:
        """Set `values` (name -> value) in one atomic update: all applied, or none and the reason."""
        future = self._params.set_parameters_atomically([Parameter(n, value=v) for n, v in values.items()])
        if not self._wait(future.done, 10.0):
            return f"no answer from {CONTROLLER}'s parameter service in 10 s"
        result = future.result().result
        return None if result.successful else result.reason

    def set_stiffness(self, K) -> str | None:
        """Cartesian stiffness K (3x3 or 9 row-major, SI) through the cartesian_stiffness parameter;
        None when accepted, else the controller's reason (the stiffness in force is unchanged)."""
        values = [float(v) for v in np.ravel(np.asarray(K, dtype=float))]
        return self._set("cartesian_stiffness", values)

    def set_damping(self, D) -> str | None:
        """Cartesian damping D (3x3 or 9 row-major, SI: N s/m, N s/rad, N m s/rad) beside K through the
        cartesian_damping parameter, ramped in like K; None when accepted, else the controller's reason
        (e.g. more than the limbs can deliver passively, with the largest scale of D that would pass; the
        damping in force is unchanged). A damping_ratio in force is unset in the same update, so D is what
        is asked for; zeros turn the damping off."""
        values = [float(v) for v in np.ravel(np.asarray(D, dtype=float))]
        return self._set_together({"cartesian_damping": values, "damping_ratio": [-1.0, -1.0, -1.0]})

    def set_mode(self, mode: str) -> str | None:
        """cartesian_stiffness, force, single_limb or passive; None when accepted, else why not."""
        return self._set("mode", mode)

    def _header(self, msg) -> None:
        msg.header.frame_id = FRAME
        msg.header.stamp = self.node.get_clock().now().to_msg()

    def _refused(self, topic: str) -> int:
        return getattr(self._status, f"{topic}_refused") if self._status else 0

    def _verdict(self, topic: str, refused_before: int, target: Sequence[float]) -> str | None:
        """None once controller_status shows `target` as the topic's target, the last refusal if the
        refusal count rose instead (a stream may lose messages to a busy controller: the target decides)."""
        field = "target_pose" if topic == "target_pose" else "target_wrench"

        def decided():
            s = self._status
            return self._refused(topic) > refused_before or (
                s is not None and np.allclose(getattr(s, field), target, rtol=0.0, atol=1e-12))

        self._wait(decided, VERDICT_TIMEOUT)
        if self._refused(topic) > refused_before:
            return getattr(self._status, f"{topic}_last_refusal")
        if not decided():
            return f"controller_status did not show {field} {list(target)} within {VERDICT_TIMEOUT} s"
        return None

    def _send_pose(self, pose: Sequence[float]) -> None:
        msg = PoseStamped()
        self._header(msg)
        msg.pose.position.x, msg.pose.position.y = float(pose[0]), float(pose[1])
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(pose[2] / 2.0), math.cos(pose[2] / 2.0)
        self._pose_pub.publish(msg)

    def move_equilibrium(self, X: Sequence[float], duration: float = 0.0) -> str | None:
        """Move the equilibrium pose X_o = (x, y, theta) to X, streaming target_pose along a straight line
        over `duration` seconds (0: one message; the controller still limits the speed to
        max_target_speed). Blocks for `duration`; None once the controller shows X as its target, else the
        last refusal (of this or another publisher's target_pose message)."""
        target = np.asarray(X, dtype=float)
        start = np.asarray(self.state().equilibrium_pose if self._status else target, dtype=float)
        before = self._refused("target_pose")
        t0 = time.monotonic()
        while True:
            s = 1.0 if duration <= 0.0 else min((time.monotonic() - t0) / duration, 1.0)
            self._send_pose(start + s * (target - start))
            if s >= 1.0:
                break
            time.sleep(1.0 / STREAM_RATE)
        return self._verdict("target_pose", before, target)

    def apply_wrench(self, W: Sequence[float]) -> str | None:
        """The wrench (fx, fy, mz) the limbs exert on the end effector about X_o in force mode (the
        target_wrench topic, ramped in at max_wrench_rate); None when accepted, else the reason."""
        msg = WrenchStamped()
        self._header(msg)
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = (float(v) for v in W)
        before = self._refused("target_wrench")
        self._wrench_pub.publish(msg)
        return self._verdict("target_wrench", before, [float(v) for v in W])

    # ---- state ---------------------------------------------------------------------------------
    def state(self) -> ArmState:
        """The latest controller_status as an ArmState (raises if none arrived yet)."""
        with self._lock:
            s = self._status
        if s is None:
            raise RuntimeError(f"{self._where()}: no controller_status yet; call wait_until_ready() first")
        try:
            pose, wrench = self._estimator.estimate(list(s.limb_lengths), list(s.limb_forces))
        except (ValueError, ZeroDivisionError):  # no sample yet (NaN lengths) or no assembly
            pose = wrench = (math.nan,) * 3
        return ArmState(
            pose=np.array(pose), wrench=np.array(wrench),
            stiffness=np.reshape(s.applied_stiffness, (3, 3)), target_stiffness=np.reshape(s.target_stiffness, (3, 3)),
            mode=s.mode, fault=s.fault,
            stroke_saturated=list(s.stroke_saturated), speed_saturated=list(s.speed_saturated),
            equilibrium_pose=np.array(s.equilibrium_pose), preload_wrench=np.array(s.preload_wrench),
            input_stale=bool(s.input_stale), actuator_setpoints=np.array(s.actuator_setpoints),
            stamp=s.header.stamp.sec + 1e-9 * s.header.stamp.nanosec,
            damping=np.reshape(s.target_damping, (3, 3)),
        )

    def live_estimate(self) -> LiveEstimate | None:
        """The stiffness_estimator's latest estimate (None if that node does not run or has not fitted yet)."""
        with self._lock:
            e = self._estimate
        if e is None:
            return None
        return LiveEstimate(np.reshape(e.stiffness, (3, 3)), np.reshape(e.stderr, (3, 3)), bool(e.valid),
                            e.message, int(e.samples))
