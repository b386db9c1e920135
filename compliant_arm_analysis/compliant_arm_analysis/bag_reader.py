"""Fast reader of rosbag2 MCAP bags into numpy arrays, one `TopicData` per topic (numpy + zstandard).

`read_bag(path, topics=None) -> BagData` (a dict topic -> TopicData); the API is documented on
read_bag. Decoding uses the schema text stored in the bag, so no message package needs to be
installed. Messages that share one byte layout (same length, same strings and array lengths — the
usual case for fixed-rate topics) are decoded as one numpy block straight from the decompressed
chunk; others one by one (cdr.decode_message). Chunks are located through the summary when the file
has one, else by walking the records (a file cut off mid-write), and decompressed on worker threads.
"""
from __future__ import annotations

import mmap
import struct
import warnings
import zlib
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bag_errors import BagError, BagWarning, MissingTopicError
from .bag_folder import bag_files, bag_files_and_notes
from .cdr import (
    CdrError,
    Layout,
    MsgDef,
    decode_message,
    default_message,
    message_layout,
    normalize_type_name,
    parse_schema,
)

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_DATA_END = 0x07, 0x08, 0x0F
MESSAGE_HEADER_SIZE = 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log_time 8 + publish_time 8
MAX_LAYOUTS_PER_SIZE = 64  # beyond this many distinct layouts of one size, decode one by one
DECOMPRESS_THREADS = 2
CHUNKS_AHEAD = 4  # decompressed chunks held in memory ahead of decoding
_VECTOR_TYPES = {
    "geometry_msgs/msg/Vector3": ("x", "y", "z"),
    "geometry_msgs/msg/Point": ("x", "y", "z"),
    "geometry_msgs/msg/Point32": ("x", "y", "z"),
    "geometry_msgs/msg/Quaternion": ("x", "y", "z", "w"),
}
_JOINT_STATE = "sensor_msgs/msg/JointState"
_JOINT_ARRAYS = ("position", "velocity", "effort")


@dataclass
class TopicData:
    """All messages of one topic as arrays (fields described on read_bag)."""

    topic: str
    type_name: str
    log_time: np.ndarray
    publish_time: np.ndarray
    fields: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, key: str) -> Any:
        try:
            return self.fields[key]
        except KeyError:
            raise KeyError(f"{self.topic} ({self.type_name}) has no field {key!r}; "
                           f"fields: {', '.join(sorted(self.fields))}") from None

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "fields":
            raise AttributeError(name)
        try:
            return self.fields[name]
        except KeyError:
            raise AttributeError(f"{self.topic} ({self.type_name}) has no field {name!r}; "
                                 f"fields: {', '.join(sorted(self.fields))}") from None


class BagData(dict):
    """topic -> TopicData; relative names resolve to '/name'. `warnings` lists data lost on reading,
    `topics_seen` every topic the bag's channels name (read or not)."""

    def __init__(self, *args: Any, warnings_: Sequence[str] = (), files: Sequence[Path] = (),
                 topics_seen: Iterable[str] = ()):
        super().__init__(*args)
        self.warnings = list(warnings_)
        self.files = list(files)
        self.topics_seen = sorted(topics_seen)

    def __missing__(self, key: str) -> TopicData:
        by_topic = {v.topic: v for v in self.values()}
        try:
            return by_topic[_resolve_topic(key, list(by_topic))]
        except MissingTopicError:
            raise MissingTopicError(f"topic {key!r} is not in this data; topics: "
                                    f"{', '.join(sorted(self)) or 'none'}") from None


def _resolve_topic(name: str, topics: Sequence[str]) -> str:
    """The bag topic a requested name means: exact, '/name', or a unique '…/name'."""
    if name in topics:
        return name
    if not name.startswith("/") and "/" + name in topics:
        return "/" + name
    suffix = name if name.startswith("/") else "/" + name
    matches = [t for t in topics if t.endswith(suffix)]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise BagError(f"topic {name!r} is ambiguous: {', '.join(sorted(matches))}; give the full name")
    raise MissingTopicError(name)


def _matches(name: str, topic: str) -> bool:
    return topic == name or topic.endswith(name if name.startswith("/") else "/" + name)


# ----------------------------------------------------------------------------------- MCAP records

class _Buf:
    """Little-endian field reader over a bytes-like object."""

    __slots__ = ("b", "p")

    def __init__(self, b: Any, p: int = 0):
        self.b = b
        self.p = p

    def u16(self) -> int:
        v = struct.unpack_from("<H", self.b, self.p)[0]
        self.p += 2
        return v

    def u32(self) -> int:
        v = struct.unpack_from("<I", self.b, self.p)[0]
        self.p += 4
        return v

    def u64(self) -> int:
        v = struct.unpack_from("<Q", self.b, self.p)[0]
        self.p += 8
        return v

    def string(self) -> str:
        n = self.u32()
        v = bytes(self.b[self.p:self.p + n]).decode("utf-8", errors="replace")
        self.p += n
        return v

    def blob(self) -> bytes:
        n = self.u32()
        v = bytes(self.b[self.p:self.p + n])
        self.p += n
        return v


@dataclass
class _Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


def _parse_schema_record(b: Any, p: int) -> _Schema:
    r = _Buf(b, p)
    return _Schema(r.u16(), r.string(), r.string(), r.blob())


def _parse_channel_record(b: Any, p: int) -> _Channel:
    r = _Buf(b, p)
    cid, sid, topic, enc = r.u16(), r.u16(), r.string(), r.string()
    n = r.u32()
    end = r.p + n
    meta = {}
    while r.p < end:
        k = r.string()
        meta[k] = r.string()
    return _Channel(cid, sid, topic, enc, meta)


@dataclass
class _ChunkRef:
    """A chunk record's position and the message-index entries (channel -> (log_time, offset))."""

    offset: int  # of the chunk record in the file
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    data_start: int
    data_len: int
    indexes: dict[int, np.ndarray] | None  # None: the chunk has no message index
    record_len: int = 0  # of the whole chunk record, opcode and length included
    index_offsets: dict[int, int] | None = None  # channel -> message index record (from a chunk index)


def _parse_chunk_header(b: Any, offset: int, size: int) -> _ChunkRef:
    r = _Buf(b, offset + 9)
    start, end, usize, crc = r.u64(), r.u64(), r.u64(), r.u32()
    compression = r.string()
    n = r.u64()
    if r.p + n > offset + 9 + size:
        raise BagError(f"chunk at byte {offset}: records run past the end of the chunk record")
    return _ChunkRef(offset, start, end, usize, crc, compression, r.p, n, None, 9 + size)


def _parse_chunk_index(b: Any, p: int) -> _ChunkRef:
    """A summary's chunk index record: where the chunk is and how to read it (its CRC is in the chunk)."""
    r = _Buf(b, p)
    start, end, offset, length = r.u64(), r.u64(), r.u64(), r.u64()
    n = r.u32()
    stop = r.p + n
    offsets = {}
    while r.p < stop:
        cid = r.u16()
        offsets[cid] = r.u64()
    index_len = r.u64()
    compression = r.string()
    compressed, uncompressed = r.u64(), r.u64()
    data_start = offset + 9 + 28 + 4 + len(compression.encode()) + 8
    return _ChunkRef(offset, start, end, uncompressed, 0, compression, data_start, compressed, None, length,
                     offsets if offsets or index_len else None)


def _checked_message_index(b: Any, p: int, cid: int, end: int) -> np.ndarray | None:
    """The (log_time, offset) entries of the message index record at `p`, or None if it is not one."""
    if p < 8 or p + 15 > end or b[p] != OP_MESSAGE_INDEX:
        return None
    ln, own, n = struct.unpack_from("<QHI", b, p + 1)
    if own != cid or ln != 6 + n or n % 16 or p + 9 + ln > end:
        return None
    return _parse_message_index(b, p + 9)[1]


def _parse_message_index(b: Any, p: int) -> tuple[int, np.ndarray]:
    cid = struct.unpack_from("<H", b, p)[0]
    n = struct.unpack_from("<I", b, p + 2)[0]
    entries = np.frombuffer(b, "<u8", n // 8, p + 6).reshape(-1, 2).copy()
    return cid, entries


# --------------------------------------------------------------------------------- accumulation

@dataclass
class _Piece:
    rows: np.ndarray
    kind: str  # 'a': ndarray rows; 'c': one constant for all rows; 'o': list of values; 'j': joint columns
    value: Any
    cols: np.ndarray | None = None


@dataclass
class _Block:
    """m messages of `size` bytes; message i starts at buf[start + i * step]."""

    buf: np.ndarray
    start: int
    step: int
    m: int
    size: int

    def bytes2d(self) -> np.ndarray:
        return np.ndarray((self.m, self.size), np.uint8, self.buf, self.start, (self.step, 1))

    def leaf(self, offset: int, dtype: np.dtype, count: int | None) -> np.ndarray:
        """Zero-copy view of one numeric field of every message: (m,) or (m, count)."""
        if count is None:
            return np.ndarray((self.m,), dtype, self.buf, self.start + offset, (self.step,))
        return np.ndarray((self.m, count), dtype, self.buf, self.start + offset, (self.step, dtype.itemsize))


class _Column:
    """A growable (rows, *shape) array that decoded blocks are copied into once."""

    __slots__ = ("data", "rows", "covered")

    def __init__(self, dtype: np.dtype, shape: tuple[int, ...]):
        self.data = np.empty((1024, *shape), dtype)
        self.rows: list[slice | np.ndarray] = []
        self.covered = 0

    def fits(self, values: np.ndarray) -> bool:
        return values.shape[1:] == self.data.shape[1:] and values.dtype.newbyteorder("=") == self.data.dtype

    def put(self, index: slice | np.ndarray, values: np.ndarray) -> None:
        last = index.stop if isinstance(index, slice) else int(index.max()) + 1
        if last > len(self.data):
            grown = np.empty((max(last, 2 * len(self.data)), *self.data.shape[1:]), self.data.dtype)
            grown[:len(self.data)] = self.data
            self.data = grown
        self.data[index] = values
        self.rows.append(index)
        self.covered += len(values)

    def row_numbers(self) -> np.ndarray:
        parts = [np.arange(r.start, r.stop) if isinstance(r, slice) else r for r in self.rows]
        return np.concatenate(parts) if parts else np.zeros(0, np.intp)

    def result(self, n: int) -> np.ndarray:
        """The column when it holds every row."""
        return self.data[:n] if len(self.data) <= n + n // 4 else self.data[:n].copy()


class _TopicAccumulator:
    """Collects one topic's messages (decoded by layout blocks or one by one) and assembles arrays."""

    def __init__(self, topic: str, type_name: str, defs: dict[str, MsgDef]):
        self.topic = topic
        self.type_name = type_name
        self.defs = defs
        self.n = 0
        self.columns: dict[str, _Column] = {}
        self.pieces: dict[str, list[_Piece]] = {}
        self.layouts: dict[int, list[Layout]] = {}
        self.flat = True  # False once a layout walk shows arrays of messages
        self.joint_names: list[str] = []

    # -- input

    def add_block(self, block: _Block, log_t: np.ndarray, pub_t: np.ndarray) -> None:
        """Decode a block of same-sized messages: by layout where the structure bytes match, else one by one."""
        m = block.m
        rows = np.arange(self.n, self.n + m)
        self.n += m
        index = slice(int(rows[0]), int(rows[-1]) + 1)
        self._put("#log", rows, index, log_t)
        self._put("#pub", rows, index, pub_t)
        data = block.bytes2d()
        remaining: np.ndarray | None = None  # None: every message of the block
        candidates = self.layouts.setdefault(block.size, [])
        for layout in candidates:
            sub = data if remaining is None else data[remaining]
            ok = (sub[:, layout.structure_index] == layout.structure_bytes).all(axis=1)
            if ok.all():
                self._extract(layout, block, remaining, rows if remaining is None else rows[remaining])
                return
            if ok.any():
                sel = np.flatnonzero(ok) if remaining is None else remaining[ok]
                self._extract(layout, block, sel, rows[sel])
            remaining = np.flatnonzero(~ok) if remaining is None else remaining[~ok]
        todo = np.arange(m) if remaining is None else remaining
        while todo.size and self.flat and len(candidates) < MAX_LAYOUTS_PER_SIZE:
            try:
                layout = message_layout(self.defs, self.type_name, data[todo[0]].tobytes())
            except CdrError as exc:
                raise BagError(f"topic {self.topic} ({self.type_name}): {exc}") from None
            if layout is None:
                self.flat = False
                break
            candidates.append(layout)
            ok = (data[todo][:, layout.structure_index] == layout.structure_bytes).all(axis=1)
            self._extract(layout, block, todo[ok], rows[todo[ok]])
            todo = todo[~ok]
        for i in todo:
            self._add_decoded(int(rows[i]), data[i].tobytes())

    def add_empty_layout(self) -> None:
        """Register the fields of an empty topic (zero rows) from a default message."""
        layout = message_layout(self.defs, self.type_name, default_message(self.defs, self.type_name))
        if layout is not None:
            buf = np.zeros(layout.size, np.uint8)
            self._extract(layout, _Block(buf, 0, layout.size, 0, layout.size), None, np.zeros(0, np.intp))

    def _put(self, path: str, rows: np.ndarray, index: slice | np.ndarray, values: np.ndarray) -> None:
        col = self.columns.get(path)
        if col is None:
            col = self.columns[path] = _Column(values.dtype.newbyteorder("="), values.shape[1:])
        if not len(values):
            return
        if col.fits(values):
            col.put(index, values)
        else:  # another shape (a sequence of another length): kept aside, joined at the end
            self.pieces.setdefault(path, []).append(_Piece(rows, "a", np.array(values)))

    def _extract(self, layout: Layout, block: _Block, sel: np.ndarray | None, rows: np.ndarray) -> None:
        """Copy the numeric fields of the selected messages (None: all) of `block`, laid out as `layout`."""
        names = layout.constants.get("name") if self.type_name == _JOINT_STATE else None
        index = _row_index(rows)
        for leaf in layout.numeric:
            values = block.leaf(leaf.offset, leaf.dtype, leaf.count)
            if sel is not None:
                values = values[sel]
            if names is not None and leaf.path in _JOINT_ARRAYS:
                self._put_joint(leaf.path, rows, index, values, names)  # assembled in names order
            else:
                self._put(leaf.path, rows, index, values)
        for path, value in layout.constants.items():
            self.pieces.setdefault(path, []).append(_Piece(rows, "c", value))

    def _put_joint(self, path: str, rows: np.ndarray, index: slice | np.ndarray, values: np.ndarray,
                   names: tuple[str, ...]) -> None:
        for n in names:
            if n not in self.joint_names:
                self.joint_names.append(n)
        if not len(names) or values.shape[1] != len(names):
            return  # an empty (or malformed) array: NaN in the result
        if list(names) == self.joint_names and values.dtype.kind == "f":
            col = self.columns.get("#joint." + path)
            if col is None:
                col = self.columns["#joint." + path] = _Column(np.dtype(np.float64), (len(names),))
            if col.data.shape[1] == len(names):
                col.put(index, values)
                return
        cols = np.array([self.joint_names.index(n) for n in names], dtype=np.intp)
        self.pieces.setdefault("#joint." + path, []).append(_Piece(rows, "j", np.array(values, float), cols))

    def _add_decoded(self, row: int, data: bytes) -> None:
        try:
            msg = decode_message(self.defs, self.type_name, data)
        except CdrError as exc:
            raise BagError(f"topic {self.topic} ({self.type_name}), message {row}: {exc}") from None
        rows = np.array([row])
        for path, value in _flatten(msg, ""):
            self.pieces.setdefault(path, []).append(_Piece(rows, "o", [value]))
        if self.type_name == _JOINT_STATE:
            names = tuple(msg["name"])
            for p in _JOINT_ARRAYS:
                self._put_joint(p, rows, rows, np.asarray(msg[p], float).reshape(1, -1), names)

    # -- output

    def _field(self, path: str, n: int) -> Any:
        col = self.columns.get(path)
        pieces = self.pieces.get(path, [])
        if col is not None and not pieces and col.covered == n:
            return col.result(n)
        if col is not None and col.covered:
            rows = col.row_numbers()
            pieces = [_Piece(rows, "a", col.data[rows]), *pieces]
        if not pieces and col is not None:
            return col.result(n) if n == 0 else np.zeros((n, *col.data.shape[1:]), col.data.dtype)
        return _assemble(n, pieces)

    def finish(self) -> TopicData:
        n = self.n
        log_time, publish_time = self._field("#log", n), self._field("#pub", n)
        if n == 0:
            log_time = publish_time = np.zeros(0, np.int64)
        fields: dict[str, Any] = {}
        for path in list(self.columns) + [p for p in self.pieces if p not in self.columns]:
            if not path.startswith("#"):
                fields[path] = self._field(path, n)
        order = None
        if n > 1 and np.any(np.diff(log_time) < 0):
            order = np.argsort(log_time, kind="stable")
        self._add_conveniences(n, fields)
        if order is not None:
            log_time, publish_time = log_time[order], publish_time[order]
            fields = {k: (v[order] if isinstance(v, np.ndarray) and v.ndim and len(v) == n else v)
                      for k, v in fields.items()}
        return TopicData(self.topic, self.type_name, log_time, publish_time, fields)

    def _joint_array(self, path: str, n: int) -> np.ndarray:
        k = len(self.joint_names)
        col = self.columns.get("#joint." + path)
        pieces = self.pieces.get("#joint." + path, [])
        if col is not None and not pieces and col.covered == n and col.data.shape[1] == k:
            return col.result(n)
        out = np.full((n, k), np.nan)
        if col is not None and col.covered:
            rows = col.row_numbers()
            out[rows, :col.data.shape[1]] = col.data[rows]
        for piece in pieces:
            out[piece.rows[:, None], piece.cols[None, :]] = piece.value
        return out

    def _add_conveniences(self, n: int, fields: dict[str, Any]) -> None:
        for path, ftype in _nested_fields(self.defs, self.type_name, ""):
            if ftype in ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration"):
                sec, nsec = fields.get(path + ".sec"), fields.get(path + ".nanosec")
                if isinstance(sec, np.ndarray) and isinstance(nsec, np.ndarray) and sec.dtype != object \
                        and nsec.dtype != object:
                    fields[path] = sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9
            elif ftype in _VECTOR_TYPES:
                parts = [fields.get(f"{path}.{c}") for c in _VECTOR_TYPES[ftype]]
                if all(isinstance(p, np.ndarray) and p.dtype != object for p in parts):
                    fields[path] = np.stack(parts, axis=1) if n else np.zeros((0, len(parts)))
        for alias, path in (("stamp", "header.stamp"), ("frame_id", "header.frame_id")):
            if path in fields and alias not in fields:
                fields[alias] = fields[path]
        short = self.type_name.split("/")[-1]
        if short in ("Pose", "PoseStamped"):
            prefix = "pose." if short == "PoseStamped" else ""
            if prefix + "position" in fields and prefix + "orientation" in fields:
                fields["position"] = fields[prefix + "position"]
                q = fields["orientation"] = fields[prefix + "orientation"]
                fields["yaw"] = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]),
                                           1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
        if short in ("Wrench", "WrenchStamped", "Twist", "TwistStamped"):
            prefix = {"WrenchStamped": "wrench.", "TwistStamped": "twist."}.get(short, "")
            names = ("force", "torque") if "Wrench" in short else ("linear", "angular")
            for name in names:
                if prefix + name in fields:
                    fields[name] = fields[prefix + name]
        if self.type_name == _JOINT_STATE:
            fields["names"] = tuple(self.joint_names)
            for p in _JOINT_ARRAYS:
                fields[p] = self._joint_array(p, n)


def _flatten(msg: dict[str, Any], prefix: str) -> Iterable[tuple[str, Any]]:
    for k, v in msg.items():
        if isinstance(v, dict):
            yield from _flatten(v, prefix + k + ".")
        else:
            yield prefix + k, tuple(v) if isinstance(v, list) and all(isinstance(s, str) for s in v) else v


def _nested_fields(defs: dict[str, MsgDef], type_name: str, prefix: str) -> Iterable[tuple[str, str]]:
    """(path, type) of every nested non-array message field, depth first."""
    for f in defs[type_name].fields:
        if f.type in defs and f.array_size is None and not f.is_sequence:
            yield prefix + f.name, f.type
            yield from _nested_fields(defs, f.type, prefix + f.name + ".")


def _as_array(values: list[Any]) -> np.ndarray | None:
    """A numeric array from per-message values, or None when they are not uniform numbers."""
    if all(isinstance(v, (bool, int, float, np.generic)) for v in values):
        return np.array(values)
    if all(isinstance(v, np.ndarray) and v.dtype != object for v in values):
        if len({v.shape for v in values}) == 1:
            return np.stack(values)
    return None


def _row_index(rows: np.ndarray) -> slice | np.ndarray:
    """A slice when `rows` is a contiguous ascending run (assignment is then a plain copy)."""
    if rows.size and int(rows[-1]) - int(rows[0]) + 1 == rows.size and (rows.size < 3 or rows[1] == rows[0] + 1):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _assemble(n: int, pieces: list[_Piece]) -> Any:
    """One field's array over all rows from the pieces that decoded it."""
    arrays: list[tuple[np.ndarray, np.ndarray]] = []
    uniform = True
    for p in pieces:
        if p.kind == "a":
            arrays.append((p.rows, p.value))
        elif p.kind == "o":
            arr = _as_array(p.value)
            if arr is None:
                uniform = False
                break
            arrays.append((p.rows, arr))
        else:
            uniform = False
            break
    if uniform and arrays:
        shapes = {a.shape[1:] for _, a in arrays}
        if len(shapes) == 1:
            out = np.empty((n, *shapes.pop()), dtype=np.result_type(*[a.dtype for _, a in arrays]))
            for rows, a in arrays:
                out[_row_index(rows)] = a
            return out
        if all(a.ndim == 2 and a.dtype.kind == "f" for _, a in arrays):  # sequences of varying length
            out = np.full((n, max(a.shape[1] for _, a in arrays)), np.nan)
            for rows, a in arrays:
                out[rows, :a.shape[1]] = a
            return out
    out = np.empty(n, dtype=object)
    holder = np.empty(1, dtype=object)
    for p in pieces:
        if p.kind == "c":
            holder[0] = p.value
            out[_row_index(p.rows)] = holder
        elif p.kind == "o":
            for r, v in zip(p.rows, p.value, strict=True):
                out[r] = v
        else:
            for r, v in zip(p.rows, p.value, strict=True):
                out[r] = v
    return out


# ------------------------------------------------------------------------------------ one file

class _FileReader:
    """Reads one MCAP file's messages into the topic accumulators."""

    def __init__(self, path: Path, wanted: Sequence[str] | None, expected: Mapping[str, str],
                 accumulators: dict[str, _TopicAccumulator], messages: list[str]):
        self.path = path
        self.wanted = wanted
        self.expected = expected
        self.acc = accumulators
        self.warn = messages
        self.seen_topics: set[str] = set()
        self.schemas: dict[int, _Schema] = {}
        self.channels: dict[int, _Channel] = {}
        self.targets: dict[int, _TopicAccumulator | None] = {}
        self.first_time: int | None = None
        self.last_time: int | None = None
        self.chunks_read = 0
        self.from_summary = False
        self.lost: list[tuple[_ChunkRef, str]] = []  # chunks the summary lists that cannot be read
        self.orphans: dict[int, int] = {}  # channel id -> messages seen without a channel record
        self.undefined: dict[int, _Channel] = {}  # channels seen before (or without) their schema
        self.salvaged_schemas: set[int] = set()  # read from a damaged summary: replaced by any other copy
        self.salvaged_channels: set[int] = set()

    def read(self) -> None:
        with open(self.path, "rb") as fh:
            size = fh.seek(0, 2)
            if size == 0:
                raise BagError(f"{self.path}: file is empty, not an MCAP bag")
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                self._check_magic(mm, size)
                refs = self._read_summary(mm, size)
                if refs is None:  # no summary, a damaged one, or one without chunk indexes
                    self._linear_scan(mm, size)
                else:
                    self.from_summary = True
                    self._run_chunks(mm, refs)
                self._warn_orphans()

    def _check_magic(self, mm: mmap.mmap, size: int) -> None:
        if mm[:8] == MAGIC:
            return
        if size >= 8 + 9 and (mm[size - 8:size] == MAGIC or mm[8] == 0x01):  # header record follows
            self._warn(f"{self.path}: the leading magic bytes are damaged; reading the records anyway")
            return
        raise BagError(f"{self.path}: not an MCAP file (magic bytes {mm[:8]!r})")

    def _run_chunks(self, mm: mmap.mmap, refs: list[_ChunkRef]) -> None:
        """Decompress chunks on worker threads (zstd and crc32 release the GIL), decode them in order."""
        starts = [r.start_time for r in refs if r.start_time or r.end_time]
        if starts:
            self._note_time(min(starts), min(starts))
        pending: deque[tuple[_ChunkRef, Future | None]] = deque()
        with ThreadPoolExecutor(max_workers=DECOMPRESS_THREADS) as pool:
            for ref in refs:
                needed = not (self.from_summary and ref.indexes is not None
                              and not any(self._wanted_channel(c) for c in ref.indexes))
                pending.append((ref, pool.submit(_decompress, self.path, mm, ref) if needed else None))
                if len(pending) > CHUNKS_AHEAD:
                    self._process_chunk(*pending.popleft())
            while pending:
                self._process_chunk(*pending.popleft())

    # -- summary path

    def _read_summary(self, mm: mmap.mmap, size: int) -> list[_ChunkRef] | None:
        """Chunks from the summary's chunk index (schemas/channels registered), or None when the file has
        no usable summary (none written, no chunk index in it, or damaged: then it is read record by record)."""
        if size < 8 + 9 + 20 + 8 or mm[size - 8:size] != MAGIC or mm[size - 8 - 29] != OP_FOOTER:
            return None
        foot = size - 8 - 29
        summary_start, _offsets_start, crc = struct.unpack_from("<QQI", mm, foot + 9)
        if summary_start == 0:
            return None  # written without a summary: the records say everything
        if summary_start < 8 or summary_start >= foot:
            self._warn(f"{self.path}: the footer is damaged (summary at byte {summary_start}); reading the records")
            return None
        if crc and zlib.crc32(memoryview(mm)[summary_start:foot + 25]) != crc:
            self._warn(f"{self.path}: the summary is damaged (CRC mismatch); reading the records one by one")
            self._salvage_definitions(mm, summary_start, foot)
            return None
        try:
            indexes = self._summary_records(mm, summary_start, foot)
        except BagError:
            raise  # a readable summary that says the bag is not what was asked for
        except (struct.error, IndexError, ValueError) as exc:
            self._warn(f"{self.path}: the summary is unreadable ({exc}); reading the records one by one")
            self.schemas.clear()
            self.channels.clear()
            self.targets.clear()
            return None
        if not indexes:
            return None  # no chunk index (or an unchunked file): the records say where the messages are
        refs = []
        for chunk in sorted(indexes, key=lambda c: c.offset):
            problem = self._check_indexed_chunk(mm, chunk, summary_start)
            if problem:
                self._note_time(chunk.start_time, chunk.start_time)
                self.lost.append((chunk, problem))
            else:
                refs.append(chunk)
        for chunk, problem in self.lost:
            self._warn_lost_chunk(chunk, problem)
        return refs

    def _salvage_definitions(self, mm: mmap.mmap, start: int, foot: int) -> None:
        """The schema and channel records at the head of a damaged summary, up to the first that is not
        whole: the data section's own copies may sit in a damaged chunk. A copy read later from the data
        section replaces them (they may hold garbage that still parses)."""
        pos = start
        while (span := _record_span(mm, pos, foot)) is not None and span[0] in (OP_SCHEMA, OP_CHANNEL):
            op, ln = span
            pos += 9 + ln
            try:
                if op == OP_SCHEMA:
                    schema = _parse_schema_record(mm, pos - ln)
                    parse_schema(normalize_type_name(schema.name), schema.data.decode("utf-8"))
                    if schema.id not in self.schemas:
                        self.schemas[schema.id] = schema
                        self.salvaged_schemas.add(schema.id)
                    continue
                channel = _parse_channel_record(mm, pos - ln)
                if channel.schema_id in self.schemas and channel.id not in self.channels:
                    self._add_channel(channel)
                    self.salvaged_channels.add(channel.id)
            except (struct.error, IndexError, UnicodeError, CdrError):
                continue
            except BagError:  # a damaged definition that asks for what cannot be read: forget it
                self._forget_channel(channel.id)

    def _forget_channel(self, cid: int) -> None:
        """Undo a salvaged channel (its messages not read yet) so the data section's copy can define it."""
        ch = self.channels.pop(cid, None)
        self.targets.pop(cid, None)
        self.salvaged_channels.discard(cid)
        if ch is None or any(c.topic == ch.topic for c in self.channels.values()):
            return
        self.seen_topics.discard(ch.topic)
        acc = self.acc.get(ch.topic)
        if acc is not None and acc.n == 0:
            del self.acc[ch.topic]

    def _summary_records(self, mm: mmap.mmap, start: int, foot: int) -> list[_ChunkRef]:
        refs: list[_ChunkRef] = []
        pos = start
        while pos < foot:
            op = mm[pos]
            (ln,) = struct.unpack_from("<Q", mm, pos + 1)
            body = pos + 9
            if body + ln > foot:
                raise ValueError(f"record at byte {pos} runs past the footer")
            if op == OP_SCHEMA:
                s = _parse_schema_record(mm, body)
                self.schemas[s.id] = s
            elif op == OP_CHANNEL:
                self._add_channel(_parse_channel_record(mm, body))
            elif op == OP_CHUNK_INDEX:
                refs.append(_parse_chunk_index(mm, body))
            pos = body + ln
        return refs

    def _check_indexed_chunk(self, mm: mmap.mmap, ref: _ChunkRef, data_end: int) -> str:
        """'' when the chunk the index points at can be read, else what is wrong; reads its CRC and message
        indexes (wanted channels only; a damaged message index is dropped: the records are walked instead)."""
        header = 9 + 28 + 4 + len(ref.compression.encode()) + 8
        if ref.offset < 8 or ref.offset + ref.record_len > data_end or ref.record_len != header + ref.data_len:
            return "the chunk index does not fit the file"
        if ref.compression not in ("", "zstd", "lz4"):
            return f"unknown compression {ref.compression!r}"
        ref.crc = struct.unpack_from("<I", mm, ref.offset + 9 + 24)[0]
        if not ref.crc:  # without a CRC the header is all there is to check the chunk by
            try:
                own = _parse_chunk_header(mm, ref.offset, struct.unpack_from("<Q", mm, ref.offset + 1)[0])
            except (BagError, struct.error, IndexError):
                return "its header is damaged"
            if (mm[ref.offset] != OP_CHUNK or own.data_start != ref.data_start or own.data_len != ref.data_len
                    or own.compression != ref.compression or own.uncompressed_size != ref.uncompressed_size):
                return "its header does not match the chunk index"
        offsets = ref.index_offsets
        if offsets is None:
            return ""
        indexes = {}
        for cid, off in offsets.items():
            if not (self._wanted_channel(cid) or cid not in self.channels):
                indexes[cid] = np.zeros((0, 2), np.uint64)  # present, not needed
                continue
            entries = _checked_message_index(mm, off, cid, data_end)
            if entries is None:
                return ""  # damaged: walk the chunk's records instead
            indexes[cid] = entries
        ref.indexes = indexes
        return ""

    def _warn_lost_chunk(self, ref: _ChunkRef, problem: str) -> None:
        self._warn(f"{self.path}: chunk at byte {ref.offset} is corrupt ({problem}); skipped, losing "
                   f"t = {self._relative_time(ref.start_time):.3f} … {self._relative_time(ref.end_time):.3f} s")

    # -- linear path (no summary: truncated, damaged, or written without one)

    def _linear_scan(self, mm: mmap.mmap, size: int) -> None:
        """Walk the records from the start; past damage, resynchronise on the next valid record."""
        pos = 8
        current: _ChunkRef | None = None
        refs: list[_ChunkRef] = []
        gaps: list[tuple[int, int, int]] = []  # (first damaged byte, next valid record, chunks before it)
        truncated_at = None
        complete = False
        while pos + 9 <= size:
            record = _valid_record(mm, pos, size)
            if record is None:
                resume = _resync(mm, pos + 1, size)
                if resume is None:
                    truncated_at = pos
                    break
                if current is not None:  # its message index may be incomplete: walk its records
                    current.indexes = None
                    refs.append(current)
                    current = None
                gaps.append((pos, resume, len(refs)))
                pos = resume
                continue
            op, ln = record
            body = pos + 9
            if op == OP_MESSAGE_INDEX:
                if current is not None:
                    cid, entries = _parse_message_index(mm, body)
                    current.indexes = current.indexes or {}
                    current.indexes[cid] = entries
                pos = body + ln
                continue
            if current is not None:
                refs.append(current)
                current = None
            if op == OP_CHUNK:
                current = _parse_chunk_header(mm, pos, ln)
            elif op == OP_SCHEMA:
                self._add_schema(_parse_schema_record(mm, body))
            elif op == OP_CHANNEL:
                self._add_channel(_parse_channel_record(mm, body))
            elif op == OP_MESSAGE:
                self._loose_message(mm, pos, ln)
            elif op in _END_OF_DATA:
                complete = True
                break
            pos = body + ln
        else:
            truncated_at = pos if pos < size else None
        if current is not None:
            refs.append(current)
        self._run_chunks(mm, refs)
        self._warn_gaps(gaps, refs, size if truncated_at is None else truncated_at)
        if not complete:
            t = self._relative_time(self.last_time)
            where = f"at byte {truncated_at}" if truncated_at is not None else "at its end"
            if self.first_time is None:
                self._warn(f"{self.path}: file is truncated {where} (no summary or footer): it holds no "
                           f"complete chunk or message")
            else:
                self._warn(f"{self.path}: file is truncated {where} (no summary or footer): read "
                           f"{self.chunks_read} complete chunks; data truncated after t = {t:.3f} s "
                           f"(after the first message), the rest is lost")

    def _warn_gaps(self, gaps: list[tuple[int, int, int]], refs: list[_ChunkRef], end: int) -> None:
        for start, resume, before in gaps:
            t0 = self._relative_time(refs[before - 1].end_time) if before else 0.0
            t1 = self._relative_time(refs[before].start_time) if before < len(refs) else None
            span = f"t = {t0:.3f} … {t1:.3f} s" if t1 is not None else f"what follows t = {t0:.3f} s"
            self._warn(f"{self.path}: bytes {start} … {resume} are damaged (no valid record); skipped, "
                       f"losing {span}")

    def _relative_time(self, t: int | None) -> float:
        if t is None or self.first_time is None:
            return 0.0
        return (t - self.first_time) * 1e-9

    def _warn_orphans(self) -> None:
        """Messages whose channel record was lost to damage cannot be decoded: say how many."""
        for cid, ch in sorted(self.undefined.items()):
            if cid not in self.channels:
                self.seen_topics.add(ch.topic)
                self._warn(f"{self.path}: topic {ch.topic} skipped ({self.orphans.get(cid, 0)} messages): its "
                           f"schema (id {ch.schema_id}) is not in the file")
        for cid, n in sorted(self.orphans.items()):
            if cid not in self.channels and cid not in self.undefined:
                self._warn(f"{self.path}: {n} messages on channel {cid} skipped: its channel record was lost")

    # -- channels

    def _add_schema(self, schema: _Schema) -> None:
        """A schema from the data section; it replaces one salvaged from a damaged summary."""
        old = self.schemas.get(schema.id)
        if old is not None and schema.id not in self.salvaged_schemas:
            return
        self.schemas[schema.id] = schema
        self.salvaged_schemas.discard(schema.id)
        if old is not None and old != schema:
            for cid in [c for c in self.salvaged_channels if self.channels[c].schema_id == schema.id]:
                self._forget_channel(cid)

    def _add_channel(self, ch: _Channel) -> None:
        if ch.id in self.channels:
            if ch.id not in self.salvaged_channels or self.channels[ch.id] == ch:
                return
            self._forget_channel(ch.id)
        if ch.schema_id not in self.schemas and ch.schema_id != 0:
            # its schema record lost to damage (or not yet read: a copy in a later chunk may define both)
            self.undefined.setdefault(ch.id, ch)
            return
        self.channels[ch.id] = ch
        self.seen_topics.add(ch.topic)
        if self.wanted is not None and not any(_matches(w, ch.topic) for w in self.wanted):
            self.targets[ch.id] = None
            return
        schema = self.schemas.get(ch.schema_id)
        if schema is None:
            self._unsupported(ch, "no schema (schema id 0)")
            return
        if ch.encoding != "cdr":
            self._unsupported(ch, f"message encoding {ch.encoding!r} (only 'cdr' is supported)")
            return
        if schema.encoding != "ros2msg":
            self._unsupported(ch, f"schema encoding {schema.encoding!r} (only 'ros2msg' is supported)")
            return
        type_name = normalize_type_name(schema.name)
        for want, exp in self.expected.items():
            if _matches(want, ch.topic) and normalize_type_name(exp) != type_name:
                raise BagError(f"{self.path}: topic {ch.topic} has type {type_name}, expected {normalize_type_name(exp)}")
        acc = self.acc.get(ch.topic)
        if acc is None:
            try:
                defs = parse_schema(type_name, schema.data.decode("utf-8", errors="replace"))
            except CdrError as exc:
                raise BagError(f"{self.path}: topic {ch.topic}: {exc}") from None
            acc = self.acc[ch.topic] = _TopicAccumulator(ch.topic, type_name, defs)
        elif acc.type_name != type_name:
            raise BagError(f"{self.path}: topic {ch.topic} has two types: {acc.type_name} and {type_name}")
        self.targets[ch.id] = acc

    def _unsupported(self, ch: _Channel, what: str) -> None:
        if self.wanted is not None:
            raise BagError(f"{self.path}: topic {ch.topic} uses {what}")
        self._warn(f"{self.path}: topic {ch.topic} skipped: it uses {what}")
        self.targets[ch.id] = None

    def _wanted_channel(self, cid: int) -> bool:
        return self.targets.get(cid) is not None

    def _warn(self, message: str) -> None:
        self.warn.append(message)
        warnings.warn(BagWarning(message), stacklevel=4)

    # -- messages

    def _loose_message(self, mm: mmap.mmap, pos: int, ln: int) -> None:
        cid, _seq, lt, pt = struct.unpack_from("<HIQQ", mm, pos + 9)
        acc = self.targets.get(cid)
        self._note_time(lt, lt)
        if acc is None:
            return
        data = np.frombuffer(mm, np.uint8, ln - 22, pos + MESSAGE_HEADER_SIZE).copy()
        acc.add_block(_Block(data, 0, data.size, 1, data.size), np.array([lt], np.int64), np.array([pt], np.int64))

    def _note_time(self, lo: int, hi: int) -> None:
        self.first_time = lo if self.first_time is None else min(self.first_time, lo)
        self.last_time = hi if self.last_time is None else max(self.last_time, hi)

    def _process_chunk(self, ref: _ChunkRef, job: Future | None) -> None:
        if job is None:  # nothing wanted in this chunk
            self._note_time(ref.start_time, ref.end_time)
            self.chunks_read += 1
            return
        raw, problem = job.result()
        if raw is None:
            self._warn(f"{self.path}: chunk at byte {ref.offset} is corrupt ({problem}); skipped, losing "
                       f"t = {self._relative_time(ref.start_time):.3f} … {self._relative_time(ref.end_time):.3f} s")
            return
        self.chunks_read += 1
        buf = np.frombuffer(raw, np.uint8)
        headers = self._indexed_headers(raw, buf, ref)
        if headers is None:  # no usable message index: walk the records
            offsets = self._scan_records(raw, 0, len(raw), collect=True)
            for cid, o in offsets.items():
                if cid not in self.channels:
                    self.orphans[cid] = self.orphans.get(cid, 0) + len(o)
            headers = {cid: (o, _headers(buf, o)) for cid, o in offsets.items() if self._wanted_channel(cid)}
        self._note_time(ref.start_time, ref.end_time)
        for cid, (offs, h) in headers.items():
            acc = self.targets.get(cid)
            if acc is not None:
                _add_channel_messages(acc, buf, offs, h)
            elif cid not in self.channels:
                self.orphans[cid] = self.orphans.get(cid, 0) + len(offs)

    def _indexed_headers(self, raw: bytes, buf: np.ndarray, ref: _ChunkRef
                         ) -> dict[int, tuple[np.ndarray, np.ndarray]] | None:
        """channel -> (record offsets, record headers) from the message index, or None if unusable."""
        if not ref.indexes:
            return None
        out = {}
        for cid, entries in ref.indexes.items():
            if not entries.size or not (self._wanted_channel(cid) or not self.from_summary):
                continue
            offs = entries[:, 1].astype(np.int64)
            if offs.size > 1 and (offs[1:] < offs[:-1]).any():
                offs = np.sort(offs)
            if offs[0] < 0 or offs[-1] + MESSAGE_HEADER_SIZE > buf.size:
                return None
            h = _headers(buf, offs)
            ends = offs + 9 + h["len"].astype(np.int64)
            if not ((h["op"] == OP_MESSAGE).all() and (h["ch"] == cid).all() and (ends <= buf.size).all()):
                return None
            out[cid] = (offs, h)
        if not self.from_summary and out:
            self._scan_gaps(raw, out)
        return out

    def _scan_gaps(self, raw: bytes, headers: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
        """Parse the records between the indexed messages (schemas and channels kept in the chunk)."""
        offs = np.concatenate([o for o, _ in headers.values()])
        ends = np.concatenate([o + 9 + h["len"].astype(np.int64) for o, h in headers.values()])
        order = np.argsort(offs, kind="stable")
        offs, ends = offs[order], ends[order]
        gaps = [(0, int(offs[0]))] if offs[0] > 0 else []
        gaps += [(int(ends[i]), int(offs[i + 1])) for i in np.flatnonzero(ends[:-1] != offs[1:])]
        if ends[-1] < len(raw):
            gaps.append((int(ends[-1]), len(raw)))
        for start, stop in gaps:
            self._scan_records(raw, start, stop, collect=False)

    def _scan_records(self, raw: bytes, pos: int, end: int, collect: bool) -> dict[int, np.ndarray]:
        """Walk chunk records one by one: channels and schemas, and (collect) message offsets."""
        found: dict[int, list[int]] = {}
        while pos + 9 <= end:
            op = raw[pos]
            (ln,) = struct.unpack_from("<Q", raw, pos + 1)
            body = pos + 9
            if body + ln > end:
                self._warn(f"{self.path}: a record inside the chunk runs past its end; rest of chunk skipped")
                break
            if op == OP_MESSAGE:
                if collect:
                    (cid,) = struct.unpack_from("<H", raw, body)
                    found.setdefault(cid, []).append(pos)
            elif op == OP_SCHEMA:
                self._add_schema(_parse_schema_record(raw, body))
            elif op == OP_CHANNEL:
                self._add_channel(_parse_channel_record(raw, body))
            pos = body + ln
        return {cid: np.array(v, np.int64) for cid, v in found.items()}


_KNOWN_COMPRESSION = ("", "zstd", "lz4")
# Records that end the data section: the data end, the footer, or any record of the summary section.
_END_OF_DATA = frozenset({OP_DATA_END, OP_FOOTER, OP_CHUNK_INDEX, 0x0A, 0x0B, 0x0D, 0x0E})
_RESYNC_WINDOW = 1 << 16


def _record_span(b: Any, pos: int, size: int) -> tuple[int, int] | None:
    """(opcode, body length) of a record at `pos` whose opcode is known and whose length fits the file."""
    if pos + 9 > size:
        return None
    op = b[pos]
    if op == 0 or op > 0x0F:
        return None
    (ln,) = struct.unpack_from("<Q", b, pos + 1)
    return (op, ln) if pos + 9 + ln <= size else None


def _valid_record(b: Any, pos: int, size: int) -> tuple[int, int] | None:
    """_record_span, and for the records whose structure is fixed, a body that agrees with its length."""
    span = _record_span(b, pos, size)
    if span is None:
        return None
    op, ln = span
    if op == OP_CHUNK:
        if ln < 28 + 4 + 8:
            return None
        (clen,) = struct.unpack_from("<I", b, pos + 9 + 28)
        if clen > 8 or pos + 9 + 32 + clen + 8 > size:
            return None
        compression = bytes(b[pos + 41:pos + 41 + clen])
        (n,) = struct.unpack_from("<Q", b, pos + 41 + clen)
        if compression.decode("latin-1") not in _KNOWN_COMPRESSION or 28 + 4 + clen + 8 + n != ln:
            return None
    elif op == OP_MESSAGE and ln < 22:
        return None
    elif op == OP_MESSAGE_INDEX and (ln < 6 or (ln - 6) % 16 or struct.unpack_from("<I", b, pos + 11)[0] != ln - 6):
        return None
    elif op == OP_DATA_END and ln != 4:
        return None
    return span


def _resync(b: Any, start: int, size: int) -> int | None:
    """The first position from `start` where a valid record begins and the file continues with another
    (or ends): where reading resumes after damage. Garbage passes both tests with odds of about 2^-40."""
    ops = np.array(sorted({OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END,
                           0x09, 0x0C}), np.uint8)
    view = np.frombuffer(b, np.uint8)
    for lo in range(start, size - 8, _RESYNC_WINDOW):
        hi = min(lo + _RESYNC_WINDOW, size - 8)
        for k in np.flatnonzero(np.isin(view[lo:hi], ops)):
            pos = lo + int(k)
            record = _valid_record(b, pos, size)
            if record is None:
                continue
            after = pos + 9 + record[1]
            if after == size or _record_span(b, after, size) is not None:
                return pos
    return None


def _decompress(path: Path, mm: mmap.mmap, ref: _ChunkRef) -> tuple[bytes | None, str]:
    """(uncompressed records, '') or (None, what is wrong); safe to run on a worker thread."""
    comp = memoryview(mm)[ref.data_start:ref.data_start + ref.data_len]
    try:
        if ref.compression == "":
            raw = bytes(comp)
        elif ref.compression == "zstd":
            import zstandard
            raw = zstandard.ZstdDecompressor().decompress(comp, max_output_size=ref.uncompressed_size)
        elif ref.compression == "lz4":
            import lz4.frame
            raw = lz4.frame.decompress(bytes(comp))
        else:
            return None, f"unknown compression {ref.compression!r}"
    except Exception as exc:  # zstd / lz4 raise their own error types
        return None, f"{ref.compression} error: {exc}"
    finally:
        comp.release()
    if len(raw) != ref.uncompressed_size:
        return None, f"{len(raw)} bytes uncompressed, the chunk header says {ref.uncompressed_size}"
    if ref.crc and zlib.crc32(raw) != ref.crc:
        return None, "CRC mismatch"
    return raw, ""


_HEADER_DTYPE = np.dtype({"names": ["op", "len", "ch", "log", "pub"], "formats": ["u1", "<u8", "<u2", "<i8", "<i8"],
                          "offsets": [0, 1, 9, 15, 23], "itemsize": MESSAGE_HEADER_SIZE})


def _window(buf: np.ndarray, width: int) -> np.ndarray:
    """Zero-copy (len - width + 1, width) view: row i is buf[i:i + width]."""
    return np.ndarray((buf.size - width + 1, width), np.uint8, buf, 0, (1, 1))


def _rows(buf: np.ndarray, starts: np.ndarray, width: int) -> _Block:
    """The `width` bytes at each of `starts`: in place when evenly spaced, else gathered into a copy."""
    k = starts.size
    step = int(starts[1] - starts[0]) if k > 1 else width
    if k == 1 or (step >= width and bool((np.diff(starts) == step).all())):
        return _Block(buf, int(starts[0]), step, k, width)
    gathered = _window(buf, width)[starts]
    return _Block(gathered.reshape(-1), 0, width, k, width)


def _headers(buf: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """Message record headers (opcode, length, channel, log_time, publish_time) at `offs`."""
    block = _rows(buf, offs, MESSAGE_HEADER_SIZE)
    return np.ascontiguousarray(block.bytes2d()).view(_HEADER_DTYPE).ravel()


def _add_channel_messages(acc: _TopicAccumulator, buf: np.ndarray, offs: np.ndarray, h: np.ndarray) -> None:
    """Hand one chunk's messages of one channel to its accumulator, grouped by byte length."""
    lengths = h["len"].astype(np.int64) - 22
    log_t, pub_t = h["log"], h["pub"]
    if (lengths < 0).any() or (offs + MESSAGE_HEADER_SIZE + lengths > buf.size).any():
        raise BagError(f"topic {acc.topic}: a message record length is inconsistent with its chunk")
    first = int(lengths[0])
    if (lengths == first).all():
        acc.add_block(_rows(buf, offs + MESSAGE_HEADER_SIZE, first), log_t, pub_t)
        return
    sizes, inverse = np.unique(lengths, return_inverse=True)
    for i, size in enumerate(sizes):
        sel = np.flatnonzero(inverse == i)
        acc.add_block(_rows(buf, offs[sel] + MESSAGE_HEADER_SIZE, int(size)), log_t[sel], pub_t[sel])


# ------------------------------------------------------------------------------------ the API

def read_bag(path: str | Path | Sequence[str | Path],
             topics: Iterable[str] | Mapping[str, str] | None = None, *, missing_ok: bool = False) -> BagData:
    """Read a rosbag2 MCAP bag into numpy arrays, one TopicData per topic.

    - `path`: a `.mcap` file, a rosbag2 bag directory (its `*.mcap` files in split order), or a list
      of files.
    - `topics`: None (every topic), names (`["limb_states", "/ee_wrench"]`; a relative name matches
      `/name` or a unique `…/name`), or a mapping name -> expected type (`{"limb_states":
      "sensor_msgs/msg/JointState"}`). The result is keyed by the names asked for (by topic name
      when None); looking up `"limb_states"` or `"/limb_states"` works either way. With
      `missing_ok=True` a name the bag does not have is left out of the result instead of raising.
    - Every TopicData has `topic`, `type_name`, `log_time` (int64 ns, receive time), `publish_time`
      (int64 ns, send time) and `fields`: one array per leaf field by dotted path
      (`header.stamp.sec`, `wrench.force.x`, …), one row per message, rows in log_time order (file
      order for ties). Fields are also attributes and items (`d.position`, `d["header.frame_id"]`).
      Numbers give numeric arrays ((n,), or (n, k) for arrays; bool arrays for bool); strings,
      arrays of messages and anything that varies in shape give object arrays (sequences of floats
      that vary in length are NaN-padded). Added for convenience:
      * each `builtin_interfaces/Time` field P: `fields[P]` in float seconds (P.sec / P.nanosec
        kept), and `stamp` / `frame_id` for `header.stamp` / `header.frame_id`;
      * geometry_msgs Vector3 / Point / Quaternion fields stacked as (n, 3) / (n, 4) (x, y, z[, w]);
      * sensor_msgs/JointState: `names` (tuple), `position`, `velocity`, `effort` (n, len(names)),
        columns in `names` order whatever each message's order, NaN where a message lacks a joint
        or an array is empty (`name` keeps each message's own names);
      * geometry_msgs/WrenchStamped (and Wrench): `force`, `torque` (n, 3); TwistStamped / Twist:
        `linear`, `angular`;
      * geometry_msgs/PoseStamped (and Pose): `position` (n, 3), `orientation` (n, 4) x y z w,
        `yaw` (n,) [rad] about z;
      * compliant_arm_msgs: their fields as declared, e.g. `stiffness` (n, 9) row-major,
        `stroke_saturated` (n, 3) bool, `cycles` (n,) uint64, `mode` object array of str,
        `window_start` (n,) float seconds.
    - Errors: BagError (a ValueError) names the file, topic or type at fault: a topic asked for that
      the bag does not have (MissingTopicError, also a KeyError; the message lists the topics the
      bag has), a type other than the one expected, a schema or encoding that is not ros2msg / cdr,
      a file that is not MCAP.
    - Damage: a file cut off mid-write yields every complete chunk and warns (BagWarning) "… data
      truncated after t = … s"; a corrupt chunk (CRC, size or decompression error) is skipped with a
      warning giving its byte position and time span. Warnings are also listed in `.warnings`.
    """
    files, notes = bag_files_and_notes(path)
    expected: dict[str, str] = dict(topics) if isinstance(topics, Mapping) else {}
    wanted = None if topics is None else list(topics)
    if wanted is not None and not wanted:
        raise BagError("no topics asked for (topics=[]); pass None to read every topic")
    accumulators: dict[str, _TopicAccumulator] = {}
    messages: list[str] = list(notes)
    for note in notes:
        warnings.warn(BagWarning(note), stacklevel=2)
    seen_topics: set[str] = set()
    for f in files:
        reader = _FileReader(f, wanted, expected, accumulators, messages)
        reader.read()
        seen_topics |= reader.seen_topics
    found = {t: acc.finish() for t, acc in accumulators.items()}
    for t, acc in accumulators.items():
        if acc.n == 0:
            acc.add_empty_layout()
            found[t] = acc.finish()
    if wanted is None:
        return BagData(found, warnings_=messages, files=files, topics_seen=seen_topics)
    out = BagData(warnings_=messages, files=files, topics_seen=seen_topics)
    names = list(found)
    for w in wanted:
        try:
            out[w] = found[_resolve_topic(w, names)]
        except MissingTopicError:
            if missing_ok:
                continue
            damage = f" (the bag is damaged: {'; '.join(messages)})" if messages else ""
            raise MissingTopicError(f"{', '.join(str(f) for f in files)}: no topic {w!r} in the bag; its topics: "
                                    f"{', '.join(sorted(seen_topics)) or 'none'}{damage}") from None
    return out


def seconds(times_ns: np.ndarray, origin_ns: int | None = None) -> np.ndarray:
    """Nanosecond timestamps as float seconds after `origin_ns` (default: the first one)."""
    if len(times_ns) == 0:
        return np.zeros(0)
    origin = int(times_ns[0]) if origin_ns is None else origin_ns
    return (np.asarray(times_ns, np.int64) - origin) * 1e-9


__all__ = ["BagData", "BagError", "BagWarning", "MissingTopicError", "TopicData", "bag_files", "read_bag",
           "seconds"]
