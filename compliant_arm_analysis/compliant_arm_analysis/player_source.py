"""The raw records a `player` publishes: a bag's channels (topic, type, recorded QoS) and its messages
as stored CDR bytes in receive-time order, over a bag-time window (no decoding, no ROS).

A bag is a rosbag2 directory (its MCAP files in split order) or one `.mcap` file; the files are
found by bag_reader.bag_files. Records are read with the `mcap` library's indexed reader: the suite's
own bag_reader decodes into numpy columns and has no raw-record path.
"""
from __future__ import annotations

import heapq
from collections.abc import Iterator, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader

from .bag_reader import BagError, bag_files
from .playback_schedule import Window
from .ros2_schemas import parse_offered_qos

REORDER_WINDOW_NS = 100_000_000  # messages up to 0.1 s out of file order are played in time order


@dataclass
class Topic:
    """One recorded topic: its name, type ('pkg/msg/Name'), offered QoS maps, message count and the
    recorded type hash ('RIHS01_…', or '' when the recorder did not know it)."""

    name: str
    type_name: str
    offered_qos: list[dict[str, Any]] = field(default_factory=list)
    message_count: int = 0
    type_hash: str = ""


class Record(NamedTuple):
    """One message to publish: receive time (ns, the bag's clock), topic, CDR bytes (a tuple: one is
    made per message)."""

    log_time: int
    topic: str
    data: bytes


class BagSource:
    """Channels and time span of a bag, and iterators over its raw messages."""

    def __init__(self, path: str | Path):
        self.files = bag_files(path)
        self.topics: dict[str, Topic] = {}
        self.skipped: dict[str, str] = {}  # topic -> why it cannot be played
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        for f in self.files:
            self._read_summary(f)
        if self.start_ns is None:
            self.start_ns = self.end_ns = 0

    def _read_summary(self, path: Path) -> None:
        try:
            with open(path, "rb") as stream:
                summary = make_reader(stream).get_summary()
        except (OSError, McapError, ValueError, EOFError) as exc:
            raise BagError(f"{path}: not a readable MCAP file ({exc})") from None
        if summary is None:
            raise BagError(f"{path}: the MCAP file has no summary (cut off while recording?); "
                           "play a complete bag")
        counts = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            if ch.message_encoding != "cdr" or schema is None or schema.encoding != "ros2msg":
                self.skipped[ch.topic] = f"encoding {ch.message_encoding!r} is not ROS 2 CDR"
                continue
            topic = self.topics.get(ch.topic)
            if topic is None:
                qos_text = ch.metadata.get("offered_qos_profiles", "")
                try:
                    qos = parse_offered_qos(qos_text) if qos_text else []
                except ValueError:
                    qos = []
                topic = self.topics[ch.topic] = Topic(ch.topic, schema.name, qos,
                                                      type_hash=ch.metadata.get("topic_type_hash", ""))
            topic.message_count += counts.get(cid, 0)
        if summary.statistics and summary.statistics.message_count:
            s = summary.statistics
            self.start_ns = s.message_start_time if self.start_ns is None else min(self.start_ns, s.message_start_time)
            self.end_ns = s.message_end_time if self.end_ns is None else max(self.end_ns, s.message_end_time)

    @property
    def duration_ns(self) -> int:
        return int(self.end_ns - self.start_ns)

    def records(self, topics: Sequence[str], window: Window) -> Iterator[Record]:
        """The messages of `topics` inside `window` in log_time order, file after file.

        Read in file order and put in order through a heap REORDER_WINDOW_NS deep: the mcap
        reader's own time-ordered merge compares records in Python and costs twice as much, and
        recorders write in receive order (rosbag2) or nearly (ours: batches of 20 ms). A message
        more than the window out of order comes out late rather than not at all."""
        wanted = list(topics)
        if not wanted:
            return
        heap: list[tuple[int, int, str, bytes]] = []
        seq = 0
        with ExitStack() as stack:
            for path in self.files:
                stream = stack.enter_context(open(path, "rb"))
                for _schema, channel, message in make_reader(stream).iter_messages(
                        topics=wanted, starting_at=window.start_ns, ending_at=window.stop_ns,
                        log_time_order=False):
                    t = message.log_time
                    heapq.heappush(heap, (t, seq, channel.topic, message.data))
                    seq += 1
                    while heap[0][0] < t - REORDER_WINDOW_NS:
                        first = heapq.heappop(heap)
                        yield Record(first[0], first[2], first[3])
        while heap:
            first = heapq.heappop(heap)
            yield Record(first[0], first[2], first[3])
