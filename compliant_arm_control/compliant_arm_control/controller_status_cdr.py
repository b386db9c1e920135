"""compliant_arm_msgs/ControllerStatus as raw CDR, without rclpy: what stiffness_controller publishes.

Building the Python message cost about 100 µs a report (ControllerStatus.__init__ and a property
setter with type checks for each of its 40 fields); the node hands the values to this encoder
(message_encoder.MessageEncoder over the definition below, the suite's CDR rules) and publishes the
bytes. test_controller_status_cdr.py pins the definition to the installed .msg and the bytes to what
rclpy reads back as the message the node used to build.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .cdr import parse_schema
from .message_encoder import MessageEncoder

CONTROLLER_STATUS = "compliant_arm_msgs/msg/ControllerStatus"
# The fields of ControllerStatus.msg in order (comments dropped), then std_msgs/Header.
CONTROLLER_STATUS_SCHEMA = """std_msgs/Header header
string mode
float64[9] target_stiffness
float64[9] applied_stiffness
float64[9] joint_stiffness
float64[9] target_damping
float64[3] actuator_setpoints
float64[3] limb_lengths
float64[3] limb_forces
float64 condition_number
bool[3] stroke_saturated
bool[3] speed_saturated
bool input_stale
uint64 cycles
uint64 dropped_inputs
string fault
float64[3] equilibrium_pose
float64[3] target_pose
float64[3] preload_wrench
float64[3] target_wrench
uint64 target_pose_accepted
uint64 target_pose_refused
uint64 target_pose_superseded
string target_pose_last_refusal
uint64 target_wrench_accepted
uint64 target_wrench_refused
uint64 target_wrench_superseded
string target_wrench_last_refusal
uint64 stiffness_command_accepted
uint64 stiffness_command_refused
uint64 stiffness_command_superseded
string stiffness_command_last_refusal
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
# The fields a ControllerSnapshot (controller_core) gives; the rest after the header are the streams'.
SNAPSHOT_FIELDS = (
    "mode", "target_stiffness", "applied_stiffness", "joint_stiffness", "actuator_setpoints", "limb_lengths",
    "limb_forces", "condition_number", "stroke_saturated", "speed_saturated", "input_stale", "cycles",
    "dropped_inputs", "fault", "target_damping",
)


class ControllerStatusEncoder:
    """`encoder(stamp_ns, snapshot, streams)` -> ControllerStatus bytes with header.frame_id `frame_id`.

    `snapshot` has the SNAPSHOT_FIELDS as attributes (a controller_core.ControllerSnapshot); `streams`
    maps every other field name to its value (what TargetStreamInputs.fill_status sets)."""

    def __init__(self, frame_id: str) -> None:
        self._encode = MessageEncoder(parse_schema(CONTROLLER_STATUS, CONTROLLER_STATUS_SCHEMA), CONTROLLER_STATUS)
        self._frame_id = frame_id
        header = ("header.stamp.sec", "header.stamp.nanosec", "header.frame_id")
        self.stream_fields = tuple(p for p in self._encode.paths if p not in header and p not in SNAPSHOT_FIELDS)

    def __call__(self, stamp_ns: int, snapshot: Any, streams: Mapping[str, Any]) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        values = {name: getattr(snapshot, name) for name in SNAPSHOT_FIELDS}
        values.update(streams)
        values["header.stamp.sec"] = sec
        values["header.stamp.nanosec"] = nanosec
        values["header.frame_id"] = self._frame_id
        return self._encode(values)
