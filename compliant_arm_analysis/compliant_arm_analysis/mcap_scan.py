"""Reading an MCAP file record by record: a file without a usable summary (cut off mid-write, written
without one, or damaged). Past damage the walk resynchronises on the next valid record and names the
byte range it skipped with the time span lost."""
from __future__ import annotations

import mmap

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


class RecordScanning:
    """The record-by-record path of McapFileReader (which holds the state these methods use)."""

    def _linear_scan(self, mm: mmap.mmap, size: int) -> None:
        """Walk the records from the start; past damage, resynchronise on the next valid record."""
        pos = 8
        current: ChunkRef | None = None
        refs: list[ChunkRef] = []
        gaps: list[tuple[int, int, int]] = []  # (first damaged byte, next valid record, chunks before it)
        truncated_at = None
        complete = False
        while pos + 9 <= size:
            record = valid_record(mm, pos, size)
            if record is None:
                resume = resync(mm, pos + 1, size)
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
                    cid, entries = parse_message_index(mm, body)
                    current.indexes = current.indexes or {}
                    current.indexes[cid] = entries
                pos = body + ln
                continue
            if current is not None:
                refs.append(current)
                current = None
            if op == OP_CHUNK:
                current = parse_chunk_header(mm, pos, ln)
            elif op == OP_SCHEMA:
                self._add_schema(parse_schema_record(mm, body))
            elif op == OP_CHANNEL:
                self._add_channel(parse_channel_record(mm, body))
            elif op == OP_MESSAGE:
                self._loose_message(mm, pos, ln)
            elif op in END_OF_DATA:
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

    def _warn_gaps(self, gaps: list[tuple[int, int, int]], refs: list[ChunkRef], end: int) -> None:
        for start, resume, before in gaps:
            t0 = self._relative_time(refs[before - 1].end_time) if before else 0.0
            t1 = self._relative_time(refs[before].start_time) if before < len(refs) else None
            span = f"t = {t0:.3f} … {t1:.3f} s" if t1 is not None else f"what follows t = {t0:.3f} s"
            self._warn(f"{self.path}: bytes {start} … {resume} are damaged (no valid record); skipped, "
                       f"losing {span}")
