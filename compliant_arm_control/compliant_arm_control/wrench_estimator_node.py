"""wrench_estimator: limb_states -> ee_pose (forward kinematics) and ee_wrench (-B F), at the input rate.

Subscribes  limb_states (sensor_msgs/JointState: l [m], F [N]; raw, decoded by joint_state_cdr, which
            costs a fifth of rclpy's conversion to a Python message), taken every batch_period
            (PolledSubscription) or, with batch_period 0, one callback per sample.
Publishes   ee_pose (geometry_msgs/PoseStamped, frame arm_base, yaw = theta),
            ee_wrench (geometry_msgs/WrenchStamped: external wrench on the end effector at rest),
            both stamped with the input's stamp; /diagnostics every diagnostics_period.
Limb lengths that no assembly satisfies, lengths and forces that no actuator position within the
stroke explains, and malformed samples give no output and are counted.
"""

from __future__ import annotations

import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from .controller_core import PoseWrenchEstimator
from .controller_parameters import WRENCH_ESTIMATOR_PARAMETERS, declare_parameters
from .joint_state_cdr import JointStateDecodeError, JointStateDecoder
from .polled_subscription import PolledSubscription
from .ros_arm_config import PUBLISHER_HISTORY, declare_arm_config, limb_qos, set_stamp, spin_node
from .safety import DROP_REASONS, InvalidLimbState

BATCH_QUEUE = 1000  # limb_states held between batches [messages]


class WrenchEstimatorNode(Node):
    """Thin ROS wrapper around PoseWrenchEstimator."""

    def __init__(self, **kwargs) -> None:
        super().__init__("wrench_estimator", **kwargs)
        config = declare_arm_config(self)
        values = declare_parameters(self, WRENCH_ESTIMATOR_PARAMETERS)
        self._estimator = PoseWrenchEstimator(config)
        self._decode = JointStateDecoder()
        self._pose = PoseStamped()
        self._pose.header.frame_id = values["frame_id"]
        self._wrench = WrenchStamped()
        self._wrench.header.frame_id = values["frame_id"]
        self._pose_pub = self.create_publisher(PoseStamped, "ee_pose", limb_qos(PUBLISHER_HISTORY))
        self._wrench_pub = self.create_publisher(WrenchStamped, "ee_wrench", limb_qos(PUBLISHER_HISTORY))
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._batched = None
        if values["batch_period"] > 0.0:
            # a second of 1 kHz input: headroom for a late timer on a busy machine
            self._batched = PolledSubscription(self, JointState, "limb_states", limb_qos(BATCH_QUEUE), raw=True)
            # on the steady clock: under use_sim_time a paused or ended replay must not hold samples back
            self.create_timer(values["batch_period"], self._on_batch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.create_subscription(JointState, "limb_states", self._on_limb_states, limb_qos(), raw=True)
        self.create_timer(values["diagnostics_period"], self._publish_diagnostics)
        self._published = 0
        self._drops = dict.fromkeys(DROP_REASONS, 0)
        self._drops_reported = 0
        self._last_drop = ""

    def _on_batch(self) -> None:
        for data, _info in self._batched.take_all():
            self._on_limb_states(data)

    def destroy_node(self) -> None:
        if self._batched is not None:
            self._batched.destroy()
        super().destroy_node()

    def _on_limb_states(self, data: bytes) -> None:
        try:
            msg = self._decode(data)
            (x, y, theta), (fx, fy, mz) = self._estimator.from_limb_state(msg.name, msg.position, msg.effort)
        except JointStateDecodeError as exc:
            self._drops["malformed"] += 1
            self._last_drop = str(exc)
            return
        except InvalidLimbState as exc:
            self._drops[exc.kind] += 1
            self._last_drop = str(exc)
            return
        pose = self._pose
        set_stamp(pose.header, msg.stamp_ns)
        p, q = pose.pose.position, pose.pose.orientation
        p.x, p.y = x, y
        q.z, q.w = math.sin(0.5 * theta), math.cos(0.5 * theta)
        wrench = self._wrench
        set_stamp(wrench.header, msg.stamp_ns)
        wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.torque.z = fx, fy, mz
        self._pose_pub.publish(pose)
        self._wrench_pub.publish(wrench)
        self._published += 1

    def _publish_diagnostics(self) -> None:
        dropped = sum(self._drops.values())
        new = dropped - self._drops_reported
        self._drops_reported = dropped
        if new:
            level, message = DiagnosticStatus.WARN, f"{new} limb states dropped since the last report: {self._last_drop}"
        else:
            level, message = DiagnosticStatus.OK, "running"
        values = [KeyValue(key="published", value=str(self._published)),
                  KeyValue(key="dropped_inputs", value=str(dropped))]
        values += [KeyValue(key=f"dropped.{kind}", value=str(n)) for kind, n in self._drops.items()]
        status = DiagnosticStatus(level=level, name=f"{self.get_name()}: pose and wrench", message=message,
                                  hardware_id="compliant_arm", values=values)
        header = Header(stamp=self.get_clock().now().to_msg())
        self._diag_pub.publish(DiagnosticArray(header=header, status=[status]))


def main(args=None) -> None:
    sys.exit(spin_node(WrenchEstimatorNode, args))


if __name__ == "__main__":
    main()
