"""Decode and encode a serialized sensor_msgs/JointState (CDR, as raw subscriptions and publishers
pass it) without rclpy.

A raw take plus this decoder costs a fraction of rclpy's conversion to a Python message, which
builds a Header, a Time, a list of str and three array objects per sample. A raw publish of this
encoder's bytes costs about half the publish call of the message (49 against 101 us of thread CPU at
1 kHz), 0.74-0.91 of the publishing process's CPU (benchmarks/bench_publication_cpu.py).
Classic CDR (XCDR1): a 4-byte encapsulation header (byte 1: 0x01 little endian, 0x00 big endian),
then the fields in order, each primitive aligned to its size relative to the end of that header.
"""

from __future__ import annotations

import struct
from typing import NamedTuple


class JointStateSample(NamedTuple):
    stamp_ns: int
    frame_id: str
    name: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


class JointStateDecodeError(ValueError):
    """The bytes are not a CDR-encoded JointState (truncated, or lengths that do not fit)."""


_ENCAPSULATION = 4
_MAX_COUNT = 1 << 16  # far more joints than any arm: a larger count is corrupt data


def decode_joint_state(data: bytes | memoryview) -> JointStateSample:
    """The fields of one serialized JointState; JointStateDecodeError if it is malformed."""
    return _decode(memoryview(data))[0]


class JointStateDecoder:
    """decode_joint_state, fast for a stream from one publisher.

    Consecutive messages of one publisher share the frame, the names and the array lengths, so the
    bytes that fix the layout repeat; while they do, one precompiled struct reads the stamp and every
    number (a few microseconds instead of about twenty). Any other message takes the full decode.
    """

    def __init__(self) -> None:
        self._layout: _Layout | None = None

    def __call__(self, data: bytes | memoryview) -> JointStateSample:
        layout = self._layout
        if layout is not None and layout.matches(data):
            return layout.read(data)
        sample, self._layout = _decode(memoryview(data))
        return sample


class _Layout:
    """Where the numbers of one message layout lie, and the bytes that fix that layout."""

    def __init__(self, data: memoryview, sample: JointStateSample, order: str, arrays: list[tuple[int, int]],
                 fixed: list[tuple[int, int]]) -> None:
        self.size = len(data)
        # The bytes that fix the layout: encapsulation, string lengths and texts, sequence counts (not
        # the alignment padding, which the serializer leaves uninitialised).
        self.fixed = [(a, b, bytes(data[a:b])) for a, b in [(0, _ENCAPSULATION), *fixed]]
        # where each array's doubles start: after its count, aligned to 8 unless it is empty
        self.starts = [at + 4 + (-(at + 4 - _ENCAPSULATION) % 8 if n else 0) for at, n in arrays]
        self.lengths = [n for _, n in arrays]
        fmt, pos = order + "iI", _ENCAPSULATION + 8
        for start, n in zip(self.starts, self.lengths, strict=True):
            fmt += f"{start - pos}x{n}d"
            pos = start + 8 * n
        self.numbers = struct.Struct(fmt)
        self.frame_id, self.name = sample.frame_id, sample.name

    def matches(self, data: bytes | memoryview) -> bool:
        return len(data) == self.size and all(data[a:b] == word for a, b, word in self.fixed)

    def read(self, data: bytes | memoryview) -> JointStateSample:
        values = self.numbers.unpack_from(data, _ENCAPSULATION)
        n_pos, n_vel, n_eff = self.lengths
        a, b = 2 + n_pos, 2 + n_pos + n_vel
        return JointStateSample(values[0] * 1_000_000_000 + values[1], self.frame_id, self.name,
                                values[2:a], values[a:b], values[b:b + n_eff])


def _decode(buf: memoryview) -> tuple[JointStateSample, _Layout]:
    if len(buf) < _ENCAPSULATION + 8 or buf[0] != 0:
        raise JointStateDecodeError(f"not a CDR message: {len(buf)} bytes")
    order = "<" if buf[1] & 1 else ">"
    u32 = struct.Struct(order + "I")
    pos = _ENCAPSULATION
    arrays: list[tuple[int, int]] = []  # (offset of the count, count) of position, velocity, effort
    fixed: list[tuple[int, int]] = []  # byte ranges of every count and string

    def uint32() -> int:
        nonlocal pos
        pos += -(pos - _ENCAPSULATION) % 4
        if pos + 4 > len(buf):
            raise JointStateDecodeError(f"truncated at byte {pos} of {len(buf)}")
        (value,) = u32.unpack_from(buf, pos)
        pos += 4
        return value

    def count() -> int:
        n = uint32()
        if n > _MAX_COUNT:
            raise JointStateDecodeError(f"sequence length {n} at byte {pos - 4} is implausible")
        fixed.append((pos - 4, pos))
        return n

    def string() -> str:
        nonlocal pos
        n = count()
        if n == 0 or pos + n > len(buf):
            raise JointStateDecodeError(f"string of {n} bytes at byte {pos} does not fit")
        text = bytes(buf[pos:pos + n - 1]).decode("utf-8", errors="replace")  # n counts the NUL
        fixed.append((pos, pos + n))
        pos += n
        return text

    def doubles() -> tuple[float, ...]:
        nonlocal pos
        n = count()
        arrays.append((pos - 4, n))
        if n:
            pos += -(pos - _ENCAPSULATION) % 8
        if pos + 8 * n > len(buf):
            raise JointStateDecodeError(f"{n} doubles at byte {pos} do not fit in {len(buf)} bytes")
        values = struct.unpack_from(f"{order}{n}d", buf, pos)
        pos += 8 * n
        return values

    sec = uint32()
    sec = sec - (1 << 32) if sec >= 1 << 31 else sec  # builtin_interfaces/Time.sec is int32
    nanosec = uint32()
    frame_id = string()
    names = tuple(string() for _ in range(count()))
    position = doubles()
    velocity = doubles()
    effort = doubles()
    # (the serializer may leave a few bytes after the last field: its size estimate is an upper bound)
    sample = JointStateSample(sec * 1_000_000_000 + nanosec, frame_id, names, position, velocity, effort)
    return sample, _Layout(buf, sample, order, arrays, fixed)


def encode_joint_state(stamp_ns: int, frame_id: str, names, position=(), velocity=(), effort=()) -> bytes:
    """One JointState as little-endian CDR: the fields as rclpy's serializer writes them (padding zeroed,
    none of the spare bytes it may leave at the end)."""
    out = bytearray(b"\x00\x01\x00\x00")

    def align(size: int) -> None:
        out.extend(bytes(-(len(out) - _ENCAPSULATION) % size))

    def uint32(value: int) -> None:
        align(4)
        out.extend(struct.pack("<I", value))

    def string(text: str) -> None:
        data = text.encode("utf-8") + b"\x00"
        uint32(len(data))
        out.extend(data)

    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    out.extend(struct.pack("<iI", sec, nanosec))
    string(frame_id)
    uint32(len(names))
    for name in names:
        string(name)
    for values in (position, velocity, effort):
        uint32(len(values))
        if values:
            align(8)
            out.extend(struct.pack(f"<{len(values)}d", *values))
    return bytes(out)


class JointStateEncoder:
    """encode_joint_state, fast for a stream of one layout (frame, names, array lengths).

    The layout is encoded once; each message writes only the stamp and the numbers into it.
    """

    def __init__(self, names, frame_id: str = "", lengths: tuple[int, int, int] = (0, 0, 0)) -> None:
        template = encode_joint_state(0, frame_id, names, *([0.0] * n for n in lengths))
        layout = _decode(memoryview(template))[1]
        self._buffer = bytearray(template)
        self._stamp = struct.Struct("<iI")
        self._arrays = [(start, struct.Struct(f"<{n}d")) for start, n in zip(layout.starts, lengths, strict=True)]

    def __call__(self, stamp_ns: int, position=(), velocity=(), effort=()) -> bytes:
        """The bytes of one message; ValueError if an array's length is not the layout's."""
        buffer = self._buffer
        self._stamp.pack_into(buffer, _ENCAPSULATION, *divmod(stamp_ns, 1_000_000_000))
        for (start, numbers), values in zip(self._arrays, (position, velocity, effort), strict=True):
            if len(values) != numbers.size // 8:
                raise ValueError(f"{len(values)} values for an array of {numbers.size // 8} in this layout")
            numbers.pack_into(buffer, start, *values)
        return bytes(buffer)
