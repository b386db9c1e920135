"""The controller's streamed messages (stiffness_command, target_pose, target_wrench) read from their CDR
bytes with struct, as plain floats; no rclpy.

In the running controller, rclpy's deserialize_message cost about 0.2 ms a stiffness_command (numpy
arrays for the fixed-size fields, a Python message built field by field), a fifth of the message's
whole validation. These readers take the bytes of the common case (little-endian CDR, a frame_id of
valid UTF-8 without NUL) and return None for anything else, which the caller then hands to rclpy's
deserializer: what rclpy reads (or refuses, and with which words) stays the reference.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

_CDR_LE = b"\x00\x01"  # the encapsulation of little-endian plain CDR
_ORIGIN = 4  # CDR alignment counts from the end of the 4-byte encapsulation header
_STAMP = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, frame_id's length (with its NUL)
_UINT32 = struct.Struct("<I")
_STIFFNESS = struct.Struct("<15d")  # stiffness[9], preload_wrench[3], home_pose[3]
_POSE = struct.Struct("<7d")  # position x y z, orientation x y z w
_WRENCH = struct.Struct("<6d")  # force x y z, torque x y z


class StiffnessCommand(NamedTuple):
    """compliant_arm_msgs/CartesianStiffness: what the controller reads of it."""

    frame_id: str
    stamp_ns: int
    stiffness: tuple[float, ...]
    preload_wrench: tuple[float, ...]
    home_pose: tuple[float, ...]
    damping: tuple[float, ...]


class PoseTarget(NamedTuple):
    """geometry_msgs/PoseStamped: frame, stamp, position (x, y, z), orientation (x, y, z, w)."""

    frame_id: str
    stamp_ns: int
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]


class WrenchTarget(NamedTuple):
    """geometry_msgs/WrenchStamped: frame, stamp, force (x, y, z), torque (x, y, z)."""

    frame_id: str
    stamp_ns: int
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


def _aligned(offset: int, size: int) -> int:
    return offset + (-(offset - _ORIGIN) % size)


def _header(data: bytes) -> tuple[str, int, int] | None:
    """(frame_id, stamp [ns], offset after the header), or None when the bytes are not the common case."""
    if len(data) < _ORIGIN + _STAMP.size or data[:2] != _CDR_LE:
        return None
    sec, nanosec, length = _STAMP.unpack_from(data, _ORIGIN)
    start = _ORIGIN + _STAMP.size
    end = start + length
    if length == 0 or end > len(data) or data[end - 1] != 0:
        return None
    raw = data[start:end - 1]
    if b"\x00" in raw:  # (rclpy cuts a string at its first NUL)
        return None
    try:
        frame_id = raw.decode("utf-8")  # (rclpy replaces what is not UTF-8)
    except UnicodeDecodeError:
        return None
    return frame_id, sec * 1_000_000_000 + nanosec, end


def read_stiffness_command(data: bytes) -> StiffnessCommand | None:
    """A CartesianStiffness's fields from its CDR bytes, or None (not the common case: ask rclpy)."""
    head = _header(data)
    if head is None:
        return None
    frame_id, stamp_ns, offset = head
    offset = _aligned(offset, 8)
    if offset + _STIFFNESS.size + _UINT32.size > len(data):
        return None
    values = _STIFFNESS.unpack_from(data, offset)
    offset += _STIFFNESS.size  # (a multiple of 8: the sequence's length is aligned already)
    (count,) = _UINT32.unpack_from(data, offset)
    offset = _aligned(offset + _UINT32.size, 8) if count else offset + _UINT32.size
    if offset + 8 * count > len(data):
        return None
    damping = struct.unpack_from(f"<{count}d", data, offset) if count else ()
    return StiffnessCommand(frame_id, stamp_ns, values[0:9], values[9:12], values[12:15], damping)


def _fixed_after_header(data: bytes, layout: struct.Struct) -> tuple[str, int, tuple[float, ...]] | None:
    """(frame_id, stamp [ns], the float64 fields) of a header followed by `layout`, or None."""
    head = _header(data)
    if head is None:
        return None
    frame_id, stamp_ns, offset = head
    offset = _aligned(offset, 8)
    if offset + layout.size > len(data):
        return None
    return frame_id, stamp_ns, layout.unpack_from(data, offset)


def read_pose_target(data: bytes) -> PoseTarget | None:
    """A PoseStamped's fields from its CDR bytes, or None (not the common case: ask rclpy)."""
    read = _fixed_after_header(data, _POSE)
    return None if read is None else PoseTarget(read[0], read[1], read[2][0:3], read[2][3:7])


def read_wrench_target(data: bytes) -> WrenchTarget | None:
    """A WrenchStamped's fields from its CDR bytes, or None (not the common case: ask rclpy)."""
    read = _fixed_after_header(data, _WRENCH)
    return None if read is None else WrenchTarget(read[0], read[1], read[2][0:3], read[2][3:6])


def _stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def stiffness_command_of(msg) -> StiffnessCommand:
    """The same fields of a CartesianStiffness message rclpy deserialized."""
    return StiffnessCommand(msg.header.frame_id, _stamp_ns(msg.header), tuple(float(v) for v in msg.stiffness),
                            tuple(float(v) for v in msg.preload_wrench), tuple(float(v) for v in msg.home_pose),
                            tuple(float(v) for v in msg.damping))


def pose_target_of(msg) -> PoseTarget:
    """The same fields of a PoseStamped message rclpy deserialized."""
    p, q = msg.pose.position, msg.pose.orientation
    return PoseTarget(msg.header.frame_id, _stamp_ns(msg.header), (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))


def wrench_target_of(msg) -> WrenchTarget:
    """The same fields of a WrenchStamped message rclpy deserialized."""
    f, m = msg.wrench.force, msg.wrench.torque
    return WrenchTarget(msg.header.frame_id, _stamp_ns(msg.header), (f.x, f.y, f.z), (m.x, m.y, m.z))
