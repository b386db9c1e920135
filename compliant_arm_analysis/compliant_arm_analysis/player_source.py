"""The raw records a `player` publishes: a bag's channels (topic, type, recorded QoS) and its messages
as stored CDR bytes in receive-time order, over a bag-time window (no decoding, no ROS).

A bag is a rosbag2 directory (its MCAP files in split order) or one `.mcap` file, found by
bag_folder.bag_files. The files are read by the suite's own MCAP reader (mcap_file: summary or record
walk, damaged chunks skipped and named, chunks decompressed on worker threads), with each topic's
messages collected as bytes instead of decoded columns: one read path for `identify` and `player`.
"""
from __future__ import annotations

import bisect
import mmap
import queue
import threading
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .bag_errors import BagError, BagWarning
from .bag_folder import bag_files_and_notes
from .mcap_file import McapFileReader
from .mcap_records import Block, ChannelRecord, SchemaRecord
from .playback_schedule import Window
from .ros2_schemas import parse_offered_qos

REORDER_WINDOW_NS = 100_000_000  # messages up to 0.1 s out of file order are played in time order
EVERYTHING = Window(-(1 << 63), None)

Raw = tuple[int, str, bytes]  # (log_time ns, topic, CDR bytes): what the reader hands on, in time order


@dataclass
class Topic:
    """One recorded topic: its name, type ('pkg/msg/Name'), offered QoS maps, message count (0 when the
    file does not index it) and the recorded type hash ('RIHS01_…', or '' when the recorder did not know it)."""

    name: str
    type_name: str
    offered_qos: list[dict[str, Any]] = field(default_factory=list)
    message_count: int = 0
    type_hash: str = ""


class Record(NamedTuple):
    """One message to publish: receive time (ns, the bag's clock), topic, CDR bytes."""

    log_time: int
    topic: str
    data: bytes


class StopReading(Exception):
    """Raised by a `deliver` callback to end a read early (seek, stop, end of the window)."""


def _topic_of(ch: ChannelRecord, type_name: str) -> Topic:
    text = ch.metadata.get("offered_qos_profiles", "")
    try:
        qos = parse_offered_qos(text) if text else []
    except ValueError:
        qos = []
    return Topic(ch.topic, type_name, qos, type_hash=ch.metadata.get("topic_type_hash", ""))


class _RawTopic:
    """The target of one topic's channels in the reader: its messages' bytes (or only counts and times)."""

    def __init__(self, reader: RawFileReader, topic: Topic):
        self.reader, self.topic = reader, topic

    def add_block(self, block: Block, log_t: np.ndarray, pub_t: np.ndarray) -> None:
        r = self.reader
        if r.survey:
            r.note_survey(self.topic, block.m, log_t)
            return
        rows = block.bytes2d()
        inside = log_t >= r.window.start_ns
        if r.window.stop_ns is not None:
            inside &= log_t <= r.window.stop_ns
        if not inside.all():
            rows, log_t = rows[inside], log_t[inside]
        size = block.size
        flat = rows.tobytes()  # one copy of the block; each message is then one bytes slice of it
        name = self.topic.name
        datas = [flat[i:i + size] for i in range(0, len(flat), size)] if size else [b""] * len(log_t)
        r.pending.extend(zip(log_t.tolist(), [name] * len(log_t), datas, strict=True))


class RawFileReader(McapFileReader):
    """McapFileReader whose targets keep raw messages: `survey` (topics, counts, times, no bytes kept)
    or a read of `only` topics inside `window`, handed to `deliver` in time order chunk by chunk."""

    def __init__(self, path: Path, only: set[str] | None = None, window: Window = EVERYTHING,
                 deliver: Callable[[list[Raw]], None] | None = None, survey: bool = False):
        super().__init__(path, None, {}, {}, [])
        self.only, self.window, self.deliver, self.survey = only, window, deliver, survey
        self.raw_topics: dict[str, _RawTopic] = {}
        self.skipped: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.span: tuple[int, int] | None = None
        self.pending: list[Raw] = []  # this chunk's messages
        self.held: list[Raw] = []  # sorted, waiting for the reorder window to pass

    # -- what the suite reader calls
    def _topic_target(self, ch: ChannelRecord, type_name: str, schema: SchemaRecord) -> _RawTopic | None:
        if self.only is not None and ch.topic not in self.only:
            return None
        target = self.raw_topics.get(ch.topic)
        if target is None:
            target = self.raw_topics[ch.topic] = _RawTopic(self, _topic_of(ch, type_name))
        elif target.topic.type_name != type_name:
            raise BagError(f"{self.path}: topic {ch.topic} has two types: {target.topic.type_name} and {type_name}")
        return target

    def _unsupported(self, ch: ChannelRecord, what: str) -> None:
        self.skipped[ch.topic] = f"it uses {what}"
        self.targets[ch.id] = None

    def _run_chunks(self, mm: mmap.mmap, refs: list) -> None:
        """Only the chunks that can hold a message of the window are decompressed."""
        start, stop = self.window.start_ns, self.window.stop_ns
        refs = [r for r in refs if not (r.start_time or r.end_time)
                or (r.end_time >= start and (stop is None or r.start_time <= stop))]
        super()._run_chunks(mm, refs)

    def _process_chunk(self, ref, job) -> None:
        super()._process_chunk(ref, job)
        self._hand_on()

    def _loose_message(self, mm: mmap.mmap, pos: int, ln: int) -> None:
        super()._loose_message(mm, pos, ln)
        self._hand_on()

    # -- survey
    def note_survey(self, topic: Topic, n: int, log_t: np.ndarray) -> None:
        self.counts[topic.name] = self.counts.get(topic.name, 0) + n
        lo, hi = int(log_t.min()), int(log_t.max())
        self.span = (lo, hi) if self.span is None else (min(lo, self.span[0]), max(hi, self.span[1]))

    def survey_file(self) -> None:
        """Channels, message counts and time span: from the summary when it is usable (chunk and message
        indexes), else by reading every record (a file cut off mid-write)."""
        with self.mapped() as (mm, size):
            refs = self._read_summary(mm, size)
        if refs is None:
            self.read()
            return
        for ref in refs:
            if ref.start_time or ref.end_time:
                lo, hi = ref.start_time, ref.end_time
                self.span = (lo, hi) if self.span is None else (min(lo, self.span[0]), max(hi, self.span[1]))
            for cid, entries in (ref.indexes or {}).items():
                target = self.targets.get(cid)
                if target is not None:
                    self.counts[target.topic.name] = self.counts.get(target.topic.name, 0) + len(entries)

    # -- time order
    def _hand_on(self, final: bool = False) -> None:
        """Merge this chunk's messages into the held ones and pass on those the reorder window has passed."""
        if self.pending:
            self.pending.sort(key=itemgetter(0))
            self.held.extend(self.pending)
            self.held.sort(key=itemgetter(0))  # two sorted runs: linear
            self.pending = []
        if not self.held:
            return
        cut = len(self.held) if final else bisect.bisect_left(self.held, self.held[-1][0] - REORDER_WINDOW_NS,
                                                              key=itemgetter(0))
        if cut:
            out, self.held = self.held[:cut], self.held[cut:]
            self.deliver(out)


class BagSource:
    """Channels and time span of a bag, and its raw messages in time order."""

    def __init__(self, path: str | Path):
        self.files, self.notes = bag_files_and_notes(path)
        self.topics: dict[str, Topic] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it cannot be played
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        for f in self.files:
            self._survey(f)
        if self.start_ns is None:
            self.start_ns = self.end_ns = 0

    def _survey(self, path: Path) -> None:
        reader = RawFileReader(path, survey=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BagWarning)  # kept in reader.warn, shown by the player
            reader.survey_file()
        self.notes += reader.warn
        for name, target in reader.raw_topics.items():
            topic = self.topics.setdefault(name, target.topic)
            if topic.type_name != target.topic.type_name:
                raise BagError(f"{path}: topic {name} has type {target.topic.type_name}, an earlier file "
                               f"{topic.type_name}")
            topic.message_count += reader.counts.get(name, 0)
        for name, why in reader.skipped.items():
            if name not in self.topics:
                self.skipped[name] = why
        if reader.span is not None:
            lo, hi = reader.span
            self.start_ns = lo if self.start_ns is None else min(self.start_ns, lo)
            self.end_ns = hi if self.end_ns is None else max(self.end_ns, hi)

    @property
    def duration_ns(self) -> int:
        return int(self.end_ns - self.start_ns)

    def read(self, topics: Sequence[str], window: Window, deliver: Callable[[list[Raw]], None]) -> None:
        """Hand the messages of `topics` inside `window` to `deliver` in log_time order, a list at a time
        (a chunk's worth), file after file; `deliver` may raise StopReading to end early.

        Each chunk's messages are sorted and held REORDER_WINDOW_NS behind the newest: recorders write
        in receive order (rosbag2) or nearly (the suite's: batches of 20 ms). A message more than the
        window out of order comes out late rather than not at all."""
        only = set(topics)
        if not only:
            return
        held: list[Raw] = []
        try:
            for path in self.files:
                reader = RawFileReader(path, only, window, deliver)
                reader.held = held
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", BagWarning)  # the survey said it once
                    reader.read()
                held = reader.held
            if held:
                deliver(held)
        except StopReading:
            return

    def records(self, topics: Sequence[str], window: Window) -> Iterator[Record]:
        """The messages of `topics` inside `window` in log_time order (read on a thread of its own)."""
        lists: queue.Queue = queue.Queue(maxsize=4)
        done = object()
        stop = threading.Event()

        def deliver(batch: list[Raw]) -> None:
            while not stop.is_set():
                try:
                    lists.put(batch, timeout=0.1)
                    return
                except queue.Full:
                    continue
            raise StopReading

        def read() -> None:
            try:
                self.read(topics, window, deliver)
            except BaseException as exc:  # noqa: BLE001 - handed to the consumer
                lists.put(exc)
            finally:
                lists.put(done)

        thread = threading.Thread(target=read, name="bag records", daemon=True)
        thread.start()
        try:
            while (batch := lists.get()) is not done:
                if isinstance(batch, BaseException):
                    raise batch
                for t, topic, data in batch:
                    yield Record(t, topic, data)
        finally:
            stop.set()
            while thread.is_alive():
                try:
                    lists.get(timeout=0.1)
                except queue.Empty:
                    pass
