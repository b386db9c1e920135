"""stiffness_estimator: ee_pose + ee_wrench -> stiffness_estimate (least squares over a sliding window).

Subscribes  ee_pose (geometry_msgs/PoseStamped), ee_wrench (geometry_msgs/WrenchStamped), paired by stamp.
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
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_msgs.msg import Header

from compliant_arm_msgs.msg import StiffnessEstimate

from .controller_parameters import STIFFNESS_ESTIMATOR_PARAMETERS, check_value, declare_parameters, spec_table
from .online_estimator import SampleWindow, StampPairer, fit_stiffness
from .ros_arm_config import limb_qos, spin_node

_SPECS = spec_table(STIFFNESS_ESTIMATOR_PARAMETERS)


def _stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _time(seconds: float) -> Time:
    if not math.isfinite(seconds):
        return Time()
    ns = int(round(seconds * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class StiffnessEstimatorNode(Node):
    """Thin ROS wrapper around online_estimator.fit_stiffness."""

    def __init__(self, **kwargs) -> None:
        super().__init__("stiffness_estimator", **kwargs)
        self.values = declare_parameters(self, STIFFNESS_ESTIMATOR_PARAMETERS)
        self._window = SampleWindow(int(self.values["max_samples"]))
        self._pairer = StampPairer()
        self._pub = self.create_publisher(StiffnessEstimate, "stiffness_estimate", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(PoseStamped, "ee_pose", self._on_pose, limb_qos())
        self.create_subscription(WrenchStamped, "ee_wrench", self._on_wrench, limb_qos())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / float(self.values["publish_rate"]), self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self._last: StiffnessEstimate | None = None

    def _add(self, stamp, pair) -> None:
        if pair is not None:
            self._window.add(_stamp_ns(stamp) * 1e-9, pair[0], pair[1])

    def _on_pose(self, msg: PoseStamped) -> None:
        q = msg.pose.orientation
        pose = (msg.pose.position.x, msg.pose.position.y, 2.0 * math.atan2(q.z, q.w))
        self._add(msg.header.stamp, self._pairer.add_pose(_stamp_ns(msg.header.stamp), pose))

    def _on_wrench(self, msg: WrenchStamped) -> None:
        w = msg.wrench
        wrench = (w.force.x, w.force.y, w.torque.z)
        self._add(msg.header.stamp, self._pairer.add_wrench(_stamp_ns(msg.header.stamp), wrench))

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
        msg = StiffnessEstimate()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "arm_base"
        if not len(self._window):
            msg.stiffness = [math.nan] * 9
            msg.stderr = [math.nan] * 9
            msg.residual_rms = math.nan
            msg.valid = False
            msg.message = "no paired ee_pose / ee_wrench samples received yet"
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

    def _publish_diagnostics(self) -> None:
        last = self._last
        if last is None:
            return
        level = DiagnosticStatus.OK if last.valid else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level, name=f"{self.get_name()}: stiffness estimate", hardware_id="compliant_arm",
            message="estimating" if last.valid else last.message,
            values=[KeyValue(key="samples", value=str(last.samples)),
                    KeyValue(key="residual_rms", value=f"{last.residual_rms:.4g}")],
        )
        header = Header(stamp=self.get_clock().now().to_msg())
        self._diag_pub.publish(DiagnosticArray(header=header, status=[status]))


def main(args=None) -> None:
    sys.exit(spin_node(StiffnessEstimatorNode, args))


if __name__ == "__main__":
    main()
