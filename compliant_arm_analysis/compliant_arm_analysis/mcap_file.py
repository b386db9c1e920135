"""One MCAP file's messages into the topic accumulators: the channel registry (schemas and channels,
including those salvaged from a damaged summary), chunk decoding, and the choice between the summary
path (mcap_summary) and the record walk (mcap_scan)."""
from __future__ import annotations

import mmap
import struct
import warnings
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import Future
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from compliant_arm_control.cdr import CdrError, normalize_type_name, parse_schema

from .bag_columns import TopicAccumulator, add_channel_messages, prepare_channel_messages
from .bag_errors import BagError, BagWarning
from .bag_topics import topic_matches
from .chunk_decompression import decompressed_in_order
from .mcap_records import (
    MAGIC,
    MESSAGE_HEADER_SIZE,
    OP_CHANNEL,
    OP_MESSAGE,
    OP_SCHEMA,
    Block,
    ChannelRecord,
    ChunkRef,
    SchemaRecord,
    message_headers,
    parse_channel_record,
    parse_schema_record,
)
from .mcap_scan import RecordScanning
from .mcap_summary import SummaryReading


class McapFileReader(SummaryReading, RecordScanning):
    """Reads one MCAP file's messages into the topic accumulators."""

    def __init__(self, path: Path, wanted: Sequence[str] | None, expected: Mapping[str, str],
                 accumulators: dict[str, TopicAccumulator], messages: list[str]):
        self.path = path
        self.wanted = wanted
        self.expected = expected
        self.acc = accumulators
        self.warn = messages
        self.seen_topics: set[str] = set()
        self.schemas: dict[int, SchemaRecord] = {}
        self.channels: dict[int, ChannelRecord] = {}
        self.targets: dict[int, TopicAccumulator | None] = {}
        self.first_time: int | None = None
        self.last_time: int | None = None
        self.chunks_read = 0
        self.from_summary = False
        self.lost: list[tuple[ChunkRef, str]] = []  # chunks the summary lists that cannot be read
        self.orphans: dict[int, int] = {}  # channel id -> messages seen without a channel record
        self.undefined: dict[int, ChannelRecord] = {}  # channels seen before (or without) their schema
        self.salvaged_schemas: set[int] = set()  # read from a damaged summary: replaced by any other copy
        self.salvaged_channels: set[int] = set()

    @contextmanager
    def mapped(self) -> Iterator[tuple[mmap.mmap, int]]:
        """(the file mapped read-only, its size), once its leading magic bytes are checked."""
        with open(self.path, "rb") as fh:
            size = fh.seek(0, 2)
            if size == 0:
                raise BagError(f"{self.path}: file is empty, not an MCAP bag")
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                self._check_magic(mm, size)
                yield mm, size

    def read(self) -> None:
        with self.mapped() as (mm, size):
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

    def _run_chunks(self, mm: mmap.mmap, refs: list[ChunkRef]) -> None:
        """Decode the chunks in file order while the next ones are decompressed on worker threads."""
        starts = [r.start_time for r in refs if r.start_time or r.end_time]
        if starts:
            self._note_time(min(starts), min(starts))

        def needed(ref: ChunkRef) -> bool:  # a chunk indexed as holding nothing wanted is not decompressed
            return not (self.from_summary and ref.indexes is not None
                        and not any(self._wanted_channel(c) for c in ref.indexes))

        announced = self._announce_rows(refs)

        def prepare(ref: ChunkRef, raw: bytes) -> dict[int, tuple] | None:
            return self._prepare_chunk(ref, raw, announced.get(ref.offset, set()))

        for ref, job in decompressed_in_order(self.path, mm, refs, needed, prepare if self.from_summary else None):
            self._process_chunk(ref, job)

    def _announce_rows(self, refs: list[ChunkRef]) -> dict[int, set[int]]:
        """Tell each target how many messages the chunks' message indexes list for it, so its columns are
        made at their final length (a chunk without an index is not counted: its columns grow). Returns
        each chunk's (by offset) wanted channels that its index lists messages of."""
        next_row: dict[int, int] = {}  # id(target) -> the next row
        announced: dict[int, set[int]] = {}
        targets: dict[int, object] = {}
        for ref in refs:
            for cid, entries in (ref.indexes or {}).items():
                if not (self._wanted_channel(cid) and len(entries)):
                    continue
                target = self.targets[cid]
                key = id(target)
                targets[key] = target
                at = next_row.get(key, getattr(target, "n", 0))
                announced.setdefault(ref.offset, set()).add(cid)
                next_row[key] = at + len(entries)
        for key, target in targets.items():
            expect = getattr(target, "expect", None)
            if expect is not None:
                expect(next_row[key] - getattr(target, "n", 0))
        return announced

    def _prepare_chunk(self, ref: ChunkRef, raw: bytes, announced: set[int]) -> dict[int, tuple] | None:
        """On a worker thread (summary path: the channels are all known, nothing here changes the reader):
        the chunk's indexed message headers, and its messages decoded into arrays of their own where that
        is the plain case; channel -> (offsets, headers, FastBlock or None). None: the chunk's records
        must be walked (the reading thread does it)."""
        buf = np.frombuffer(raw, np.uint8)
        headers = self._indexed_headers(raw, buf, ref)
        if headers is None:
            return None
        out = {}
        for cid, (offs, h) in headers.items():
            acc = self.targets.get(cid)
            fast = None
            if cid in announced and isinstance(acc, TopicAccumulator):
                fast = prepare_channel_messages(acc, buf, offs, h)
            out[cid] = (offs, h, fast)
        return out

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

    def _add_schema(self, schema: SchemaRecord) -> None:
        """A schema from the data section; it replaces one salvaged from a damaged summary."""
        old = self.schemas.get(schema.id)
        if old is not None and schema.id not in self.salvaged_schemas:
            return
        self.schemas[schema.id] = schema
        self.salvaged_schemas.discard(schema.id)
        if old is not None and old != schema:
            for cid in [c for c in self.salvaged_channels if self.channels[c].schema_id == schema.id]:
                self._forget_channel(cid)

    def _add_channel(self, ch: ChannelRecord) -> None:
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
        if self.wanted is not None and not any(topic_matches(w, ch.topic) for w in self.wanted):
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
            if topic_matches(want, ch.topic) and normalize_type_name(exp) != type_name:
                raise BagError(f"{self.path}: topic {ch.topic} has type {type_name}, expected {normalize_type_name(exp)}")
        self.targets[ch.id] = self._topic_target(ch, type_name, schema)

    def _topic_target(self, ch: ChannelRecord, type_name: str, schema: SchemaRecord) -> TopicAccumulator | None:
        """What receives the channel's messages (add_block): its topic's accumulator, made on first sight.
        A subclass may collect something else (player_source keeps the raw bytes)."""
        acc = self.acc.get(ch.topic)
        if acc is None:
            try:
                defs = parse_schema(type_name, schema.data.decode("utf-8", errors="replace"))
            except CdrError as exc:
                raise BagError(f"{self.path}: topic {ch.topic}: {exc}") from None
            acc = self.acc[ch.topic] = TopicAccumulator(ch.topic, type_name, defs)
        elif acc.type_name != type_name:
            raise BagError(f"{self.path}: topic {ch.topic} has two types: {acc.type_name} and {type_name}")
        return acc

    def _unsupported(self, ch: ChannelRecord, what: str) -> None:
        if self.wanted is not None:
            raise BagError(f"{self.path}: topic {ch.topic} uses {what}")
        self._warn(f"{self.path}: topic {ch.topic} skipped: it uses {what}")
        self.targets[ch.id] = None

    def _wanted_channel(self, cid: int) -> bool:
        return self.targets.get(cid) is not None

    def _warn(self, message: str) -> None:
        self.warn.append(message)
        warnings.warn(BagWarning(message), stacklevel=4)

    def _loose_message(self, mm: mmap.mmap, pos: int, ln: int) -> None:
        cid, _seq, lt, pt = struct.unpack_from("<HIQQ", mm, pos + 9)
        acc = self.targets.get(cid)
        self._note_time(lt, lt)
        if acc is None:
            return
        data = np.frombuffer(mm, np.uint8, ln - 22, pos + MESSAGE_HEADER_SIZE).copy()
        acc.add_block(Block(data, 0, data.size, 1, data.size), np.array([lt], np.int64), np.array([pt], np.int64))

    def _note_time(self, lo: int, hi: int) -> None:
        self.first_time = lo if self.first_time is None else min(self.first_time, lo)
        self.last_time = hi if self.last_time is None else max(self.last_time, hi)

    def _process_chunk(self, ref: ChunkRef, job: Future | None) -> None:
        if job is None:  # nothing wanted in this chunk
            self._note_time(ref.start_time, ref.end_time)
            self.chunks_read += 1
            return
        raw, problem, prepared = job.result()
        if raw is None:
            self._warn(f"{self.path}: chunk at byte {ref.offset} is corrupt ({problem}); skipped, losing "
                       f"t = {self._relative_time(ref.start_time):.3f} … {self._relative_time(ref.end_time):.3f} s")
            return
        self.chunks_read += 1
        buf = np.frombuffer(raw, np.uint8)
        if prepared is not None:
            self._note_time(ref.start_time, ref.end_time)
            self._add_prepared(buf, prepared)
            return
        headers = self._indexed_headers(raw, buf, ref)
        if headers is None:  # no usable message index: walk the records
            offsets = self._scan_records(raw, 0, len(raw), collect=True)
            for cid, o in offsets.items():
                if cid not in self.channels:
                    self.orphans[cid] = self.orphans.get(cid, 0) + len(o)
            headers = {cid: (o, message_headers(buf, o)) for cid, o in offsets.items() if self._wanted_channel(cid)}
        self._note_time(ref.start_time, ref.end_time)
        self._add_prepared(buf, {cid: (offs, h, None) for cid, (offs, h) in headers.items()})

    def _add_prepared(self, buf: np.ndarray, prepared: dict[int, tuple]) -> None:
        """Each channel's messages of a chunk to its target, in the chunk index's channel order."""
        for cid, (offs, h, fast) in prepared.items():
            acc = self.targets.get(cid)
            if acc is not None:
                add_channel_messages(acc, buf, offs, h, fast)
            elif cid not in self.channels:
                self.orphans[cid] = self.orphans.get(cid, 0) + len(offs)

    def _indexed_headers(self, raw: bytes, buf: np.ndarray, ref: ChunkRef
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
            h = message_headers(buf, offs)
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
                self._add_schema(parse_schema_record(raw, body))
            elif op == OP_CHANNEL:
                self._add_channel(parse_channel_record(raw, body))
            pos = body + ln
        return {cid: np.array(v, np.int64) for cid, v in found.items()}
