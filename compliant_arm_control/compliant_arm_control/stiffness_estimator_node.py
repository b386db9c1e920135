"""stiffness_estimator: limb_states -> stiffness_estimate (least squares over a sliding window).

Subscribes  limb_states (sensor_msgs/JointState), taken in a batch before each fit (PolledSubscription,
            raw): one executor wake-up per fit instead of one per sample. Each sample gives the pose and
            the external wrench as wrench_estimator computes them (same checks; bad samples counted).
Publishes   stiffness_estimate (compliant_arm_msgs/StiffnessEstimate, publish_rate) with standard errors;
            valid = false and a message naming the direction when the motion does not excite all three;
            /diagnostics once a second.
Parameters  controller_parameters.STIFFNESS_ESTIMATOR_PARAMETERS (window_s, min_motion, fit_damping, ...).
"""

from __future__ import annotations

import math
import sys

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from compliant_arm_msgs.msg import StiffnessEstimate

from .controller_core import PoseWrenchEstimator
from .controller_parameters import STIFFNESS_ESTIMATOR_PARAMETERS, check_value, declare_parameters, spec_table
from .joint_state_cdr import JointStateDecodeError, JointStateDecoder
from .online_estimator import SampleWindow, fit_stiffness
from .polled_subscription import PolledSubscription
from .ros_arm_config import declare_arm_config, limb_qos, spin_node
from .safety import DROP_REASONS, InvalidLimbState

_SPECS = spec_table(STIFFNESS_ESTIMATOR_PARAMETERS)


def _time(seconds: float) -> Time:
    if not math.isfinite(seconds):
        return Time()
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class StiffnessEstimatorNode(Node):
    """Thin ROS wrapper around PoseWrenchEstimator and online_estimator.fit_stiffness."""

    def __init__(self, **kwargs) -> None:
        super().__init__("stiffness_estimator", **kwargs)
        config = declare_arm_config(self)
        self.values = declare_parameters(self, STIFFNESS_ESTIMATOR_PARAMETERS)
        self._estimator = PoseWrenchEstimator(config)
        self._decode = JointStateDecoder()
        self._window = SampleWindow(int(self.values["max_samples"]))
        self._drops = dict.fromkeys(DROP_REASONS, 0)
        self._last_drop = ""
        self._pub = self.create_publisher(StiffnessEstimate, "stiffness_estimate", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._limb_states = PolledSubscription(
            self, JointState, "limb_states", limb_qos(int(self.values["input_queue"])), raw=True)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / float(self.values["publish_rate"]), self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self._last: StiffnessEstimate | None = None

    def _take_limb_states(self) -> None:
        """Every limb state queued since the last fit -> (t, pose, wrench) samples of the window."""
        for data, _info in self._limb_states.take_all():
            try:
                sample = self._decode(data)
                pose, wrench = self._estimator.from_limb_state(sample.name, sample.position, sample.effort)
            except JointStateDecodeError as exc:
                self._drops["malformed"] += 1
                self._last_drop = str(exc)
                continue
            except InvalidLimbState as exc:
                self._drops[exc.kind] += 1
                self._last_drop = str(exc)
                continue
            self._window.add(sample.stamp_ns * 1e-9, pose, wrench)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for p in parameters:
            if p.name in _SPECS:
                value = p.value if isinstance(p.value, (str, bool, int, float)) else list(p.value)
                reason = check_value(_SPECS[p.name], value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        for p in parameters:
            if p.name in _SPECS:
                self.values[p.name] = p.value if isinstance(p.value, (str, bool, int, float)) else list(p.value)
        return SetParametersResult(successful=True)

    def _on_timer(self) -> None:
        self._take_limb_states()
        msg = StiffnessEstimate()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "arm_base"
        if not len(self._window):
            msg.stiffness = [math.nan] * 9
            msg.stderr = [math.nan] * 9
            msg.residual_rms = math.nan
            msg.valid = False
            msg.message = "no usable limb_states received yet"
        else:
            v = self.values
            t, X, W = self._window.window(self._window.latest_time(), float(v["window_s"]))
            fit = fit_stiffness(t, X, W, v["min_motion"], int(v["min_samples"]), bool(v["fit_damping"]))
            msg.stiffness = fit.stiffness.ravel().tolist()
            msg.stderr = fit.stderr.ravel().tolist()
            msg.residual_rms = fit.residual_rms
            msg.samples = fit.samples
            msg.window_start = _time(fit.t_start)
            msg.window_end = _time(fit.t_end)
            msg.excitation = fit.excitation.tolist()
            msg.valid = fit.valid
            msg.message = fit.message
        self._pub.publish(msg)
        self._last = msg

    def destroy_node(self) -> None:
        self._limb_states.destroy()
        super().destroy_node()

    def _publish_diagnostics(self) -> None:
        last = self._last
        if last is None:
            return
        level = DiagnosticStatus.OK if last.valid else DiagnosticStatus.WARN
        dropped = sum(self._drops.values())
        values = [KeyValue(key="samples", value=str(last.samples)),
                  KeyValue(key="residual_rms", value=f"{last.residual_rms:.4g}"),
                  KeyValue(key="dropped_inputs", value=str(dropped))]
        values += [KeyValue(key=f"dropped.{kind}", value=str(n)) for kind, n in self._drops.items() if n]
        if dropped:
            values.append(KeyValue(key="last_drop", value=self._last_drop))
        status = DiagnosticStatus(
            level=level, name=f"{self.get_name()}: stiffness estimate", hardware_id="compliant_arm",
            message="estimating" if last.valid else last.message, values=values,
        )
        header = Header(stamp=self.get_clock().now().to_msg())
        self._diag_pub.publish(DiagnosticArray(header=header, status=[status]))


def main(args=None) -> None:
    sys.exit(spin_node(StiffnessEstimatorNode, args))


if __name__ == "__main__":
    main()
