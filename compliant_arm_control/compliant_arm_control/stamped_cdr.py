"""geometry_msgs/PoseStamped and WrenchStamped of a planar pose and wrench as raw CDR, without rclpy.

wrench_estimator publishes one of each per 1 kHz sample. Publishing the Python messages costs rclpy's
conversion (about 9 µs a message on a 2-core machine) plus a Python property setter with type checks
for every field written (about 0.5 µs each); these encoders write the stamp and the numbers into a
template encoded once (cdr.encode_message, the suite's one set of CDR rules) with one struct call, and
the node publishes the bytes (benchmarks/bench_publication_cpu.py measures the difference).
"""

from __future__ import annotations

import math
import struct

from .cdr import ENCAPSULATION_SIZE, encode_message, message_layout, parse_schema


def _section(type_name: str, fields: str) -> str:
    """One `MSG:` section of rosbag2's ros2msg schema text."""
    return "=" * 80 + f"\nMSG: {type_name}\n{fields}"


_HEADER = _section("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n")
_XYZ = "float64 x\nfloat64 y\nfloat64 z\n"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
POSE_STAMPED_SCHEMA = ("std_msgs/Header header\ngeometry_msgs/Pose pose\n" + _HEADER
                       + _section("geometry_msgs/Pose", "Point position\nQuaternion orientation\n")
                       + _section("geometry_msgs/Point", _XYZ)
                       + _section("geometry_msgs/Quaternion", _XYZ + "float64 w\n"))
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
WRENCH_STAMPED_SCHEMA = ("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n" + _HEADER
                         + _section("geometry_msgs/Wrench", "Vector3 force\nVector3 torque\n")
                         + _section("geometry_msgs/Vector3", _XYZ))


class _StampedEncoder:
    """A stamped message with a fixed frame_id: the stamp and the float64 leaves after the header,
    in field order, packed with the template's other bytes (encapsulation, frame, padding: they never
    change) by one struct call that returns the message."""

    def __init__(self, type_name: str, schema: str, frame_id: str) -> None:
        defs = parse_schema(type_name, schema)
        template = encode_message(defs, type_name, {"header": {"frame_id": frame_id}})
        layout = message_layout(defs, type_name, template)
        numbers = [leaf for leaf in layout.numeric if not leaf.path.startswith("header.")]
        first = numbers[0].offset
        if any(leaf.offset != first + 8 * i for i, leaf in enumerate(numbers)):
            raise ValueError(f"{type_name}: the numbers after the header are not contiguous")
        stamp_end = ENCAPSULATION_SIZE + 8  # header.stamp.sec, .nanosec
        end = first + 8 * len(numbers)
        self._head = template[:ENCAPSULATION_SIZE]
        self._gap = template[stamp_end:first]
        self._tail = template[end:]
        self._pack = struct.Struct(
            f"<{ENCAPSULATION_SIZE}siI{first - stamp_end}s{len(numbers)}d{len(template) - end}s").pack

    def _encode(self, stamp_ns: int, *values: float) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return self._pack(self._head, sec, nanosec, self._gap, *values, self._tail)


class PoseStampedEncoder(_StampedEncoder):
    """PoseStamped bytes of a planar pose (x, y, theta): position (x, y, 0), orientation the yaw theta."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(POSE_STAMPED, POSE_STAMPED_SCHEMA, frame_id)

    def __call__(self, stamp_ns: int, x: float, y: float, theta: float) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)  # _encode written out: one call a message
        return self._pack(self._head, sec, nanosec, self._gap, x, y, 0.0, 0.0, 0.0, math.sin(0.5 * theta),
                          math.cos(0.5 * theta), self._tail)


class WrenchStampedEncoder(_StampedEncoder):
    """WrenchStamped bytes of a planar wrench: force (fx, fy, 0), torque (0, 0, mz)."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(WRENCH_STAMPED, WRENCH_STAMPED_SCHEMA, frame_id)

    def __call__(self, stamp_ns: int, fx: float, fy: float, mz: float) -> bytes:
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)  # _encode written out: one call a message
        return self._pack(self._head, sec, nanosec, self._gap, fx, fy, 0.0, 0.0, 0.0, mz, self._tail)
