"""stiffness_estimator: limb_states -> stiffness_estimate (least squares over a sliding window).

Subscribes  limb_states (sensor_msgs/JointState), taken in a batch before each fit (PolledSubscription,
            raw): one executor wake-up per fit instead of one per sample. Each sample gives the pose and
            the external wrench as wrench_estimator computes them (same checks; bad samples counted),
            the batch in columns (limb_state_batch.py).
Publishes   stiffness_estimate (compliant_arm_msgs/StiffnessEstimate, publish_rate) with standard errors
            (the larger of the window's Newey-West error and the scatter of the last disjoint windows'
            estimates, estimate_spread.py);
            valid = false and a message naming the direction when the motion does not excite all three;
            /diagnostics once a second.
Parameters  controller_parameters.STIFFNESS_ESTIMATOR_PARAMETERS (window_s, min_motion, fit_damping, ...).
"""

from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState

from compliant_arm_msgs.msg import StiffnessEstimate

from .controller_parameters import STIFFNESS_ESTIMATOR_PARAMETERS, check_value, spec_table
from .estimate_spread import EstimateHistory, published_stderr
from .joint_state_cdr import JointStateDecoder
from .limb_state_batch import LimbStateBatch
from .online_estimator import SampleWindow, fit_stiffness
from .pose_wrench import PoseWrenchEstimator
from .ros.diagnostics import OK, WARN, create_diagnostics_publisher, diagnostic_array
from .ros.drops import InputDrops
from .ros.parameters import declare_arm_config, declare_parameters
from .ros.polled_subscription import PolledSubscription
from .ros.qos import limb_qos
from .ros.spin import spin_node
from .ros.stamps import time_from_seconds

_SPECS = spec_table(STIFFNESS_ESTIMATOR_PARAMETERS)


class StiffnessEstimatorNode(Node):
    """Thin ROS wrapper around PoseWrenchEstimator and online_estimator.fit_stiffness."""

    def __init__(self, **kwargs) -> None:
        super().__init__("stiffness_estimator", **kwargs)
        config = declare_arm_config(self)
        self.values = declare_parameters(self, STIFFNESS_ESTIMATOR_PARAMETERS)
        self._estimator = PoseWrenchEstimator(config)
        self._batch = LimbStateBatch(config)
        self._decode = JointStateDecoder()
        self._window = SampleWindow(int(self.values["max_samples"]))
        self._history = EstimateHistory()
        self._drops = InputDrops()
        self._pub = self.create_publisher(StiffnessEstimate, "stiffness_estimate", 10)
        self._diag_pub = create_diagnostics_publisher(self)
        self._limb_states = PolledSubscription(
            self, JointState, "limb_states", limb_qos(int(self.values["input_queue"])), raw=True)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(1.0 / float(self.values["publish_rate"]), self._on_timer)
        self.create_timer(1.0, self._publish_diagnostics)
        self._last: StiffnessEstimate | None = None

    def _take_limb_states(self) -> None:
        """Every limb state queued since the last fit -> (t, pose, wrench) samples of the window, in
        columns (LimbStateBatch); the samples it does not take one by one (_general_sample)."""
        taken = self._limb_states.take_all()
        if taken:
            self._window.add_many(*self._batch.samples([data for data, _info in taken], self._general_sample))

    def _general_sample(self, data: bytes):
        """(t, pose, wrench) of one raw limb state, or None when refused (counted by reason)."""
        accepted = self._drops.accept(data, self._decode, self._pose_and_wrench)
        if accepted is None:
            return None
        sample, (pose, wrench) = accepted
        return sample.stamp_ns * 1e-9, pose, wrench

    def _pose_and_wrench(self, sample):
        return self._estimator.from_limb_state(sample.name, sample.position, sample.effort)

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
            stderr = fit.stderr
            if fit.valid:
                self._history.add(fit.t_start, fit.t_end, float(v["window_s"]), fit.stiffness)
                stderr = published_stderr(stderr, self._history.spread(fit.t_end, float(v["window_s"])))
            msg.stiffness = fit.stiffness.ravel().tolist()
            msg.stderr = stderr.ravel().tolist()
            msg.residual_rms = fit.residual_rms
            msg.samples = fit.samples
            msg.window_start = time_from_seconds(fit.t_start)
            msg.window_end = time_from_seconds(fit.t_end)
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
        level = OK if last.valid else WARN
        dropped = self._drops.total
        values = {"samples": str(last.samples), "residual_rms": f"{last.residual_rms:.4g}",
                  "dropped_inputs": str(dropped)}
        values.update({f"dropped.{kind}": str(n) for kind, n in self._drops.counts.items() if n})
        if dropped:
            values["last_drop"] = self._drops.last
        message = "estimating" if last.valid else last.message
        self._diag_pub.publish(diagnostic_array(self, "stiffness estimate", level, message, values))


def main(args=None) -> int:
    return spin_node(StiffnessEstimatorNode, args, "stiffness_estimator")


if __name__ == "__main__":
    sys.exit(main())
