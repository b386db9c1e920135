"""Column assembly: one topic's messages, decoded by layout blocks (numpy, straight from the chunk) or one
by one, gathered into one array per leaf field in row order."""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from compliant_arm_control.cdr import (
    CdrError,
    Layout,
    MsgDef,
    decode_message,
    default_message,
    message_layout,
)

from .bag_conveniences import JOINT_ARRAYS, JOINT_STATE, add_conveniences
from .bag_data import TopicData
from .bag_errors import BagError
from .mcap_records import MESSAGE_HEADER_SIZE, Block, byte_rows

MAX_LAYOUTS_PER_SIZE = 64  # beyond this many distinct layouts of one size, decode one by one


@dataclass
class Piece:
    rows: np.ndarray
    kind: str  # 'a': ndarray rows; 'c': one constant for all rows; 'o': list of values; 'j': joint columns
    value: Any
    cols: np.ndarray | None = None


@dataclass
class FastBlock:
    """A block a worker thread decoded into arrays of its own (TopicAccumulator.fast_extract), waiting to
    be copied into the columns (commit_fast, in file order on the reading thread). The worker never
    writes a column: which rows a chunk's messages get is known only once every chunk before it is read
    (a lost chunk, or one its index did not count, moves them)."""

    layout: Layout
    values: list[tuple[Column, np.ndarray]]  # (column, the block's values for it, contiguous)
    joint_names: tuple[str, ...]


class Column:
    """A growable (rows, *shape) array that decoded blocks are copied into once. Made at the size the
    file's index announces (`capacity`), it never grows: growing copies the column and touches fresh
    pages, whose zeroing by the kernel was a third of the read's CPU time for an hour-long bag."""

    __slots__ = ("data", "rows", "covered")

    def __init__(self, dtype: np.dtype, shape: tuple[int, ...], capacity: int = 1024):
        self.data = np.empty((max(capacity, 1024), *shape), dtype)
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


class TopicAccumulator:
    """Collects one topic's messages (decoded by layout blocks or one by one) and assembles arrays."""

    def __init__(self, topic: str, type_name: str, defs: dict[str, MsgDef]):
        self.topic = topic
        self.type_name = type_name
        self.defs = defs
        self.n = 0
        self.capacity = 0  # rows announced by the files' indexes (expect): the columns' first size
        self.columns: dict[str, Column] = {}
        self.pieces: dict[str, list[Piece]] = {}
        self.layouts: dict[int, list[Layout]] = {}
        self.flat = True  # False once a layout walk shows arrays of messages
        self.joint_names: list[str] = []

    # -- input

    def expect(self, rows: int) -> None:
        """`rows` more messages are coming (a file's message index counts them): columns are made that long."""
        self.capacity = max(self.capacity, self.n) + rows

    def add_block(self, block: Block, log_t: np.ndarray, pub_t: np.ndarray) -> None:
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

    def fast_extract(self, block: Block, log_t: np.ndarray, pub_t: np.ndarray) -> FastBlock | None:
        """On a worker thread: decode a block into contiguous arrays when add_block would take the plain
        path (the size's first layout matches every message, every field has its column); None otherwise
        (add_block then decodes the block on the reading thread). Reads the accumulator, writes nothing."""
        candidates = self.layouts.get(block.size)
        if not candidates:
            return None
        layout = candidates[0]
        if not (block.bytes2d()[:, layout.structure_index] == layout.structure_bytes).all():
            return None
        pairs = self._fast_values(layout, block, log_t, pub_t)
        if pairs is None:
            return None
        return FastBlock(layout, [(col, np.ascontiguousarray(values)) for col, values in pairs],
                         tuple(self.joint_names))

    def _fast_values(self, layout: Layout, block: Block, log_t: np.ndarray, pub_t: np.ndarray
                     ) -> list[tuple[Column, np.ndarray]] | None:
        """(column, values) of every field of the block as add_block would put them, or None if one would
        not go straight into an existing column (a piece, a new column)."""
        names = layout.constants.get("name") if self.type_name == JOINT_STATE else None
        pairs = [("#log", log_t), ("#pub", pub_t)]
        for leaf in layout.numeric:
            values = block.leaf(leaf.offset, leaf.dtype, leaf.count)
            if names is not None and leaf.path in JOINT_ARRAYS:
                if not len(names) or values.shape[1] != len(names):
                    continue  # an empty (or malformed) array: nothing stored, NaN in the result
                if list(names) != self.joint_names:
                    return None
                pairs.append(("#joint." + leaf.path, values))
            else:
                pairs.append((leaf.path, values))
        out = []
        for path, values in pairs:
            col = self.columns.get(path)
            if col is None or not col.fits(values):
                return None
            out.append((col, values))
        return out

    def commit_fast(self, fast: FastBlock, m: int) -> bool:
        """Copy a block fast_extract decoded into the next rows, if the joint names are still the ones it
        was decoded against; False: decode it with add_block instead."""
        if fast.joint_names != tuple(self.joint_names):
            return False
        rows = np.arange(self.n, self.n + m)
        index = slice(self.n, self.n + m)
        self.n += m
        for col, values in fast.values:
            col.put(index, values)
        for path, value in fast.layout.constants.items():
            self.pieces.setdefault(path, []).append(Piece(rows, "c", value))
        return True

    def add_empty_layout(self) -> None:
        """Register the fields of an empty topic (zero rows) from a default message."""
        layout = message_layout(self.defs, self.type_name, default_message(self.defs, self.type_name))
        if layout is not None:
            buf = np.zeros(layout.size, np.uint8)
            self._extract(layout, Block(buf, 0, layout.size, 0, layout.size), None, np.zeros(0, np.intp))

    def _put(self, path: str, rows: np.ndarray, index: slice | np.ndarray, values: np.ndarray) -> None:
        col = self.columns.get(path)
        if col is None:
            col = self.columns[path] = Column(values.dtype.newbyteorder("="), values.shape[1:], self.capacity)
        if not len(values):
            return
        if col.fits(values):
            col.put(index, values)
        else:  # another shape (a sequence of another length): kept aside, joined at the end
            self.pieces.setdefault(path, []).append(Piece(rows, "a", np.array(values)))

    def _extract(self, layout: Layout, block: Block, sel: np.ndarray | None, rows: np.ndarray) -> None:
        """Copy the numeric fields of the selected messages (None: all) of `block`, laid out as `layout`."""
        names = layout.constants.get("name") if self.type_name == JOINT_STATE else None
        index = row_index(rows)
        for leaf in layout.numeric:
            values = block.leaf(leaf.offset, leaf.dtype, leaf.count)
            if sel is not None:
                values = values[sel]
            if names is not None and leaf.path in JOINT_ARRAYS:
                self._put_joint(leaf.path, rows, index, values, names)  # assembled in names order
            else:
                self._put(leaf.path, rows, index, values)
        for path, value in layout.constants.items():
            self.pieces.setdefault(path, []).append(Piece(rows, "c", value))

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
                col = self.columns["#joint." + path] = Column(np.dtype(np.float64), (len(names),), self.capacity)
            if col.data.shape[1] == len(names):
                col.put(index, values)
                return
        cols = np.array([self.joint_names.index(n) for n in names], dtype=np.intp)
        self.pieces.setdefault("#joint." + path, []).append(Piece(rows, "j", np.array(values, float), cols))

    def _add_decoded(self, row: int, data: bytes) -> None:
        try:
            msg = decode_message(self.defs, self.type_name, data)
        except CdrError as exc:
            raise BagError(f"topic {self.topic} ({self.type_name}), message {row}: {exc}") from None
        rows = np.array([row])
        for path, value in _flatten(msg, ""):
            self.pieces.setdefault(path, []).append(Piece(rows, "o", [value]))
        if self.type_name == JOINT_STATE:
            names = tuple(msg["name"])
            for p in JOINT_ARRAYS:
                self._put_joint(p, rows, rows, np.asarray(msg[p], float).reshape(1, -1), names)

    # -- output

    def _field(self, path: str, n: int) -> Any:
        col = self.columns.get(path)
        pieces = self.pieces.get(path, [])
        if col is not None and not pieces and col.covered == n:
            return col.result(n)
        if col is not None and col.covered:
            rows = col.row_numbers()
            pieces = [Piece(rows, "a", col.data[rows]), *pieces]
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
        add_conveniences(self.defs, self.type_name, n, fields, self.joint_names, self._joint_array)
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


def _flatten(msg: dict[str, Any], prefix: str) -> Iterable[tuple[str, Any]]:
    for k, v in msg.items():
        if isinstance(v, dict):
            yield from _flatten(v, prefix + k + ".")
        else:
            yield prefix + k, tuple(v) if isinstance(v, list) and all(isinstance(s, str) for s in v) else v


def _as_array(values: list[Any]) -> np.ndarray | None:
    """A numeric array from per-message values, or None when they are not uniform numbers."""
    if all(isinstance(v, (bool, int, float, np.generic)) for v in values):
        return np.array(values)
    if all(isinstance(v, np.ndarray) and v.dtype != object for v in values):
        if len({v.shape for v in values}) == 1:
            return np.stack(values)
    return None


def row_index(rows: np.ndarray) -> slice | np.ndarray:
    """A slice when `rows` is a contiguous ascending run (assignment is then a plain copy)."""
    if rows.size and int(rows[-1]) - int(rows[0]) + 1 == rows.size and (rows.size < 3 or rows[1] == rows[0] + 1):
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _assemble(n: int, pieces: list[Piece]) -> Any:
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
                out[row_index(rows)] = a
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
            out[row_index(p.rows)] = holder
        elif p.kind == "o":
            for r, v in zip(p.rows, p.value, strict=True):
                out[r] = v
        else:
            for r, v in zip(p.rows, p.value, strict=True):
                out[r] = v
    return out


def _message_lengths(topic: str, buf: np.ndarray, offs: np.ndarray, h: np.ndarray) -> np.ndarray:
    lengths = h["len"].astype(np.int64) - 22
    if (lengths < 0).any() or (offs + MESSAGE_HEADER_SIZE + lengths > buf.size).any():
        raise BagError(f"topic {topic}: a message record length is inconsistent with its chunk")
    return lengths


def prepare_channel_messages(acc: TopicAccumulator, buf: np.ndarray, offs: np.ndarray, h: np.ndarray
                             ) -> FastBlock | None:
    """On a worker thread: one chunk's messages of one channel decoded, when they are one block on
    add_block's plain path (else None, and add_channel_messages decodes them)."""
    try:
        lengths = _message_lengths(acc.topic, buf, offs, h)
    except BagError:
        return None  # named by add_channel_messages on the reading thread
    first = int(lengths[0])
    if not (lengths == first).all():
        return None
    return acc.fast_extract(byte_rows(buf, offs + MESSAGE_HEADER_SIZE, first), h["log"], h["pub"])


def add_channel_messages(acc: TopicAccumulator, buf: np.ndarray, offs: np.ndarray, h: np.ndarray,
                         fast: FastBlock | None = None) -> None:
    """Hand one chunk's messages of one channel to its accumulator, grouped by byte length (`fast`: what
    prepare_channel_messages already decoded, copied in if still valid)."""
    if fast is not None and acc.commit_fast(fast, len(offs)):
        return
    lengths = _message_lengths(acc.topic, buf, offs, h)
    log_t, pub_t = h["log"], h["pub"]
    first = int(lengths[0])
    if (lengths == first).all():
        acc.add_block(byte_rows(buf, offs + MESSAGE_HEADER_SIZE, first), log_t, pub_t)
        return
    sizes, inverse = np.unique(lengths, return_inverse=True)
    for i, size in enumerate(sizes):
        sel = np.flatnonzero(inverse == i)
        acc.add_block(byte_rows(buf, offs[sel] + MESSAGE_HEADER_SIZE, int(size)), log_t[sel], pub_t[sel])
