"""wrench_estimator: limb_states -> ee_pose (forward kinematics) and ee_wrench (-B F), at the input rate.

Subscribes  limb_states (sensor_msgs/JointState: l [m], F [N]; raw, decoded by joint_state_cdr, which
            costs a fifth of rclpy's conversion to a Python message), taken every batch_period
            (PolledSubscription) or, with batch_period 0, one callback per sample.
Publishes   ee_pose (geometry_msgs/PoseStamped, frame arm_base, yaw = theta),
            ee_wrench (geometry_msgs/WrenchStamped: external wrench on the end effector at rest),
            both stamped with the input's stamp and published raw (stamped_cdr: a third of the cost
            of filling and publishing the Python messages); /diagnostics every diagnostics_period.
Limb lengths that no assembly satisfies, lengths and forces that no actuator position within the
stroke explains, and malformed samples give no output and are counted.
Parameter services: with batch_period > 0, set_parameters is taken after a batch, one request a batch
(ros.slack_parameter_updates), so in arm_container a flood of updates cannot take the loop's thread.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from .controller_parameters import WRENCH_ESTIMATOR_PARAMETERS
from .joint_state_cdr import JointStateDecodeError, JointStateDecoder
from .pose_wrench import PoseWrenchEstimator
from .ros.diagnostics import OK, WARN, create_diagnostics_publisher, diagnostic_array
from .ros.drops import InputDrops
from .ros.parameters import declare_arm_config, declare_parameters
from .ros.polled_subscription import PolledSubscription
from .ros.qos import PUBLISHER_HISTORY, limb_qos
from .ros.raw_publish import raw_publisher
from .ros.slack_parameter_updates import SlackParameterUpdates
from .ros.spin import spin_node
from .safety import InvalidLimbState
from .stamped_cdr import PoseStampedEncoder, WrenchStampedEncoder

BATCH_QUEUE = 1000  # limb_states held between batches [messages]


class WrenchEstimatorNode(Node):
    """Thin ROS wrapper around PoseWrenchEstimator."""

    def __init__(self, **kwargs) -> None:
        super().__init__("wrench_estimator", **kwargs)
        config = declare_arm_config(self)
        values = declare_parameters(self, WRENCH_ESTIMATOR_PARAMETERS)
        self._estimator = PoseWrenchEstimator(config)
        self._from_limb_state = self._estimator.from_limb_state
        self._decode = JointStateDecoder()
        self._encode_pose = PoseStampedEncoder(values["frame_id"])
        self._encode_wrench = WrenchStampedEncoder(values["frame_id"])
        self._pose_pub = self.create_publisher(PoseStamped, "ee_pose", limb_qos(PUBLISHER_HISTORY))
        self._wrench_pub = self.create_publisher(WrenchStamped, "ee_wrench", limb_qos(PUBLISHER_HISTORY))
        self._publish_pose, self._publish_wrench = raw_publisher(self._pose_pub), raw_publisher(self._wrench_pub)
        self._diag_pub = create_diagnostics_publisher(self)
        self._batched = None
        self._parameter_updates = None
        if values["batch_period"] > 0.0:
            # a second of 1 kHz input: headroom for a late timer on a busy machine
            self._batched = PolledSubscription(self, JointState, "limb_states", limb_qos(BATCH_QUEUE), raw=True)
            # on the steady clock: under use_sim_time a paused or ended replay must not hold samples back
            self.create_timer(values["batch_period"], self._on_batch, clock=Clock(clock_type=ClockType.STEADY_TIME))
            # set_parameters answered after a batch, at most one a batch: in arm_container a flood of
            # updates sent here must not take the loop's thread (per sample, rclpy answers on arrival)
            self._parameter_updates = SlackParameterUpdates(self)
        else:
            self.create_subscription(JointState, "limb_states", self._on_limb_states, limb_qos(), raw=True)
        self.create_timer(values["diagnostics_period"], self._publish_diagnostics)
        self._published = 0
        self._drops = InputDrops()
        self._drops_reported = 0

    def _on_batch(self) -> None:
        on_sample = self._on_limb_states
        for data, _info in self._batched.take_all():
            on_sample(data)
        self._parameter_updates.serve_next()

    def destroy_node(self) -> None:
        if self._batched is not None:
            self._batched.destroy()
            self._parameter_updates.destroy()
        super().destroy_node()

    def _on_limb_states(self, data: bytes) -> None:
        try:  # InputDrops.accept written out for the sample that passes (every one, 1 kHz)
            msg = self._decode(data)
            (x, y, theta), (fx, fy, mz) = self._from_limb_state(msg.name, msg.position, msg.effort)
        except (JointStateDecodeError, InvalidLimbState):
            # refused: once more through accept, which counts it and keeps its reason (decoding is pure)
            accepted = self._drops.accept(data, self._decode, self._pose_and_wrench)
            if accepted is None:
                return
            msg, ((x, y, theta), (fx, fy, mz)) = accepted
        stamp_ns = msg.stamp_ns
        self._publish_pose(self._encode_pose(stamp_ns, x, y, theta))
        self._publish_wrench(self._encode_wrench(stamp_ns, fx, fy, mz))
        self._published += 1

    def _pose_and_wrench(self, msg):
        return self._estimator.from_limb_state(msg.name, msg.position, msg.effort)

    def _publish_diagnostics(self) -> None:
        dropped = self._drops.total
        new = dropped - self._drops_reported
        self._drops_reported = dropped
        if new:
            level, message = WARN, f"{new} limb states dropped since the last report: {self._drops.last}"
        else:
            level, message = OK, "running"
        values = {"published": str(self._published), "dropped_inputs": str(dropped)}
        values.update({f"dropped.{kind}": str(n) for kind, n in self._drops.counts.items()})
        self._diag_pub.publish(diagnostic_array(self, "pose and wrench", level, message, values))


def main(args=None) -> int:
    return spin_node(WrenchEstimatorNode, args, "wrench_estimator")


if __name__ == "__main__":
    sys.exit(main())
