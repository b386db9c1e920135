"""Reading an MCAP file through its summary: the chunk index says where every chunk is, so a damaged chunk
costs only itself. The summary is trusted only when its CRC matches; each chunk it lists is checked
against the file before it is read (its CRC is checked when it is decompressed)."""
from __future__ import annotations

import mmap
import struct
import zlib

import numpy as np

from compliant_arm_control.cdr import CdrError, normalize_type_name, parse_schema

from .bag_errors import BagError
from .mcap_records import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_SCHEMA,
    ChunkRef,
    checked_message_index,
    parse_channel_record,
    parse_chunk_header,
    parse_chunk_index,
    parse_schema_record,
    record_span,
)


class SummaryReading:
    """The summary path of McapFileReader (which holds the state these methods use)."""

    def _read_summary(self, mm: mmap.mmap, size: int) -> list[ChunkRef] | None:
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
        while (span := record_span(mm, pos, foot)) is not None and span[0] in (OP_SCHEMA, OP_CHANNEL):
            op, ln = span
            pos += 9 + ln
            try:
                if op == OP_SCHEMA:
                    schema = parse_schema_record(mm, pos - ln)
                    parse_schema(normalize_type_name(schema.name), schema.data.decode("utf-8"))
                    if schema.id not in self.schemas:
                        self.schemas[schema.id] = schema
                        self.salvaged_schemas.add(schema.id)
                    continue
                channel = parse_channel_record(mm, pos - ln)
                if channel.schema_id in self.schemas and channel.id not in self.channels:
                    self._add_channel(channel)
                    self.salvaged_channels.add(channel.id)
            except (struct.error, IndexError, UnicodeError, CdrError):
                continue
            except BagError:  # a damaged definition that asks for what cannot be read: forget it
                self._forget_channel(channel.id)

    def _summary_records(self, mm: mmap.mmap, start: int, foot: int) -> list[ChunkRef]:
        refs: list[ChunkRef] = []
        pos = start
        while pos < foot:
            op = mm[pos]
            (ln,) = struct.unpack_from("<Q", mm, pos + 1)
            body = pos + 9
            if body + ln > foot:
                raise ValueError(f"record at byte {pos} runs past the footer")
            if op == OP_SCHEMA:
                s = parse_schema_record(mm, body)
                self.schemas[s.id] = s
            elif op == OP_CHANNEL:
                self._add_channel(parse_channel_record(mm, body))
            elif op == OP_CHUNK_INDEX:
                refs.append(parse_chunk_index(mm, body))
            pos = body + ln
        return refs

    def _check_indexed_chunk(self, mm: mmap.mmap, ref: ChunkRef, data_end: int) -> str:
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
                own = parse_chunk_header(mm, ref.offset, struct.unpack_from("<Q", mm, ref.offset + 1)[0])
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
            entries = checked_message_index(mm, off, cid, data_end)
            if entries is None:
                return ""  # damaged: walk the chunk's records instead
            indexes[cid] = entries
        ref.indexes = indexes
        return ""

    def _warn_lost_chunk(self, ref: ChunkRef, problem: str) -> None:
        self._warn(f"{self.path}: chunk at byte {ref.offset} is corrupt ({problem}); skipped, losing "
                   f"t = {self._relative_time(ref.start_time):.3f} … {self._relative_time(ref.end_time):.3f} s")
