"""cdr.encode_message compiled for one message type: flat values in, the same CDR bytes out, no rclpy.

For a message published often enough that building its Python message costs (controller_status: about
100 µs of ControllerStatus.__init__ and property setters with type checks per report), the node hands
the field values to a MessageEncoder and publishes the bytes raw. The rules are cdr.py's (classic CDR,
little endian, each primitive aligned to its size relative to the end of the 4-byte header, padding
zeroed); compiling only groups the fields between two variable-length ones (strings, sequences) into one
struct per possible start alignment, so one call packs each group.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cdr import PRIMITIVES, STRUCT_CODES, CdrError, MsgDef, string_bytes

_ALIGN_PHASES = 8  # the largest primitive: a group's padding depends on its start offset modulo 8
_HEADER = b"\x00\x01\x00\x00"  # encapsulation: little-endian classic CDR


@dataclass(frozen=True)
class _Leaf:
    """A field of the flattened message: `path` is the dotted name of its value in the input mapping."""

    path: str
    type: str
    count: int | None  # None: one value; N: a fixed array of N values
    is_sequence: bool = False


def _leaves(defs: dict[str, MsgDef], msgdef: MsgDef, prefix: str) -> list[_Leaf]:
    out: list[_Leaf] = []
    for f in msgdef.fields:
        path = prefix + f.name
        scalar = f.array_size is None and not f.is_sequence
        if f.type in defs and scalar:
            out += _leaves(defs, defs[f.type], path + ".")
        elif f.type in PRIMITIVES or (f.type == "string" and scalar):
            out.append(_Leaf(path, f.type, f.array_size, f.is_sequence))
        else:
            raise CdrError(f"{msgdef.name}.{f.name}: arrays of {f.type} are not supported by MessageEncoder")
    return out


class _Group:
    """Consecutive fixed-size fields: one struct per start offset modulo 8, the padding written in."""

    def __init__(self, leaves: list[_Leaf]) -> None:
        self.fields = tuple((leaf.path, leaf.count) for leaf in leaves)
        self.structs = tuple(self._struct(leaves, phase) for phase in range(_ALIGN_PHASES))

    @staticmethod
    def _struct(leaves: list[_Leaf], phase: int) -> struct.Struct:
        fmt, pos = "<", phase
        for leaf in leaves:
            size = np.dtype(PRIMITIVES[leaf.type]).itemsize
            n = 1 if leaf.count is None else leaf.count
            if n:
                pad = -pos % size
                fmt += f"{pad}x" if pad else ""
                pos += pad
            fmt += f"{n}{STRUCT_CODES[PRIMITIVES[leaf.type]]}"
            pos += n * size
        return struct.Struct(fmt)

    def values(self, values: Mapping[str, Any]) -> list[Any]:
        out: list[Any] = []
        for path, count in self.fields:
            value = values[path]
            if count is None:
                out.append(value)
            elif len(value) == count:
                out.extend(value)
            else:
                raise CdrError(f"{path} needs {count} elements, got {len(value)}")
        return out


class MessageEncoder:
    """One message type's encoder: `encoder(values)` with `values[path]` for every path in `paths`
    (nested fields dotted, e.g. 'header.stamp.sec'; arrays as sequences) -> the bytes that
    cdr.encode_message writes for the same message. Arrays of strings or of messages are refused
    (CdrError) when compiling."""

    def __init__(self, defs: dict[str, MsgDef], type_name: str) -> None:
        leaves = _leaves(defs, defs[type_name], "")
        self.paths = tuple(leaf.path for leaf in leaves)
        self._steps: list[tuple[str, Any]] = []
        run: list[_Leaf] = []
        for leaf in leaves:
            if leaf.type == "string" or leaf.is_sequence:
                if run:
                    self._steps.append(("group", _Group(run)))
                    run = []
                self._steps.append(("string", leaf.path) if leaf.type == "string" else ("sequence", leaf))
            else:
                run.append(leaf)
        if run:
            self._steps.append(("group", _Group(run)))

    def __call__(self, values: Mapping[str, Any]) -> bytes:
        parts = [_HEADER]
        pos = 0  # offset from the end of the encapsulation header
        for kind, step in self._steps:
            if kind == "group":
                packer = step.structs[pos % _ALIGN_PHASES]
                parts.append(packer.pack(*step.values(values)))
                pos += packer.size
            elif kind == "string":
                pos = _append_string(parts, pos, values[step])
            else:
                pos = _append_sequence(parts, pos, step, values[step.path])
        return b"".join(parts)


def _append_string(parts: list[bytes], pos: int, text: str) -> int:
    data = string_bytes(text)
    pad = -pos % 4
    parts.append(bytes(pad) + struct.pack("<I", len(data)) + data)
    return pos + pad + 4 + len(data)


def _append_sequence(parts: list[bytes], pos: int, leaf: _Leaf, items: Any) -> int:
    items = list(items)
    pad = -pos % 4
    parts.append(bytes(pad) + struct.pack("<I", len(items)))
    pos += pad + 4
    if items:
        code = PRIMITIVES[leaf.type]
        size = np.dtype(code).itemsize
        pad = -pos % size
        parts.append(bytes(pad) + struct.pack(f"<{len(items)}{STRUCT_CODES[code]}", *items))
        pos += pad + size * len(items)
    return pos

