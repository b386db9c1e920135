"""limb_driver: the simulated arm as a ROS 2 node, publishing what the encoders of the real limbs report.

Publishes `limb_states` (JointState, limb_1..3: l [m], l' [m/s], F [N]) every simulation step (1 kHz),
`sim/ee_pose` (ground truth, PoseStamped in arm_base) at pose_rate and `/diagnostics` (rate, timing,
rejected inputs, mode). Subscribes `actuator_setpoints` (JointState, r_des [m]; taken from the queue
at each step, as a drive reads its latest command each cycle, so no executor wake-up per message) and
`sim/external_wrench` (WrenchStamped, arm_base, reference point, held until the next message).

Model and integration (compliant_arm_sim.simulator): each step of 1/rate seconds (1 ms by default)
holds the actuator setpoints (zero-order hold) and advances, per substep h = step / substeps
(1 by default), the three 24 Hz servos with the exact discretisation of their linear loop (matrix
exponential at h/2 and h; no step-size limit from the stiff servo) and the mechanism (end effector
+ end masses on the exact nonlinear kinematics) with classical 4th-order Runge-Kutta fed by those
servo states; clamped and rigid-operator modes prescribe the pose exactly. With the default
constants the fastest mechanism modes are the operator/grasp couplings at about 30 Hz (limbs
8.4 Hz, wall 20 Hz), so omega h <= 0.3 at 1 ms, where RK4 is accurate to ~(omega h)^6/144 per step
and slightly dissipative; stiffer walls or grips want more `substeps` (omega_max h < 0.5). The same
model runs without ROS in compliant_arm_sim.batch.

Timing: a 1 ms timer on the EventsExecutor wakes the loop; each wake runs as many simulator steps as the
monotonic clock says are due (Pacer), so the simulation keeps real time on average even when a wake
is late. Stamps are simulated time mapped onto the ROS clock at start-up (plus any skipped time), so
consecutive limb_states stamps are exactly one step apart. set_parameters requests are taken after
a step's publication, one at most every 2 ms (compliant_arm_control.ros.slack_parameter_updates), so in
arm_container a flood of updates sent to the driver cannot take the loop's thread.
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from compliant_arm_control.joint_state_cdr import JointStateDecodeError, JointStateDecoder, JointStateEncoder
from compliant_arm_control.ros.diagnostics import (
    ERROR,
    OK,
    WARN,
    create_diagnostics_publisher,
    diagnostic_array,
)
from compliant_arm_control.ros.parameters import declare_arm_config, declare_parameters
from compliant_arm_control.ros.polled_subscription import PolledSubscription
from compliant_arm_control.ros.raw_publish import raw_publisher
from compliant_arm_control.ros.slack_parameter_updates import SlackParameterUpdates
from compliant_arm_control.ros.spin import spin_node
from compliant_arm_control.stamped_cdr import PoseStampedEncoder

from .driver_core import LIMB_NAMES, Pacer, TimingMonitor, in_stroke_setpoints, parse_setpoints, parse_wrench
from .driver_parameters import ENVIRONMENT_PARAMETERS, limb_driver_parameter_specs
from .environment import EnvironmentConfigError, EnvironmentSettings
from .sensors import SensorSettings
from .simulator import SimulationError, Simulator

# limb_states publisher history [messages]; other topics keep depth 10
STATES_HISTORY = 100
_NONE_CLAMPED = (False, False, False)


class LimbDriver(Node):
    """Thin ROS wrapper around compliant_arm_sim.simulator.Simulator."""

    def __init__(self, **kwargs) -> None:
        super().__init__("limb_driver", **kwargs)
        self.config = declare_arm_config(self)
        values = declare_parameters(self, limb_driver_parameter_specs(self.config))
        self.env_settings = EnvironmentSettings.from_parameters({k: values[k] for k in ENVIRONMENT_PARAMETERS})
        self.sensor_settings = SensorSettings(values["sensor.noise_length"], values["sensor.noise_deflection"],
                                              values["sensor.seed"], values["sensor.velocity_cutoff"])
        self.period = 1.0 / values["rate"]
        self.substeps = values["substeps"]
        self.frame_id = values["frame_id"]
        self.pose_every = max(1, round(values["rate"] / values["pose_rate"]))
        self._stroke = (self.config.limbs.stroke_min, self.config.limbs.stroke_max)
        self.sim = self._new_simulator()

        self.counters = {"setpoints_received": 0, "setpoints_rejected": 0, "setpoints_clamped": 0,
                         "wrenches_received": 0, "wrenches_rejected": 0, "simulation_faults": 0,
                         "environment_changes": 0, "environment_refusals": 0}
        self.last_rejection = ""
        self.last_fault = ""
        self._refused_at_last_report = 0
        self.stroke_saturated = (False, False, False)

        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        # 100 ms of history at 1 kHz: a subscriber stalled on a busy machine catches up instead of losing samples
        self.states_pub = self.create_publisher(
            JointState, "limb_states", QoSProfile(depth=STATES_HISTORY, reliability=ReliabilityPolicy.RELIABLE))
        self.pose_pub = self.create_publisher(PoseStamped, "sim/ee_pose", qos)
        self._publish_state = raw_publisher(self.states_pub)
        self.diag_pub = create_diagnostics_publisher(self)
        self._setpoints = PolledSubscription(self, JointState, "actuator_setpoints", qos, raw=True)
        self._decode_setpoints = JointStateDecoder()
        self.create_subscription(WrenchStamped, "sim/external_wrench", self._on_wrench, qos)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # set_parameters answered after a step's publication, at a bounded rate: in arm_container a flood
        # of updates sent to the driver must not take the loop's thread either
        self._parameter_updates = SlackParameterUpdates(self)

        # published raw (JointStateEncoder): half of rclpy's cost of publishing the message
        self._encode_state = JointStateEncoder(LIMB_NAMES, lengths=(3, 3, 3))
        self._encode_pose = PoseStampedEncoder(self.frame_id)  # raw, as limb_states
        self._start_ros_ns = self.get_clock().now().nanoseconds
        self.pacer = Pacer(self.period, time.monotonic(), values["max_catch_up_steps"])
        self.timing = TimingMonitor(self.period, window=max(100, int(2.0 / self.period)))
        # the context stays valid while callbacks run: ros.spin stops the loop before shutting it down
        self.create_timer(self.period, self._run_due_steps)
        self.create_timer(values["diagnostics_period"], self._publish_diagnostics)
        self.get_logger().info(
            f"limb_driver: {1.0 / self.period:.0f} Hz, mode {self.env_settings.mode}, "
            f"{self.substeps} RK4 substep(s), arm home {self.config.geometry.home_pose.tolist()}")

    def destroy_node(self) -> None:
        self._setpoints.destroy()
        self._parameter_updates.destroy()
        super().destroy_node()

    def _new_simulator(self) -> Simulator:
        return Simulator(self.config, step=self.period, substeps=self.substeps, sensors=self.sensor_settings,
                         environment=self.env_settings)

    # --- loop ---------------------------------------------------------------------------------------
    def _run_due_steps(self) -> None:
        pacer, monotonic = self.pacer, time.monotonic
        count = pacer.due(monotonic())
        if count:
            self._take_setpoints()
        for _ in range(count):
            try:
                reading = self.sim.step()
            except SimulationError as exc:
                self.counters["simulation_faults"] += 1
                self.last_fault = str(exc)
                self.get_logger().error(f"{exc}; restarting the simulation at home")
                self._restart_simulation()
                reading = self.sim.reading
            pacer.done()
            stamp_ns = self._start_ros_ns + round((reading.t + pacer.slip) * 1e9)
            self._publish_state(self._encode_state(stamp_ns, reading.lengths, reading.velocities, reading.forces))
            self.timing.record(monotonic(), pacer.ideal_time(pacer.steps))
            if self.sim.steps % self.pose_every == 0:
                self._publish_pose(stamp_ns)
        if count:  # the step's state is out: the slack until the next one
            self._parameter_updates.serve_next()

    def _restart_simulation(self) -> None:
        sim = self._new_simulator()
        sim.set_actuator_setpoints(self.sim.actuator_setpoints)
        sim.set_external_wrench(self.sim.external_wrench)
        self.sim = sim

    def _publish_pose(self, stamp_ns: int) -> None:
        self.pose_pub.publish(self._encode_pose(stamp_ns, *self.sim.pose))

    # --- inputs -------------------------------------------------------------------------------------
    def _take_setpoints(self) -> None:
        """Apply every actuator_setpoints message queued since the last step, in order (the last one holds)."""
        decode = self._decode_setpoints
        for data, _info in self._setpoints.take_all():
            try:
                sample = decode(data)
            except JointStateDecodeError as exc:
                self.counters["setpoints_received"] += 1
                self._reject("setpoints_rejected", f"actuator_setpoints refused: {exc}")
                continue
            self._on_setpoints(sample.name, sample.position)

    def _on_setpoints(self, names, positions) -> None:
        self.counters["setpoints_received"] += 1
        lo, hi = self._stroke
        fast = in_stroke_setpoints(names, positions, lo, hi)
        if fast is not None:  # every cycle: limb order, within the stroke, nothing to clamp or report
            self.stroke_saturated = _NONE_CLAMPED
            self.sim.set_checked_setpoints(fast)
            return
        decision = parse_setpoints(names, positions, lo, hi)
        if not decision.accepted:
            self._reject("setpoints_rejected", f"actuator_setpoints refused: {decision.reason}")
            return
        if any(decision.clamped):
            self.counters["setpoints_clamped"] += 1
            self.last_rejection = f"actuator_setpoints: {decision.reason}"
        self.stroke_saturated = decision.clamped
        self.sim.set_actuator_setpoints(decision.setpoints)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.counters["wrenches_received"] += 1
        wrench, reason = parse_wrench(msg.header.frame_id, msg.wrench.force.x, msg.wrench.force.y,
                                      msg.wrench.torque.z)
        if wrench is None:
            self._reject("wrenches_rejected", f"sim/external_wrench refused: {reason}")
            return
        self.sim.set_external_wrench(wrench)

    def _reject(self, counter: str, text: str) -> None:
        self.counters[counter] += 1
        self.last_rejection = text
        self.get_logger().warning(text, throttle_duration_sec=1.0)

    def _on_set_parameters(self, params) -> SetParametersResult:
        changes = {}
        for p in params:
            if p.name in ENVIRONMENT_PARAMETERS:
                value = p.value
                changes[p.name] = value if isinstance(value, (str, bool, int, float)) else [float(v) for v in value]
        if not changes:
            return SetParametersResult(successful=True)
        try:
            settings = EnvironmentSettings.from_parameters(changes, base=self.env_settings)
        except EnvironmentConfigError as exc:
            self.counters["environment_refusals"] += 1
            return SetParametersResult(successful=False, reason=str(exc))
        if settings != self.env_settings:
            self.env_settings = settings
            self.sim.set_environment(settings)
            self.counters["environment_changes"] += 1
            self.get_logger().info(f"environment: {settings.mode} (changed {', '.join(sorted(changes))})")
        return SetParametersResult(successful=True)

    # --- diagnostics --------------------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        timing = self.timing.summary()
        target = 1.0 / self.period
        level, problems = OK, []
        if self.last_fault:
            level = ERROR
            problems.append(f"simulation fault: {self.last_fault}")
        if timing["rate"] and timing["rate"] < 0.95 * target:
            level = max(level, WARN)
            problems.append(f"rate {timing['rate']:.0f} Hz below {target:.0f} Hz")
        refused = self.counters["setpoints_rejected"] + self.counters["wrenches_rejected"]
        if refused > self._refused_at_last_report:
            level = max(level, WARN)
            problems.append(f"{refused - self._refused_at_last_report} input(s) refused: {self.last_rejection}")
        self._refused_at_last_report = refused
        message = "; ".join(problems) or f"running, mode {self.env_settings.mode}"
        values = {
            "mode": self.env_settings.mode,
            "sim_time": f"{self.sim.t:.3f}",
            "rate_hz": f"{timing['rate']:.1f}",
            "target_rate_hz": f"{target:.1f}",
            "interval_dev_p99_us": f"{timing['interval_p99_dev'] * 1e6:.0f}",
            "lateness_p50_us": f"{timing['lateness_p50'] * 1e6:.0f}",
            "lateness_p99_us": f"{timing['lateness_p99'] * 1e6:.0f}",
            "lateness_max_us": f"{timing['lateness_max'] * 1e6:.0f}",
            # the worst step's limb_states stamp (as the step stamps it: start + due time since the pacer's start)
            "lateness_max_stamp_ns": "" if math.isnan(timing["lateness_max_ideal"]) else
            str(self._start_ros_ns + round((timing["lateness_max_ideal"] - self.pacer.start) * 1e9)),
            "overruns": str(self.pacer.overruns),
            "skipped_time_s": f"{self.pacer.slip:.3f}",
            **{k: str(v) for k, v in self.counters.items()},
            "last_rejection": self.last_rejection,
            "last_fault": self.last_fault,
            "actuator_setpoints": ", ".join(f"{v:.6f}" for v in self.sim.actuator_setpoints),
            "stroke_saturated": ", ".join(str(b).lower() for b in self.stroke_saturated),
            "external_wrench": ", ".join(f"{v:.4g}" for v in self.sim.external_wrench),
        }
        self.diag_pub.publish(diagnostic_array(self, "simulation", level, message, values, "compliant_arm_sim"))


def main(args=None) -> int:
    """Run limb_driver until SIGINT/SIGTERM (exit 0); exit code 2 on a configuration error."""
    return spin_node(LimbDriver, args, "limb_driver")


if __name__ == "__main__":
    sys.exit(main())
