"""ROS 2 message definitions (`ros2msg` schema text) and the suite's one CDR codec, numpy only (no rclpy).

Four jobs, all driven by schema text (a bag's, or a type's own; no installed message packages needed):
- `parse_schema` turns rosbag2's `ros2msg` text (root definition, then `====…` / `MSG: pkg/Name`
  sections) into `MsgDef`s;
- `decode_message` is the generic per-message decoder (nested dicts), for any layout;
- `message_layout` walks one serialized message and returns where every numeric leaf lives and which
  bytes fix the layout (lengths, strings), so messages with the same layout can be decoded as a
  block with numpy instead of one by one (and joint_state_cdr's fast path per message);
- `encode_message` writes one message from nested dicts, as rclpy's serializer does (padding zeroed).

Encoding: classic CDR (XCDR1) as rmw_fastrtps writes it — a 4-byte encapsulation header
(0x00 0x01 = little endian, 0x00 0x00 = big endian), then fields in order, each primitive aligned to
its own size (8-byte types to 8) relative to the end of the header; strings are a uint32 length
(including the NUL) and the bytes; sequences a uint32 count and the elements; fixed arrays the
elements only.
"""
from __future__ import annotations

import re
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

# rosidl primitive -> numpy dtype code (byte and char are uint8 in ROS 2).
PRIMITIVES: dict[str, str] = {
    "bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "i2",
    "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8",
    "float32": "f4", "float64": "f8",
}
# numpy dtype code -> struct format character
STRUCT_CODES = {
    "?": "?", "u1": "B", "i1": "b", "i2": "h", "u2": "H", "i4": "i", "u4": "I",
    "i8": "q", "u8": "Q", "f4": "f", "f8": "d",
}
SEPARATOR = "=" * 80
ENCAPSULATION_SIZE = 4

# builtin_interfaces are referenced by almost every message; a bag written without their sections
# still decodes.
_BUILTIN_FALLBACK = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n",
}

_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_/]*)(?:<=(\d+))?(?:\[(<=)?(\d*)\])?$")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class CdrError(ValueError):
    """A schema or a serialized message that cannot be understood (the message says which)."""


@dataclass(frozen=True)
class Field:
    """One field of a message definition."""

    name: str
    type: str  # a PRIMITIVES key, 'string', 'wstring' or a full name 'pkg/msg/Name'
    array_size: int | None = None  # fixed array length T[N]
    is_sequence: bool = False  # T[] or T[<=N]

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVES


@dataclass(frozen=True)
class MsgDef:
    """A message type: its full name and fields in wire order."""

    name: str
    fields: tuple[Field, ...]


def normalize_type_name(name: str, package: str | None = None) -> str:
    """'pkg/Name' or 'pkg/msg/Name' (or bare 'Name' inside `package`) -> 'pkg/msg/Name'."""
    parts = name.split("/")
    if len(parts) == 3:
        return name
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 1 and package:
        return f"{package}/msg/{name}"
    raise CdrError(f"message type name {name!r} is not of the form 'pkg/msg/Name' or 'pkg/Name'")


def parse_msg_text(type_name: str, text: str) -> MsgDef:
    """Fields of one `.msg` text (constants and comments skipped, default values ignored)."""
    package = type_name.split("/")[0]
    fields = []
    for lineno, raw_line in enumerate(text.splitlines(), 1):
        line = raw_line.split("#", 1)[0].strip()
        if not line:
            continue
        type_token, _, rest = line.partition(" ")
        rest = rest.strip()
        name_token = rest.split()[0] if rest else ""
        if "=" in name_token or rest[len(name_token):].lstrip().startswith("="):
            continue  # constant: TYPE NAME=VALUE
        m = _TYPE_RE.match(type_token)
        if not m or not _NAME_RE.match(name_token):
            raise CdrError(f"{type_name} line {lineno}: cannot parse field {raw_line.strip()!r}")
        base, _string_bound, seq_bound, size = m.groups()
        if base not in PRIMITIVES and base not in ("string", "wstring"):
            base = normalize_type_name(base, package)
        if m.group(0).endswith("]"):
            if seq_bound or size == "":
                fields.append(Field(name_token, base, None, True))
            else:
                fields.append(Field(name_token, base, int(size), False))
        else:
            fields.append(Field(name_token, base))
    return MsgDef(type_name, tuple(fields))


def parse_schema(root_type: str, text: str) -> dict[str, MsgDef]:
    """All definitions in a rosbag2 `ros2msg` schema, keyed by 'pkg/msg/Name'; checks completeness."""
    root_type = normalize_type_name(root_type)
    sections = re.split(r"^=+\s*$", text, flags=re.MULTILINE)
    defs: dict[str, MsgDef] = {root_type: parse_msg_text(root_type, sections[0])}
    for section in sections[1:]:
        body = section.lstrip("\n")
        header, _, rest = body.partition("\n")
        if not header.startswith("MSG:"):
            raise CdrError(f"schema of {root_type}: section starting {header!r} has no 'MSG: pkg/Name' line")
        name = normalize_type_name(header[4:].strip())
        defs[name] = parse_msg_text(name, rest)
    for name, fallback in _BUILTIN_FALLBACK.items():
        defs.setdefault(name, parse_msg_text(name, fallback))
    for d in list(defs.values()):
        for f in d.fields:
            if not f.is_primitive and f.type not in ("string", "wstring") and f.type not in defs:
                raise CdrError(f"schema of {root_type}: definition of {f.type} (field {d.name}.{f.name}) is missing")
    return defs


class _Cursor:
    """Read position in one serialized message."""

    __slots__ = ("buf", "pos", "end", "little")

    def __init__(self, buf: bytes | memoryview):
        if len(buf) < ENCAPSULATION_SIZE:
            raise CdrError(f"message of {len(buf)} bytes is shorter than the CDR header")
        kind = buf[1]
        if buf[0] != 0 or kind not in (0, 1):
            raise CdrError(f"unsupported CDR encapsulation {bytes(buf[:2]).hex()} (expected 0001 or 0000)")
        self.buf = buf
        self.pos = ENCAPSULATION_SIZE
        self.end = len(buf)
        self.little = kind == 1

    def align(self, size: int) -> None:
        self.pos += -(self.pos - ENCAPSULATION_SIZE) % size

    def need(self, size: int) -> None:
        if self.pos + size > self.end:
            raise CdrError(f"message ends at byte {self.end}, needed {size} bytes at {self.pos}")

    def uint32(self) -> int:
        self.align(4)
        self.need(4)
        value = struct.unpack_from("<I" if self.little else ">I", self.buf, self.pos)[0]
        self.pos += 4
        return value

    def count(self, element_size: int = 1) -> int:
        """A sequence or string length, refused when the elements cannot fit in what is left."""
        n = self.uint32()
        if n * element_size > self.end - self.pos:
            raise CdrError(f"sequence length {n} at byte {self.pos - 4} is implausible: only "
                           f"{self.end - self.pos} bytes follow")
        return n


def _dtype(code: str, little: bool) -> np.dtype:
    return np.dtype(code if code in ("?", "u1", "i1") else ("<" if little else ">") + code)


def _read_string(cur: _Cursor) -> str:
    n = cur.count()
    raw = bytes(cur.buf[cur.pos:cur.pos + n])
    cur.pos += n
    return raw[:-1].decode("utf-8", errors="replace") if n else ""


def _read_value(cur: _Cursor, defs: dict[str, MsgDef], ftype: str) -> Any:
    if ftype in PRIMITIVES:
        code = PRIMITIVES[ftype]
        size = np.dtype(code).itemsize
        cur.align(size)
        cur.need(size)
        value = struct.unpack_from(("<" if cur.little else ">") + STRUCT_CODES[code], cur.buf, cur.pos)[0]
        cur.pos += size
        return value
    if ftype == "string":
        return _read_string(cur)
    if ftype == "wstring":
        raise CdrError("wstring fields are not supported")
    return _read_struct(cur, defs, defs[ftype])


def _read_field(cur: _Cursor, defs: dict[str, MsgDef], f: Field) -> Any:
    if f.array_size is None and not f.is_sequence:
        return _read_value(cur, defs, f.type)
    count = cur.count(_min_size(f.type)) if f.is_sequence else f.array_size
    if f.is_primitive:
        code = PRIMITIVES[f.type]
        dt = _dtype(code, cur.little)
        if count:
            cur.align(dt.itemsize)
        cur.need(count * dt.itemsize)
        arr = np.frombuffer(cur.buf, dt, count, cur.pos).astype(dt.newbyteorder("="))
        cur.pos += count * dt.itemsize
        return arr
    return [_read_value(cur, defs, f.type) for _ in range(count)]


def _min_size(ftype: str) -> int:
    """Fewest bytes one element of a sequence of `ftype` takes (a string: its length word)."""
    if ftype in PRIMITIVES:
        return np.dtype(PRIMITIVES[ftype]).itemsize
    return 4 if ftype in ("string", "wstring") else 1


def _read_struct(cur: _Cursor, defs: dict[str, MsgDef], msgdef: MsgDef) -> dict[str, Any]:
    return {f.name: _read_field(cur, defs, f) for f in msgdef.fields}


def decode_message(defs: dict[str, MsgDef], type_name: str, data: bytes | memoryview) -> dict[str, Any]:
    """Generic decode of one CDR message into nested dicts (numeric arrays as numpy arrays)."""
    return _read_struct(_Cursor(data), defs, defs[type_name])


@dataclass(frozen=True)
class NumericLeaf:
    """A numeric field at a fixed byte offset of every message sharing one layout."""

    path: str
    offset: int
    dtype: np.dtype
    count: int | None  # None: scalar; else number of elements (fixed array or sequence)


@dataclass(frozen=True)
class Layout:
    """Where the fields of one message sit; valid for every message with the same structure bytes."""

    size: int
    numeric: tuple[NumericLeaf, ...]
    constants: dict[str, Any]  # strings and string arrays: fixed by the structure bytes
    structure_index: np.ndarray  # byte positions that fix the layout (lengths, string bytes)
    structure_bytes: np.ndarray  # their values in the template message


class _LayoutWalker:
    """Walks one message recording leaf offsets; gives up (returns None) on sequences of messages."""

    def __init__(self, defs: dict[str, MsgDef], data: bytes | memoryview):
        self.defs = defs
        self.cur = _Cursor(data)
        self.numeric: list[NumericLeaf] = []
        self.constants: dict[str, Any] = {}
        self.structure: list[range] = [range(0, 2)]

    def _u32(self, element_size: int = 1) -> int:
        self.cur.align(4)
        self.structure.append(range(self.cur.pos, self.cur.pos + 4))
        return self.cur.count(element_size)

    def _string(self) -> str:
        n = self._u32()
        self.structure.append(range(self.cur.pos, self.cur.pos + n))
        raw = bytes(self.cur.buf[self.cur.pos:self.cur.pos + n])
        self.cur.pos += n
        return raw[:-1].decode("utf-8", errors="replace") if n else ""

    def walk(self, msgdef: MsgDef, prefix: str) -> bool:
        for f in msgdef.fields:
            path = prefix + f.name
            if f.type == "wstring":
                return False
            if f.array_size is None and not f.is_sequence:
                if f.is_primitive:
                    self._numeric(path, f.type, None)
                elif f.type == "string":
                    self.constants[path] = self._string()
                elif not self.walk(self.defs[f.type], path + "."):
                    return False
                continue
            count = self._u32(_min_size(f.type)) if f.is_sequence else f.array_size
            if f.is_primitive:
                self._numeric(path, f.type, count)
            elif f.type == "string":
                self.constants[path] = tuple(self._string() for _ in range(count))
            else:
                return False  # arrays of messages: decoded per message
        return True

    def _numeric(self, path: str, ftype: str, count: int | None) -> None:
        dt = _dtype(PRIMITIVES[ftype], self.cur.little)
        n = 1 if count is None else count
        if n:
            self.cur.align(dt.itemsize)
        self.cur.need(n * dt.itemsize)
        self.numeric.append(NumericLeaf(path, self.cur.pos, dt, count))
        self.cur.pos += n * dt.itemsize


def message_layout(defs: dict[str, MsgDef], type_name: str, data: bytes | memoryview) -> Layout | None:
    """Layout of `data` (one message), or None when the type has arrays of nested messages."""
    walker = _LayoutWalker(defs, data)
    if not walker.walk(defs[type_name], ""):
        return None
    index = np.fromiter((i for r in walker.structure for i in r), dtype=np.intp)
    template = np.frombuffer(data, np.uint8)
    return Layout(len(data), tuple(walker.numeric), walker.constants, index, template[index].copy())


def default_message(defs: dict[str, MsgDef], type_name: str) -> bytes:
    """CDR bytes (little endian) of a message with zero numbers, empty strings and sequences."""
    return encode_message(defs, type_name, {})


def encode_message(defs: dict[str, MsgDef], type_name: str, value: Mapping[str, Any]) -> bytes:
    """One message as little-endian CDR from nested mappings (missing fields: zero, empty), laid out as
    rclpy's serializer writes it, with the padding zeroed and no spare bytes at the end."""
    out = bytearray(b"\x00\x01\x00\x00")

    def align(size: int) -> None:
        out.extend(bytes(-(len(out) - ENCAPSULATION_SIZE) % size))

    def primitive(ftype: str, v: Any) -> None:
        code = PRIMITIVES[ftype]
        align(np.dtype(code).itemsize)
        out.extend(struct.pack("<" + STRUCT_CODES[code], v))

    def string(text: str) -> None:
        data = string_bytes(text)
        align(4)
        out.extend(struct.pack("<I", len(data)) + data)

    def element(ftype: str, v: Any) -> None:
        if ftype in PRIMITIVES:
            primitive(ftype, v)
        elif ftype == "string":
            string(v)
        elif ftype == "wstring":
            raise CdrError("wstring fields are not supported")
        else:
            message(defs[ftype], v)

    def message(msgdef: MsgDef, v: Mapping[str, Any]) -> None:
        for f in msgdef.fields:
            given = v.get(f.name)
            if f.array_size is None and not f.is_sequence:
                element(f.type, _zero(f.type) if given is None else given)
                continue
            items = list(given) if given is not None else [_zero(f.type)] * (f.array_size or 0)
            if f.is_sequence:
                align(4)
                out.extend(struct.pack("<I", len(items)))
            elif len(items) != f.array_size:
                raise CdrError(f"{msgdef.name}.{f.name} needs {f.array_size} elements, got {len(items)}")
            if f.is_primitive and items:
                code = PRIMITIVES[f.type]
                align(np.dtype(code).itemsize)
                out.extend(struct.pack(f"<{len(items)}{STRUCT_CODES[code]}", *items))
            else:
                for item in items:
                    element(f.type, item)

    message(defs[type_name], value)
    return bytes(out)


def string_bytes(text: str) -> bytes:
    """A string field's bytes after its length word, as rclpy writes it: a C string (UTF-8, NUL-terminated),
    so the text ends at its first NUL."""
    data = text.encode("utf-8")
    end = data.find(b"\x00")
    return (data if end < 0 else data[:end]) + b"\x00"


def _zero(ftype: str) -> Any:
    if ftype in PRIMITIVES:
        return False if ftype == "bool" else 0
    return "" if ftype in ("string", "wstring") else {}


def starts_with_header(defs: dict[str, MsgDef], type_name: str) -> bool:
    """True when the type's first field is a std_msgs/Header (its stamp then leads the message)."""
    fields = defs[type_name].fields
    return bool(fields) and fields[0].type == "std_msgs/msg/Header" and fields[0].array_size is None \
        and not fields[0].is_sequence


def header_stamp_ns(data: bytes) -> int:
    """header.stamp in ns of a message whose first field is a std_msgs/Header (0 if too short)."""
    if len(data) < 12:
        return 0
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def message_size(defs: dict[str, MsgDef], type_name: str, data: bytes | memoryview) -> int:
    """Bytes one message occupies (rmw_serialize may hand back a longer, padded buffer)."""
    cur = _Cursor(data)
    _read_struct(cur, defs, defs[type_name])
    return cur.pos
