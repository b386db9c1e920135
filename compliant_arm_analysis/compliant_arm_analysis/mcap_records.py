"""MCAP records as the suite's bag reader parses them by hand (the MCAP spec, little endian): opcodes,
field reads, schema / channel / chunk / chunk index / message index records, the record-validity tests
that resynchronise a walk after damage, and zero-copy views of message records in a chunk."""
from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from .bag_errors import BagError

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_DATA_END = 0x07, 0x08, 0x0F
MESSAGE_HEADER_SIZE = 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log_time 8 + publish_time 8
K = TypeVar("K")
V = TypeVar("V")


class FieldReader:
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

    def map(self, key: Callable[[], K], value: Callable[[], V]) -> dict[K, V]:
        """An MCAP map: its byte length (u32), then key, value pairs read by `key` and `value`."""
        end = self.u32() + self.p
        out: dict[K, V] = {}
        while self.p < end:
            k = key()
            out[k] = value()
        return out


@dataclass
class SchemaRecord:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class ChannelRecord:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


def parse_schema_record(b: Any, p: int) -> SchemaRecord:
    r = FieldReader(b, p)
    return SchemaRecord(r.u16(), r.string(), r.string(), r.blob())


def parse_channel_record(b: Any, p: int) -> ChannelRecord:
    r = FieldReader(b, p)
    cid, sid, topic, enc = r.u16(), r.u16(), r.string(), r.string()
    return ChannelRecord(cid, sid, topic, enc, r.map(r.string, r.string))


@dataclass
class ChunkRef:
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


def parse_chunk_header(b: Any, offset: int, size: int) -> ChunkRef:
    r = FieldReader(b, offset + 9)
    start, end, usize, crc = r.u64(), r.u64(), r.u64(), r.u32()
    compression = r.string()
    n = r.u64()
    if r.p + n > offset + 9 + size:
        raise BagError(f"chunk at byte {offset}: records run past the end of the chunk record")
    return ChunkRef(offset, start, end, usize, crc, compression, r.p, n, None, 9 + size)


def parse_chunk_index(b: Any, p: int) -> ChunkRef:
    """A summary's chunk index record: where the chunk is and how to read it (its CRC is in the chunk)."""
    r = FieldReader(b, p)
    start, end, offset, length = r.u64(), r.u64(), r.u64(), r.u64()
    offsets = r.map(r.u16, r.u64)  # channel -> message index record
    index_len = r.u64()
    compression = r.string()
    compressed, uncompressed = r.u64(), r.u64()
    data_start = offset + 9 + 28 + 4 + len(compression.encode()) + 8
    return ChunkRef(offset, start, end, uncompressed, 0, compression, data_start, compressed, None, length,
                     offsets if offsets or index_len else None)


def checked_message_index(b: Any, p: int, cid: int, end: int) -> np.ndarray | None:
    """The (log_time, offset) entries of the message index record at `p`, or None if it is not one."""
    if p < 8 or p + 15 > end or b[p] != OP_MESSAGE_INDEX:
        return None
    ln, own, n = struct.unpack_from("<QHI", b, p + 1)
    if own != cid or ln != 6 + n or n % 16 or p + 9 + ln > end:
        return None
    return parse_message_index(b, p + 9)[1]


def parse_message_index(b: Any, p: int) -> tuple[int, np.ndarray]:
    cid = struct.unpack_from("<H", b, p)[0]
    n = struct.unpack_from("<I", b, p + 2)[0]
    entries = np.frombuffer(b, "<u8", n // 8, p + 6).reshape(-1, 2).copy()
    return cid, entries


@dataclass
class Block:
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


KNOWN_COMPRESSION = ("", "zstd", "lz4")
# Records that end the data section: the data end, the footer, or any record of the summary section.
END_OF_DATA = frozenset({OP_DATA_END, OP_FOOTER, OP_CHUNK_INDEX, 0x0A, 0x0B, 0x0D, 0x0E})
RESYNC_WINDOW = 1 << 16


def record_span(b: Any, pos: int, size: int) -> tuple[int, int] | None:
    """(opcode, body length) of a record at `pos` whose opcode is known and whose length fits the file."""
    if pos + 9 > size:
        return None
    op = b[pos]
    if op == 0 or op > 0x0F:
        return None
    (ln,) = struct.unpack_from("<Q", b, pos + 1)
    return (op, ln) if pos + 9 + ln <= size else None


def valid_record(b: Any, pos: int, size: int) -> tuple[int, int] | None:
    """record_span, and for the records whose structure is fixed, a body that agrees with its length."""
    span = record_span(b, pos, size)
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
        if compression.decode("latin-1") not in KNOWN_COMPRESSION or 28 + 4 + clen + 8 + n != ln:
            return None
    elif op == OP_MESSAGE and ln < 22:
        return None
    elif op == OP_MESSAGE_INDEX and (ln < 6 or (ln - 6) % 16 or struct.unpack_from("<I", b, pos + 11)[0] != ln - 6):
        return None
    elif op == OP_DATA_END and ln != 4:
        return None
    return span


def resync(b: Any, start: int, size: int) -> int | None:
    """The first position from `start` where a valid record begins and the file continues with another
    (or ends): where reading resumes after damage. Garbage passes both tests with odds of about 2^-40."""
    ops = np.array(sorted({OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END,
                           0x09, 0x0C}), np.uint8)
    view = np.frombuffer(b, np.uint8)
    for lo in range(start, size - 8, RESYNC_WINDOW):
        hi = min(lo + RESYNC_WINDOW, size - 8)
        for k in np.flatnonzero(np.isin(view[lo:hi], ops)):
            pos = lo + int(k)
            record = valid_record(b, pos, size)
            if record is None:
                continue
            after = pos + 9 + record[1]
            if after == size or record_span(b, after, size) is not None:
                return pos
    return None


HEADER_DTYPE = np.dtype({"names": ["op", "len", "ch", "log", "pub"], "formats": ["u1", "<u8", "<u2", "<i8", "<i8"],
                          "offsets": [0, 1, 9, 15, 23], "itemsize": MESSAGE_HEADER_SIZE})


def byte_window(buf: np.ndarray, width: int) -> np.ndarray:
    """Zero-copy (len - width + 1, width) view: row i is buf[i:i + width]."""
    return np.ndarray((buf.size - width + 1, width), np.uint8, buf, 0, (1, 1))


def byte_rows(buf: np.ndarray, starts: np.ndarray, width: int) -> Block:
    """The `width` bytes at each of `starts`: in place when evenly spaced, else gathered into a copy."""
    k = starts.size
    step = int(starts[1] - starts[0]) if k > 1 else width
    if k == 1 or (step >= width and bool((np.diff(starts) == step).all())):
        return Block(buf, int(starts[0]), step, k, width)
    gathered = byte_window(buf, width)[starts]
    return Block(gathered.reshape(-1), 0, width, k, width)


def message_headers(buf: np.ndarray, offs: np.ndarray) -> np.ndarray:
    """Message record headers (opcode, length, channel, log_time, publish_time) at `offs`."""
    block = byte_rows(buf, offs, MESSAGE_HEADER_SIZE)
    return np.ascontiguousarray(block.bytes2d()).view(HEADER_DTYPE).ravel()
