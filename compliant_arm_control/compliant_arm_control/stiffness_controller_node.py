"""stiffness_controller: limb_states + Cartesian stiffness K -> actuator_setpoints (eq 47), every input.

Subscribes  limb_states (sensor_msgs/JointState: l [m], F [N]); target_pose, target_wrench,
            stiffness_command (ros.target_stream_inputs: streamed equilibrium, wrench and K).
Publishes   actuator_setpoints (JointState, position = r_des [m], stamped with the input's stamp),
            controller_status (compliant_arm_msgs/ControllerStatus, status_rate), /diagnostics.
Parameters  controller_parameters.STIFFNESS_CONTROLLER_PARAMETERS and arm.* (config/arm.yaml);
            cartesian_stiffness etc. change at runtime through the parameter services, validated whole,
            answered in the loop's slack (ros.slack_parameter_updates).
The control law runs in the subscription callback (no timer). A status_rate timer checks for stale input
and reports (controller_status, /diagnostics); while cycles run, the report is made in a cycle's slack
instead (ros.slack_status), so it never sits in front of an arriving limb state.
"""

from __future__ import annotations

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

from compliant_arm_msgs.msg import ControllerStatus

from .controller_core import StiffnessControllerCore, default_parameters
from .controller_parameters import STIFFNESS_CONTROLLER_PARAMETERS
from .controller_status_cdr import ControllerStatusEncoder
from .joint_state_cdr import JointStateDecodeError, JointStateDecoder, JointStateEncoder
from .ros.parameters import declare_arm_config, declare_parameters
from .ros.qos import PUBLISHER_HISTORY, limb_qos
from .ros.raw_publish import raw_publisher
from .ros.slack_parameter_updates import SlackParameterUpdates
from .ros.slack_status import StatusSchedule
from .ros.spin import spin_node
from .ros.target_stream_inputs import TargetStreamInputs
from .ros.update_log import UpdateLog
from .safety import LIMB_NAMES, InvalidLimbState, LimbStateCheck, plausible_actuator_range

DIAGNOSTICS_PERIOD = 1.0  # [s] between /diagnostics reports unless the level changes
# [s] without a cycle after which the status timer does the slack's work itself (streams, parameter updates)
STREAMS_IDLE_AFTER = 0.02


class _StreamFields:
    """The stream fields of a ControllerStatus as plain attributes: what TargetStreamInputs.fill_status sets."""


class StiffnessControllerNode(Node):
    """Thin ROS wrapper around StiffnessControllerCore."""

    def __init__(self, **kwargs) -> None:
        super().__init__("stiffness_controller", **kwargs)
        config = declare_arm_config(self)
        values = declare_parameters(self, STIFFNESS_CONTROLLER_PARAMETERS, default_parameters(config))
        self.core = StiffnessControllerCore(config, values)
        self._names = {spec.name for spec in STIFFNESS_CONTROLLER_PARAMETERS}
        self._max_force = float(values["max_limb_force"])
        limbs = config.limbs
        # names, sizes, finiteness, max_limb_force, then the actuator positions l and F imply
        self._check_state = LimbStateCheck(limbs.spring_stiffness, limbs.free_length,
                                           plausible_actuator_range(limbs.stroke_min, limbs.stroke_max),
                                           self._max_force)
        self._last_drop = ""
        self._last_cycle = -float("inf")  # monotonic time of the last setpoint published by a cycle

        # published raw (JointStateEncoder): half of rclpy's cost of publishing the message
        self._encode_setpoints = JointStateEncoder(LIMB_NAMES, lengths=(3, 0, 0))
        self._setpoint_pub = self.create_publisher(JointState, "actuator_setpoints", limb_qos(PUBLISHER_HISTORY))
        self._publish_setpoints = raw_publisher(self._setpoint_pub)
        # raw (controller_status_cdr): building the Python message cost about 100 µs a report
        self._encode_status = ControllerStatusEncoder("arm_base")
        self._status_pub = self.create_publisher(ControllerStatus, "controller_status", 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        # raw + joint_state_cdr: a fifth of the cost of rclpy's conversion to a Python message
        self.create_subscription(JointState, "limb_states", self._on_limb_states, limb_qos(), raw=True)
        self._decode = JointStateDecoder()
        self._update_log = UpdateLog(self.get_logger())
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # set_parameters answered in the cycle's slack, at a bounded rate: a flood cannot take the loop
        self._parameter_updates = SlackParameterUpdates(self)
        self._streams = TargetStreamInputs(self, self.core)  # target_pose, target_wrench, stiffness_command
        # the report's place, tick or slack; the timer keeps its rate and does it all while no cycle runs
        self._status_schedule = StatusSchedule()
        self.create_timer(1.0 / float(values["status_rate"]), self._on_timer)
        self._last_level = -1
        self._last_diag = 0.0
        self.get_logger().info(
            f"stiffness_controller ready: mode {values['mode']}, K = {values['cartesian_stiffness']} (SI)"
        )

    def _on_limb_states(self, data: bytes) -> None:
        now = time.monotonic()
        try:
            msg = self._decode(data)
            lengths, forces = self._check_state(msg.name, msg.position, msg.effort)
        except JointStateDecodeError as exc:
            self.core.drop("malformed")
            self._last_drop = str(exc)
            return
        except InvalidLimbState as exc:
            self.core.drop(exc.kind)
            self._last_drop = str(exc)
            return
        out = self.core.step(lengths, forces, msg.stamp_ns, now)
        if out is None:
            return
        self._publish_setpoints(self._encode_setpoints(msg.stamp_ns, out.setpoints))
        self._last_cycle = now
        # in the cycle's slack (the setpoint is out, the next state 1 ms away): one piece of work at most,
        # a stream's stage first (its commit must follow its verdict), then the status report a tick owes
        # (it keeps status_rate), then a parameter update (rate-limited, one more cycle is nothing to it)
        if not self._streams.handle_waiting(now):
            if self._status_schedule.take():
                self._queue_status()
            else:
                self._parameter_updates.serve_next(now)

    def destroy_node(self) -> None:
        self._streams.destroy()
        self._parameter_updates.destroy()
        super().destroy_node()

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        changes = {p.name: p.value for p in parameters if p.name in self._names}
        if not changes:
            return SetParametersResult(successful=True)
        now = time.monotonic()
        result = self.core.request_update(changes, now)
        if result.internal_error:  # refused by the core's last-line guard: a bug, logged at once
            self.get_logger().error(f"bug in the parameter update path (update refused): {result.reason}")
        if result.successful:
            self._update_log.accepted(changes, now, result.reason)
        else:
            self._update_log.refused(changes, result.reason, now)
        return SetParametersResult(successful=result.successful, reason=result.reason)

    def _on_timer(self) -> None:
        now = time.monotonic()
        if not self._status_schedule.on_tick(now - self._last_cycle):
            return  # a cycle runs: the report is owed to its slack
        self._update_log.flush(now)
        if now - self._last_cycle >= STREAMS_IDLE_AFTER:  # no cycle runs: the slack's work is done here
            self._streams.handle_waiting(now)
            self._parameter_updates.serve_all()
        self._report(now)

    def _queue_status(self) -> None:
        """The report in a task queued behind the events already waiting (the setpoint just published
        reaches an in-process reader first), as the streams' stages are; at once on no executor."""
        executor = self.executor
        if executor is None:
            self._report_in_slack()
        else:
            executor.create_task(self._report_in_slack)

    def _report_in_slack(self) -> None:
        now = time.monotonic()
        self._update_log.flush(now)
        self._report(now)

    def _report(self, now: float) -> None:
        """The stale-input check (holding the actuators when stale), controller_status, /diagnostics."""
        stale = self.core.check_input(now)
        hold = self.core.hold_setpoints() if stale else None
        clock = self.get_clock().now()
        if hold is not None:
            self._setpoint_pub.publish(self._encode_setpoints(clock.nanoseconds, hold))
        snap = self.core.snapshot(now)
        streams = _StreamFields()
        self._streams.fill_status(streams)
        self._status_pub.publish(self._encode_status(clock.nanoseconds, snap, vars(streams)))
        if snap.level != self._last_level or now - self._last_diag >= DIAGNOSTICS_PERIOD:
            self._publish_diagnostics(snap, clock.to_msg())
            self._last_level, self._last_diag = snap.level, now

    def _publish_diagnostics(self, snap, stamp) -> None:
        values = [
            KeyValue(key="mode", value=snap.mode),
            KeyValue(key="cycles", value=str(snap.cycles)),
            KeyValue(key="dropped_inputs", value=str(snap.dropped_inputs)),
            KeyValue(key="condition_number", value=f"{snap.condition_number:.4g}"),
            KeyValue(key="stroke_saturated", value=str(snap.stroke_saturated)),
            KeyValue(key="speed_saturated", value=str(snap.speed_saturated)),
            KeyValue(key="last_drop", value=self._last_drop),
        ] + [KeyValue(key=f"dropped.{kind}", value=str(n)) for kind, n in snap.drops.items()]
        values += self._streams.diagnostic_values()
        status = DiagnosticStatus(
            level=bytes([snap.level]),
            name=f"{self.get_name()}: stiffness control",
            message=snap.fault or f"running ({snap.mode})",
            hardware_id="compliant_arm",
            values=values,
        )
        self._diag_pub.publish(DiagnosticArray(header=Header(stamp=stamp), status=[status]))


def main(args=None) -> int:
    return spin_node(StiffnessControllerNode, args, "stiffness_controller")


if __name__ == "__main__":
    sys.exit(main())
