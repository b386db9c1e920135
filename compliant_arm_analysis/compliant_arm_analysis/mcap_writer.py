"""A chunked MCAP writer for a stream of serialized messages: the bytes mcap.writer.Writer writes, at a
fraction of its cost per message.

mcap.writer.Writer builds a Message dataclass per message, writes its fields one `struct.pack` call and
one BytesIO write each, seeks back to patch the record length, and writes each message index entry the
same way; at 4 000 messages/s that is most of the recorder's own CPU. Here a message is one
`struct.pack` of its 31-byte record header appended with the data to the open chunk's list of parts
(joined once per chunk), and its index entry two ints appended to its channel's list (packed once per
chunk). The rare records (header, schemas, channels, chunk indexes, statistics, metadata, summary,
footer) are mcap.records' own, in the order mcap.writer.Writer(chunk_size=huge, index_types=ALL,
enable_crcs=True) writes them, so the file is byte for byte what that writer writes for the same calls
(test_mcap_writer.py). Schemas and channels registered go into the next chunk, as there.
"""
from __future__ import annotations

import struct
import sys
import zlib
from array import array
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

MESSAGE_RECORD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log_time, publish_time
MESSAGE_HEADER_SIZE = MESSAGE_RECORD.size  # 31
_INDEX_RECORD = struct.Struct("<BQHI")  # opcode, length, channel, entries' byte length
_CHUNK_HEAD = struct.Struct("<BQQQQI")  # opcode, length, start, end, uncompressed size, crc
_LITTLE_ENDIAN = sys.byteorder == "little"
COMPRESSIONS = ("zstd", "lz4", "")


def _compressor(compression: str):
    """bytes -> compressed bytes, as mcap.writer.Writer compresses a chunk."""
    if compression == "zstd":
        import zstandard

        return zstandard.compress
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if compression == "":
        return None
    raise ValueError(f"compression {compression!r} is not one of zstd, lz4 or '' (none)")


def _u64s(values: list[int]) -> bytes:
    """Unsigned 64-bit little-endian integers."""
    packed = array("Q", values)
    if not _LITTLE_ENDIAN:
        packed.byteswap()
    return packed.tobytes()


class ChunkedMcapWriter:
    """MCAP writer over a binary stream: start(), register_schema/register_channel, add_message (the hot
    call), flush() (ends the open chunk, hands it to the OS), add_metadata, finish()."""

    def __init__(self, stream: IO[bytes], compression: str = "zstd") -> None:
        self._stream = stream
        self.compression = compression
        self._compress = _compressor(compression)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._records = RecordBuilder()  # the rare records, written out at once
        self.chunk_count = 0
        self.metadata_count = 0
        # statistics of the file: message_count, channel counts (first message order), time range
        self.message_count = 0
        self._channel_counts: dict[int, int] = {}
        self._start_time = 0
        self._end_time = 0
        self._new_chunk()

    # -- the open chunk

    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []  # the chunk's records, joined when it is written
        self._size = 0  # their bytes: the offset of the next record in the chunk
        self._index: dict[int, list[int]] = {}  # channel -> [log_time, offset, log_time, offset, ...]
        self._messages = 0
        self._chunk_start = 0
        self._chunk_end = 0

    def _chunk_record(self, record: Any) -> None:
        """A schema or channel record into the open chunk."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._parts.append(data)
        self._size += len(data)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """Append one message record to the open chunk (mcap.writer.Writer.add_message's arguments)."""
        header = MESSAGE_RECORD.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time, publish_time)
        entries = self._index.get(channel_id)
        if entries is None:
            entries = self._index[channel_id] = []
            if channel_id not in self._channel_counts:
                self._channel_counts[channel_id] = 0
        entries.append(log_time)
        entries.append(self._size)
        self._parts.append(header)
        self._parts.append(data)
        self._size += MESSAGE_HEADER_SIZE + len(data)
        if self._messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
            if log_time > self._chunk_end:
                self._chunk_end = log_time
        else:
            self._chunk_start = log_time
            self._chunk_end = max(log_time, 0)
        self._messages += 1

    # -- records

    def start(self, profile: str = "", library: str = "") -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._records)
        self._write_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._schemas[schema_id] = schema
        self._chunk_record(schema)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(id=channel_id, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels[channel_id] = channel
        self._chunk_record(channel)
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record in the data section (outside the open chunk, as mcap.writer.Writer does)."""
        offset = self._stream.tell()
        self.metadata_count += 1
        Metadata(name=name, metadata=data).write(self._records)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._records.count, name=name))
        self._write_records()

    def _write_records(self) -> None:
        self._stream.write(self._records.end())

    def flush(self) -> None:
        """End the open chunk (if it holds a message) and flush the stream to the OS."""
        self._finish_chunk()
        self._stream.flush()

    def _finish_chunk(self) -> None:
        if not self._messages:
            return  # schemas and channels wait for the chunk that has messages, as in mcap.writer
        self._count_chunk()
        data = b"".join(self._parts)
        compressed = self._compress(data) if self._compress is not None else data
        name = self.compression.encode()
        start = self._stream.tell()
        body = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + len(compressed)
        head = _CHUNK_HEAD.pack(Opcode.CHUNK, body, self._chunk_start, self._chunk_end, len(data), zlib.crc32(data))
        self._stream.write(b"".join((head, struct.pack("<I", len(name)), name, struct.pack("<Q", len(compressed)),
                                     compressed)))
        index_start = start + 9 + body
        offsets, records, position = {}, [], index_start
        for channel_id, entries in self._index.items():
            offsets[channel_id] = position
            records.append(_INDEX_RECORD.pack(Opcode.MESSAGE_INDEX, 6 + 8 * len(entries), channel_id, 8 * len(entries)))
            records.append(_u64s(entries))
            position += 15 + 8 * len(entries)
        self._stream.write(b"".join(records))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=start,
            chunk_length=9 + body, message_index_offsets=offsets, message_index_length=position - index_start,
            compression=self.compression, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._new_chunk()

    def _count_chunk(self) -> None:
        """The chunk's messages into the file's statistics."""
        self.chunk_count += 1
        if self.message_count:
            self._start_time = min(self._start_time, self._chunk_start)
            self._end_time = max(self._end_time, self._chunk_end)
        else:
            self._start_time, self._end_time = self._chunk_start, max(self._chunk_end, 0)
        self.message_count += self._messages
        counts = self._channel_counts
        for channel_id, entries in self._index.items():
            counts[channel_id] += len(entries) // 2

    # -- summary

    def finish(self) -> None:
        """The last chunk, the data end, the summary (schemas, channels, statistics, chunk, attachment and
        metadata indexes, summary offsets) and the footer. Does not close the stream."""
        self._finish_chunk()
        DataEnd(0).write(self._records)
        self._write_records()
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        groups = []

        def group(opcode: int, records) -> None:
            begin = builder.count
            for record in records:
                record.write(builder)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + begin,
                                        group_length=builder.count - begin))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self._statistics()])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offsets_start = summary_start + builder.count
        for offset in groups:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start if summary else 0,
                                     offsets_start), crc)
        self._stream.write(summary)
        Footer(summary_start=summary_start if summary else 0, summary_offset_start=offsets_start,
               summary_crc=crc).write(self._records)
        self._write_records()
        self._stream.write(MCAP0_MAGIC)

    def _statistics(self) -> Statistics:
        return Statistics(
            attachment_count=0, channel_count=len(self._channels),
            channel_message_counts={c: n for c, n in self._channel_counts.items() if n},
            chunk_count=self.chunk_count, message_count=self.message_count,
            message_end_time=self._end_time, message_start_time=self._start_time,
            metadata_count=self.metadata_count, schema_count=len(self._schemas))
