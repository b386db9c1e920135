"""Reading an MCAP file record by record: a file without a usable summary (cut off mid-write, written
without one, or damaged). Past damage the walk resynchronises on the next valid record and names the
byte range it skipped with the time span lost."""
from __future__ import annotations

import mmap
from dataclasses import dataclass, field

from .mcap_records import (
    END_OF_DATA,
    OP_CHANNEL,
    OP_CHUNK,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
    ChunkRef,
    parse_channel_record,
    parse_chunk_header,
    parse_message_index,
    parse_schema_record,
    resync,
    valid_record,
)


@dataclass
class _Walk:
    """What a record walk found: the chunks (with their message indexes), the damaged byte ranges, and
    where the file ends (cut off at `truncated_at`, or `complete` at its data end / summary)."""

    refs: list[ChunkRef] = field(default_factory=list)
    current: ChunkRef | None = None  # the chunk whose message indexes follow it
    gaps: list[tuple[int, int, int]] = field(default_factory=list)  # (first damaged byte, next valid
    # record, chunks before it)
    truncated_at: int | None = None
    complete: bool = False

    def close_chunk(self, walk_records: bool = False) -> None:
        """The current chunk is done; `walk_records`: its message index may be incomplete (damage)."""
        if self.current is not None:
            if walk_records:
                self.current.indexes = None
            self.refs.append(self.current)
            self.current = None


class RecordScanning:
    """The record-by-record path of McapFileReader (which holds the state these methods use)."""

    def _linear_scan(self, mm: mmap.mmap, size: int) -> None:
        """Walk the records from the start; past damage, resynchronise on the next valid record."""
        walk = self._walk_records(mm, size)
        self._run_chunks(mm, walk.refs)
        self._warn_gaps(walk.gaps, walk.refs, size if walk.truncated_at is None else walk.truncated_at)
        if not walk.complete:
            self._warn_truncated(walk.truncated_at)

    def _walk_records(self, mm: mmap.mmap, size: int) -> _Walk:
        """The chunks and damage of the data section; schemas, channels and loose messages registered."""
        walk, pos = _Walk(), 8
        while pos + 9 <= size:
            record = valid_record(mm, pos, size)
            if record is None:
                resume = resync(mm, pos + 1, size)
                if resume is None:
                    walk.truncated_at = pos
                    break
                walk.close_chunk(walk_records=True)
                walk.gaps.append((pos, resume, len(walk.refs)))
                pos = resume
                continue
            op, ln = record
            if op in END_OF_DATA:
                walk.close_chunk()
                walk.complete = True
                break
            self._walk_record(mm, walk, op, pos, ln)
            pos += 9 + ln
        else:
            walk.truncated_at = pos if pos < size else None
        walk.close_chunk()
        return walk

    def _walk_record(self, mm: mmap.mmap, walk: _Walk, op: int, pos: int, ln: int) -> None:
        """One valid record of the data section (not its end)."""
        body = pos + 9
        if op == OP_MESSAGE_INDEX:
            if walk.current is not None:
                cid, entries = parse_message_index(mm, body)
                walk.current.indexes = walk.current.indexes or {}
                walk.current.indexes[cid] = entries
            return
        walk.close_chunk()
        if op == OP_CHUNK:
            walk.current = parse_chunk_header(mm, pos, ln)
        elif op == OP_SCHEMA:
            self._add_schema(parse_schema_record(mm, body))
        elif op == OP_CHANNEL:
            self._add_channel(parse_channel_record(mm, body))
        elif op == OP_MESSAGE:
            self._loose_message(mm, pos, ln)

    def _warn_truncated(self, truncated_at: int | None) -> None:
        t = self._relative_time(self.last_time)
        where = f"at byte {truncated_at}" if truncated_at is not None else "at its end"
        if self.first_time is None:
            self._warn(f"{self.path}: file is truncated {where} (no summary or footer): it holds no "
                       f"complete chunk or message")
        else:
            self._warn(f"{self.path}: file is truncated {where} (no summary or footer): read "
                       f"{self.chunks_read} complete chunks; data truncated after t = {t:.3f} s "
                       f"(after the first message), the rest is lost")

    def _warn_gaps(self, gaps: list[tuple[int, int, int]], refs: list[ChunkRef], end: int) -> None:
        for start, resume, before in gaps:
            t0 = self._relative_time(refs[before - 1].end_time) if before else 0.0
            t1 = self._relative_time(refs[before].start_time) if before < len(refs) else None
            span = f"t = {t0:.3f} … {t1:.3f} s" if t1 is not None else f"what follows t = {t0:.3f} s"
            self._warn(f"{self.path}: bytes {start} … {resume} are damaged (no valid record); skipped, "
                       f"losing {span}")
