"""arm_markers: limb_states (+ controller_status, stiffness_estimate) -> arm_markers (MarkerArray, frame arm_base).

Subscribes  limb_states (sensor_msgs/JointState), controller_status (compliant_arm_msgs/ControllerStatus: applied
            K, saturation flags), stiffness_estimate (compliant_arm_msgs/StiffnessEstimate: K-hat). All three
            are polled with a history of one (PolledSubscription): at publish_rate the newest sample is taken,
            so the 1 kHz input costs no executor wake-up and no Python work per message.
Publishes   arm_markers (visualization_msgs/MarkerArray) at publish_rate, stamped with the limb state's stamp
            (the static workspace outline once a second); one DELETEALL when limb_states stop for input_timeout.
The geometry is the wrench estimator's (arm_drawing -> controller_core.PoseWrenchEstimator).

`ArmMarkerPublisher(node, config, values)` is the whole feature and can be hosted by another node (e.g.
wrench_estimator): it only adds its subscriptions, publisher and timer to `node`; the host declares the
parameters with `declare_marker_parameters(node, prefix="markers.")`, or calls `host_markers(node, config)`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

from .arm_config import ArmConfig
from .arm_drawing import ArmDrawer, DrawingScales, workspace_outline
from .arm_markers import MarkerPool, MarkerStyle, arm_markers, clear_markers
from .controller_parameters import ParameterSpec
from .joint_state_cdr import JointStateDecodeError, JointStateDecoder
from .ros.parameters import declare_arm_config, declare_parameters
from .ros.polled_subscription import PolledSubscription
from .ros.qos import limb_qos
from .ros.spin import spin_node
from .ros.stamps import set_stamp
from .safety import InvalidLimbState

ARM_MARKERS_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("frame_id", "string", "arm_base", "Frame of the markers.", read_only=True),
    ParameterSpec("diagnostics_period", "double", 1.0, "Period of the /diagnostics report.",
                  units="s", min_value=0.05, max_value=60.0, read_only=True),
    ParameterSpec("publish_rate", "double", 30.0, "Rate of arm_markers.", units="Hz", min_value=1.0,
                  max_value=200.0, read_only=True),
    ParameterSpec("input_timeout", "double", 0.5,
                  "No limb_states for this long: one DELETEALL, the arm disappears from the viewer.",
                  units="s", min_value=0.05, max_value=60.0, read_only=True),
    ParameterSpec("status_timeout", "double", 1.0,
                  "controller_status / stiffness_estimate older than this are no longer drawn.",
                  units="s", min_value=0.05, max_value=60.0, read_only=True),
    ParameterSpec("force_range", "double", 0.0,
                  "Limb force drawn in the full compression (red) / extension (blue) colour; 0: K_act x half "
                  "the stroke.", units="N", min_value=0.0, max_value=1.0e5, read_only=True),
    ParameterSpec("force_scale", "double", 0.005, "Length of the external force arrow per newton.",
                  units="m/N", min_value=0.0, max_value=10.0, read_only=True),
    ParameterSpec("moment_scale", "double", 0.5, "Angle of the moment arc per newton metre (at most 1.9 pi).",
                  units="rad/(N m)", min_value=0.0, max_value=100.0, read_only=True),
    ParameterSpec("stiffness_scale", "double", 3.0e-5,
                  "Semi-axis of the force ellipse {K_tt u : |u| = 1} per N/m of eigenvalue.",
                  units="m/(N/m)", min_value=0.0, max_value=1.0, read_only=True),
    ParameterSpec("deflection_scale", "double", 5.0, "Drawn spring shortening per metre of spring compression.",
                  units="1", min_value=0.0, max_value=1000.0, read_only=True),
    ParameterSpec("line_width", "double", 0.006, "Width of the limb lines (others in proportion).",
                  units="m", min_value=1.0e-4, max_value=0.1, read_only=True),
)


def declare_marker_parameters(node: Node, prefix: str = "") -> dict:
    """Declare ARM_MARKERS_PARAMETERS on `node` (named prefix + name, e.g. "markers." in a host node whose own
    parameters would clash) and return their values by unprefixed name."""
    specs = [replace(spec, name=prefix + spec.name) for spec in ARM_MARKERS_PARAMETERS]
    return {name[len(prefix):]: value for name, value in declare_parameters(node, specs).items()}


HOSTED_MARKERS_ENABLED = ParameterSpec(
    "markers.enabled", "bool", True,
    "Publish arm_markers from this node (the marker publisher hosted here; do not run the arm_markers node too).",
    read_only=True)


def host_markers(node: Node, config: ArmConfig) -> ArmMarkerPublisher | None:
    """The marker publisher added to a host node (wrench_estimator): parameters `markers.enabled` and
    `markers.<name>` of ARM_MARKERS_PARAMETERS; None when markers.enabled is false."""
    if not declare_parameters(node, [HOSTED_MARKERS_ENABLED])["markers.enabled"]:
        return None
    return ArmMarkerPublisher(node, config, declare_marker_parameters(node, "markers."))


def _latest(subscription: PolledSubscription):
    taken = subscription.take_all()
    return taken[-1][0] if taken else None


class ArmMarkerPublisher:
    """Adds the arm_markers publisher, its three polled inputs and its timer to `node`."""

    def __init__(self, node: Node, config: ArmConfig, values: dict) -> None:
        self._node = node
        self._values = values
        scales = DrawingScales.for_arm(config, force_range=values["force_range"],
                                       deflection_scale=values["deflection_scale"])
        self._drawer = ArmDrawer(config, scales)
        self._style = MarkerStyle(line_width=values["line_width"], force_scale=values["force_scale"],
                                  moment_scale=values["moment_scale"], stiffness_scale=values["stiffness_scale"])
        self._workspace = workspace_outline(config)
        self._pool = MarkerPool()
        self._static_every = max(1, round(values["publish_rate"]))
        one = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)
        self._limb_states = PolledSubscription(node, JointState, "limb_states", limb_qos(1), raw=True)
        self._status_sub = PolledSubscription(node, ControllerStatus, "controller_status", one)
        self._estimate_sub = PolledSubscription(node, StiffnessEstimate, "stiffness_estimate", one)
        self._pub = node.create_publisher(MarkerArray, "arm_markers", 10)
        self._decode = JointStateDecoder()
        self._header = Header(frame_id=values["frame_id"])
        self._status = self._estimate = None
        self._status_time = self._estimate_time = self._input_time = -float("inf")
        self._shown = False
        self.published = 0
        self.dropped = 0
        self._dropped_reported = 0
        self._last_drop = ""
        self._diag_pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        node.create_timer(1.0 / values["publish_rate"], self._on_timer)
        node.create_timer(values["diagnostics_period"], self._publish_diagnostics)

    def destroy(self) -> None:
        for sub in (self._limb_states, self._status_sub, self._estimate_sub):
            sub.destroy()

    def _take_inputs(self, now: float):
        """The newest limb state (bytes or None); controller_status / stiffness_estimate kept while fresh."""
        if (status := _latest(self._status_sub)) is not None:
            self._status, self._status_time = status, now
        if (estimate := _latest(self._estimate_sub)) is not None:
            self._estimate, self._estimate_time = estimate, now
        timeout = self._values["status_timeout"]
        status = self._status if now - self._status_time <= timeout else None
        estimate = self._estimate if now - self._estimate_time <= timeout else None
        return _latest(self._limb_states), status, estimate

    def _on_timer(self) -> None:
        now = time.monotonic()
        data, status, estimate = self._take_inputs(now)
        if data is None:
            if self._shown and now - self._input_time > self._values["input_timeout"]:
                self._header.stamp = self._node.get_clock().now().to_msg()
                self._pub.publish(clear_markers(self._header))
                self._shown = False
            return
        try:
            sample = self._decode(data)
            picture = self._drawer.picture_of_state(sample.name, sample.position, sample.effort)
        except (JointStateDecodeError, InvalidLimbState) as exc:
            self.dropped += 1
            self._last_drop = str(exc)
            return
        self._input_time = now
        set_stamp(self._header, sample.stamp_ns)
        saturated = (False, False, False)
        commanded = None
        if status is not None:
            saturated = tuple(a or b for a, b in zip(status.stroke_saturated, status.speed_saturated, strict=True))
            commanded = status.applied_stiffness
        k_hat = estimate.stiffness if estimate is not None and estimate.valid else None
        # the workspace outline never changes: with the first picture and then once a second (a quarter of the cost)
        workspace = self._workspace if not self._shown or self.published % self._static_every == 0 else None
        self._pub.publish(arm_markers(self._header, picture, force_range=self._drawer.scales.force_range,
                                      saturated=saturated, commanded=commanded, estimate=k_hat,
                                      workspace=workspace, style=self._style, pool=self._pool))
        self._shown = True
        self.published += 1


    def _publish_diagnostics(self) -> None:
        new = self.dropped - self._dropped_reported
        self._dropped_reported = self.dropped
        if new:
            level, message = DiagnosticStatus.WARN, f"{new} limb states not drawn since the last report: {self._last_drop}"
        elif not self._shown:
            level, message = DiagnosticStatus.OK, "waiting for limb_states"
        else:
            level, message = DiagnosticStatus.OK, "drawing"
        values = [KeyValue(key="published", value=str(self.published)),
                  KeyValue(key="dropped_inputs", value=str(self.dropped))]
        status = DiagnosticStatus(level=level, name=f"{self._node.get_name()}: arm markers", message=message,
                                  hardware_id="compliant_arm", values=values)
        header = Header(stamp=self._node.get_clock().now().to_msg())
        self._diag_pub.publish(DiagnosticArray(header=header, status=[status]))


class ArmMarkersNode(Node):
    """The marker publisher as a node of its own."""

    def __init__(self, **kwargs) -> None:
        super().__init__("arm_markers", **kwargs)
        config = declare_arm_config(self)
        values = declare_marker_parameters(self)
        self._markers = ArmMarkerPublisher(self, config, values)

    def destroy_node(self) -> None:
        self._markers.destroy()
        super().destroy_node()


def main(args=None) -> int:
    return spin_node(ArmMarkersNode, args, "arm_markers")


if __name__ == "__main__":
    sys.exit(main())
