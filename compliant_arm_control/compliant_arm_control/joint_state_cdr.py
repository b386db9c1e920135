"""sensor_msgs/JointState as raw subscriptions and publishers pass it (CDR), without rclpy: the suite's CDR
codec (cdr.py) specialised for the 1 kHz limb streams.

A raw take plus this decoder costs a fraction of rclpy's conversion to a Python message, which builds a
Header, a Time, a list of str and three array objects per sample; a raw publish of the encoder's bytes
costs about half the publish call of the message (benchmarks/bench_publication_cpu.py). The layout of a
message (where its numbers lie, which bytes fix that) comes from cdr.message_layout, the bytes from
cdr.encode_message: one set of CDR rules for the nodes, the recorder and the bag reader.
"""

from __future__ import annotations

import operator
import struct
from typing import NamedTuple

from .cdr import CdrError, Layout, encode_message, message_layout, parse_schema

JOINT_STATE = "sensor_msgs/msg/JointState"
# sensor_msgs/msg/JointState and std_msgs/msg/Header as rosbag2 stores them (builtin Time is built in).
JOINT_STATE_SCHEMA = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""
DEFINITIONS = parse_schema(JOINT_STATE, JOINT_STATE_SCHEMA)
_ARRAYS = ("position", "velocity", "effort")
_ENCAPSULATION = 4


class JointStateSample(NamedTuple):
    stamp_ns: int
    frame_id: str
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class JointStateDecodeError(ValueError):
    """The bytes are not a CDR-encoded JointState (truncated, or lengths that do not fit)."""


def decode_joint_state(data: bytes | memoryview) -> JointStateSample:
    """The fields of one serialized JointState; JointStateDecodeError if it is malformed."""
    return _decode(data)[0]


class JointStateDecoder:
    """decode_joint_state, fast for a stream from one publisher.

    Consecutive messages of one publisher share the frame, the names and the array lengths, so the
    bytes that fix the layout repeat; while they do, one precompiled struct reads the stamp and every
    number (a few microseconds instead of about twenty). Any other message takes the full decode.
    """

    def __init__(self) -> None:
        self._layout: _FastLayout | None = None
        self._read = _no_layout

    def __call__(self, data: bytes | memoryview) -> JointStateSample:
        sample = self._read(data)  # the last layout's matches + read in one call, None when it does not match
        if sample is None:
            sample, self._layout = _decode(data)
            self._read = self._layout.read_if_matches
        return sample


def _no_layout(_data: bytes | memoryview) -> None:
    return None


class _FastLayout:
    """One message layout as a struct: the bytes that fix it (encapsulation, string lengths and texts,
    sequence counts; not the alignment padding, which the serializer leaves uninitialised) and one
    struct that reads the stamp and the three arrays."""

    def __init__(self, layout: Layout, data: bytes | memoryview) -> None:
        self.size = layout.size
        index = [int(i) for i in layout.structure_index]
        runs: list[tuple[int, int]] = []
        for i in index:
            if runs and runs[-1][1] == i:
                runs[-1] = (runs[-1][0], i + 1)
            else:
                runs.append((i, i + 1))
        self.fixed = [(a, b, bytes(data[a:b])) for a, b in [(0, _ENCAPSULATION), *runs]]
        # one C call slices every fixed run (at least two: the header and the first structure run)
        self._pick = operator.itemgetter(*(slice(a, b) for a, b, _ in self.fixed))
        self._words = tuple(word for _, _, word in self.fixed)
        leaves = {leaf.path: leaf for leaf in layout.numeric}
        order = "<" if data[1] & 1 else ">"
        fmt, pos = order + "iI", _ENCAPSULATION + 8  # header.stamp.sec, .nanosec
        self.lengths = []
        self.starts = []
        for name in _ARRAYS:
            leaf = leaves[name]
            n = int(leaf.count or 0)
            start = leaf.offset if n else pos
            fmt += f"{start - pos}x{n}d"
            pos = start + 8 * n
            self.lengths.append(n)
            self.starts.append(leaf.offset)
        self.numbers = struct.Struct(fmt)
        self.frame_id = layout.constants["header.frame_id"]
        self.name = tuple(layout.constants["name"])
        self.read_if_matches = self._build_read_if_matches()

    def _build_read_if_matches(self):
        """matches() then read() as one function with the layout in closure cells (every sample, 1 kHz)."""
        size, pick, words, unpack_from, frame_id, name = (
            self.size, self._pick, self._words, self.numbers.unpack_from, self.frame_id, self.name)
        n_pos, n_vel, n_eff = self.lengths
        a, b, c = 2 + n_pos, 2 + n_pos + n_vel, 2 + n_pos + n_vel + n_eff
        new = tuple.__new__  # JointStateSample's own __new__ without its Python frame

        def read_if_matches(data: bytes | memoryview) -> JointStateSample | None:
            if len(data) == size and pick(data) == words:
                v = unpack_from(data, _ENCAPSULATION)
                return new(JointStateSample, (v[0] * 1_000_000_000 + v[1], frame_id, name, v[2:a], v[a:b], v[b:c]))
            return None

        return read_if_matches

    def matches(self, data: bytes | memoryview) -> bool:
        return len(data) == self.size and self._pick(data) == self._words

    def read(self, data: bytes | memoryview) -> JointStateSample:
        values = self.numbers.unpack_from(data, _ENCAPSULATION)
        n_pos, n_vel, n_eff = self.lengths
        a, b = 2 + n_pos, 2 + n_pos + n_vel
        return JointStateSample(values[0] * 1_000_000_000 + values[1], self.frame_id, self.name,
                                values[2:a], values[a:b], values[b:b + n_eff])


def _decode(data: bytes | memoryview) -> tuple[JointStateSample, _FastLayout]:
    if len(data) < _ENCAPSULATION + 8:
        raise JointStateDecodeError(f"not a CDR message: {len(data)} bytes")
    try:
        layout = message_layout(DEFINITIONS, JOINT_STATE, data)
    except CdrError as exc:
        raise JointStateDecodeError(f"not a JointState: {exc}") from None
    fast = _FastLayout(layout, data)  # (the serializer may leave spare bytes after the last field)
    return fast.read(data), fast


def encode_joint_state(stamp_ns: int, frame_id: str, names, position=(), velocity=(), effort=()) -> bytes:
    """One JointState as little-endian CDR: the fields as rclpy's serializer writes them (padding zeroed,
    none of the spare bytes it may leave at the end)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return encode_message(DEFINITIONS, JOINT_STATE, {
        "header": {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}, "name": list(names),
        "position": list(position), "velocity": list(velocity), "effort": list(effort)})


class JointStateEncoder:
    """encode_joint_state, fast for a stream of one layout (frame, names, array lengths).

    The layout is encoded once; each message is its bytes and the stamp and numbers, packed by one struct call.
    """

    def __init__(self, names, frame_id: str = "", lengths: tuple[int, int, int] = (0, 0, 0)) -> None:
        template = encode_joint_state(0, frame_id, names, *([0.0] * n for n in lengths))
        layout = _decode(template)[1]
        self._lengths = tuple(lengths)
        # one struct for the whole message: the bytes around the numbers (encapsulation, frame, names,
        # counts, padding) are constants of the layout, passed as the template's own bytes
        fmt, pos, gaps = f"<{_ENCAPSULATION}siI", _ENCAPSULATION + 8, [template[:_ENCAPSULATION]]
        for start, n in zip(layout.starts, lengths, strict=True):
            start = start if n else pos + (-(pos - _ENCAPSULATION) % 4) + 4  # an empty array: its count only
            gaps.append(template[pos:start])
            fmt += f"{start - pos}s{n}d"
            pos = start + 8 * n
        gaps.append(template[pos:])
        fmt += f"{len(template) - pos}s"
        self._pack = struct.Struct(fmt).pack
        self._gaps = gaps

    def __call__(self, stamp_ns: int, position=(), velocity=(), effort=()) -> bytes:
        """The bytes of one message; ValueError if an array's length is not the layout's."""
        n_pos, n_vel, n_eff = self._lengths
        if len(position) != n_pos or len(velocity) != n_vel or len(effort) != n_eff:
            raise ValueError(f"arrays of {len(position)}, {len(velocity)}, {len(effort)} values for a layout of "
                             f"{n_pos}, {n_vel}, {n_eff}")
        head, g0, g1, g2, g3 = self._gaps
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return self._pack(head, sec, nanosec, g0, *position, g1, *velocity, g2, *effort, g3)
