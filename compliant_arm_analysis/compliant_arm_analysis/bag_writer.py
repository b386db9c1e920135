"""Write serialized ROS 2 messages into rosbag2 (Jazzy) compatible MCAP files (no rclpy needed).

`Ros2BagWriter(path, compression='zstd', chunk_size=256 KiB, split_size_bytes=None,
split_duration_s=None)`:
- `path` ending in `.mcap`: one bare MCAP file (what `ros2 bag info/play` and Foxglove open directly);
  any other path: a rosbag2 bag directory `path/` holding `<name>_0.mcap`, `<name>_1.mcap`, … (split
  by size or duration like `ros2 bag record -b/-d`) and `metadata.yaml` written at close.
- `add_topic(name, type_name, schema_text=None, qos_yaml=None, type_hash=None)`: schema text
  defaults to the installed definition (ros2_schemas.message_definition), the type hash to the
  installed RIHS01 hash, the QoS to an empty list.
- `write(topic, cdr_bytes, log_time_ns, publish_time_ns=None)`: log_time = receive time,
  publish_time = send time (default: log_time); `write_batch([(log_time_ns, topic, cdr_bytes,
  publish_time_ns), ...])` the same for many messages in that order (the recorder's path: integer times,
  a few microseconds a message).
- `flush()` ends the open chunk and hands it to the OS (a killed process loses at most that chunk);
  `close()` writes the summary (schemas, channels, statistics, chunk and message indexes), the
  `rosbag2` metadata record and, for a directory, metadata.yaml.

The MCAP records are mcap_writer.ChunkedMcapWriter's (the bytes of mcap.writer.Writer, faster per message).
File layout as rosbag2_storage_mcap writes it: profile `ros2`; schemas `ros2msg` named
`pkg/msg/Name`; channels `cdr` with metadata `offered_qos_profiles` and `topic_type_hash`; a
Metadata record `rosbag2` whose `serialized_metadata` is the bag metadata (version 9).
"""
from __future__ import annotations

import io
import json
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER

from . import ros2_schemas
from .mcap_writer import MESSAGE_HEADER_SIZE, ChunkedMcapWriter

METADATA_VERSION = 9  # rosbag2 Jazzy
MIN_SPLIT_SIZE = 1024  # rosbag2_storage_mcap's minimum split file size [bytes]
RECORD_OVERHEAD = MESSAGE_HEADER_SIZE  # MCAP message record header [bytes]
_COMPRESSION = {"zstd": "zstd", "lz4": "lz4", "none": "", "": ""}


@dataclass
class _Topic:
    name: str
    type_name: str
    schema_text: str
    qos_yaml: str
    type_hash: str
    channel_id: int = 0
    count: int = 0  # in the whole bag
    sequence: int = 0


@dataclass
class _FileStats:
    path: Path
    start: int | None = None
    end: int | None = None
    count: int = 0


class Ros2BagWriter:
    """rosbag2-compatible MCAP writer over mcap.writer.Writer (API in the module docstring)."""

    def __init__(self, path: str | Path, compression: str | None = "zstd", chunk_size: int = 256 * 1024,
                 split_size_bytes: int | None = None, split_duration_s: float | None = None,
                 ros_distro: str = "jazzy"):
        path = Path(path)
        key = (compression or "none").lower()
        if key not in _COMPRESSION:
            raise ValueError(f"compression {compression!r} is not one of zstd, lz4, none")
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        if split_size_bytes is not None and split_size_bytes < MIN_SPLIT_SIZE:
            raise ValueError(f"split_size_bytes={split_size_bytes} is below the minimum split size {MIN_SPLIT_SIZE}")
        if split_duration_s is not None and not split_duration_s > 0:
            raise ValueError(f"split_duration_s must be positive, got {split_duration_s}")
        self.single_file = path.suffix == ".mcap"
        if self.single_file and (split_size_bytes or split_duration_s):
            raise ValueError(f"{path}: splitting needs a bag directory path (without .mcap), "
                             "which will hold name_0.mcap, name_1.mcap, …")
        if self.single_file:
            if path.exists():
                raise FileExistsError(f"{path} exists already; not overwriting a bag")
            path.parent.mkdir(parents=True, exist_ok=True)
        else:
            if path.exists() and (not path.is_dir() or any(path.iterdir())):
                raise FileExistsError(f"{path} exists already and is not an empty directory; not overwriting a bag")
            path.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.compression = key if key != "" else "none"
        self.chunk_size = int(chunk_size)
        self.split_size_bytes = split_size_bytes
        self.split_duration_ns = None if split_duration_s is None else int(split_duration_s * 1e9)
        self._splitting = split_size_bytes is not None or split_duration_s is not None
        self.ros_distro = ros_distro
        self.topics: dict[str, _Topic] = {}
        self.files: list[_FileStats] = []
        self._stream: io.BufferedWriter | None = None
        self._mcap: ChunkedMcapWriter | None = None
        self._schema_ids: dict[str, int] = {}
        self._open_chunk = 0
        self._chunk_opened_at = 0.0
        self._closed = False
        self._open_file()

    # -- public API

    def add_topic(self, name: str, type_name: str, schema_text: str | None = None, qos_yaml: str | None = None,
                  type_hash: str | None = None) -> None:
        """Register a topic (a channel); adding the same topic again with the same type is a no-op."""
        if not name:
            raise ValueError("topic name must not be empty")
        if len(type_name.split("/")) != 3:
            raise ValueError(f"type name {type_name!r} is not of the form 'pkg/msg/Name'")
        if name in self.topics:
            if self.topics[name].type_name != type_name:
                raise ValueError(f"topic {name} was added with type {self.topics[name].type_name}, "
                                 f"not {type_name}")
            return
        topic = _Topic(
            name, type_name,
            ros2_schemas.message_definition(type_name) if schema_text is None else schema_text,
            "[]" if qos_yaml is None else qos_yaml,
            ros2_schemas.type_hash(type_name) if type_hash is None else type_hash,
        )
        self.topics[name] = topic
        self._register(topic)

    def write(self, topic: str, cdr_bytes: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message (receive time `log_time_ns`, send time `publish_time_ns`)."""
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        self.write_batch(((log_time_ns, topic, cdr_bytes, publish_time_ns),))

    def write_batch(self, messages: Iterable[tuple[int, str, bytes, int]]) -> None:
        """Append (log_time_ns, topic, cdr_bytes, publish_time_ns) messages in this order; times are
        integer nanoseconds. A refused message (unknown topic, bad time) raises before it is written;
        those before it are written."""
        if self._closed:
            raise ValueError(f"{self.path}: writer is closed")
        topics, splitting, chunk_size = self.topics, self._splitting, self.chunk_size
        stats, add = self.files[-1], self._mcap.add_message
        for log, name, data, pub in messages:
            t = topics.get(name)
            if t is None:
                raise ValueError(f"topic {name!r} was not added (add_topic first); topics: "
                                 f"{', '.join(sorted(topics)) or 'none'}")
            if log < 0 or pub < 0:
                raise ValueError(f"topic {name}: negative timestamp (log {log}, publish {pub})")
            if splitting and self._maybe_split(log):
                stats, add = self.files[-1], self._mcap.add_message
            try:
                add(t.channel_id, log, data, pub, t.sequence + 1)
            except struct.error:
                raise ValueError(f"topic {name}: timestamps must be integer nanoseconds below 2**64, got log "
                                 f"{log!r}, publish {pub!r}") from None
            t.sequence += 1
            t.count += 1
            if stats.count:
                if log < stats.start:
                    stats.start = log
                elif log > stats.end:
                    stats.end = log
            else:
                stats.start = stats.end = log
            stats.count += 1
            if not self._open_chunk:
                self._chunk_opened_at = time.monotonic()
            self._open_chunk += RECORD_OVERHEAD + len(data)
            if self._open_chunk >= chunk_size:
                self.flush()

    def flush(self) -> None:
        """End the open chunk (if any) and pass everything to the operating system."""
        if self._mcap is not None and self._open_chunk:
            self._mcap.flush()
            self._open_chunk = 0

    def pending_age(self) -> float:
        """Seconds since the first message of the open chunk was written (0 when none is open)."""
        return time.monotonic() - self._chunk_opened_at if self._open_chunk else 0.0

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written per topic."""
        return {name: t.count for name, t in self.topics.items()}

    @property
    def file_paths(self) -> list[Path]:
        return [f.path for f in self.files]

    def close(self) -> None:
        """Finish the file (summary, indexes, metadata); a second call does nothing."""
        if self._closed:
            return
        self._closed = True
        self._close_file()
        if not self.single_file:
            (self.path / "metadata.yaml").write_text(
                _yaml({"rosbag2_bagfile_information": self._metadata()}) + "\n", encoding="utf-8")

    def __enter__(self) -> Ros2BagWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- files

    def _file_path(self, index: int) -> Path:
        return self.path if self.single_file else self.path / f"{self.path.name}_{index}.mcap"

    def _open_file(self) -> None:
        stats = _FileStats(self._file_path(len(self.files)))
        self._stream = open(stats.path, "wb")
        self._mcap = ChunkedMcapWriter(self._stream, _COMPRESSION[self.compression])
        self._mcap.start(profile="ros2", library=f"compliant_arm_analysis; {LIBRARY_IDENTIFIER}")
        self.files.append(stats)
        self._schema_ids = {}
        self._open_chunk = 0
        for topic in self.topics.values():
            self._register(topic)

    def _close_file(self) -> None:
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": _yaml(self._metadata()),
                                            "ROS_DISTRO": self.ros_distro})
        self._mcap.finish()
        self._stream.close()
        self._mcap = None
        self._stream = None

    def _register(self, topic: _Topic) -> None:
        sid = self._schema_ids.get(topic.type_name)
        if sid is None:
            sid = self._mcap.register_schema(topic.type_name, "ros2msg", topic.schema_text.encode("utf-8"))
            self._schema_ids[topic.type_name] = sid
        topic.channel_id = self._mcap.register_channel(
            topic.name, "cdr", sid,
            {"offered_qos_profiles": topic.qos_yaml, "topic_type_hash": topic.type_hash})

    def _maybe_split(self, log_time_ns: int) -> bool:
        """Start the next file when this message would take the open one past its duration or size."""
        stats = self.files[-1]
        if not stats.count:
            return False
        if (self.split_duration_ns is not None and log_time_ns - stats.start >= self.split_duration_ns) or \
                (self.split_size_bytes is not None and self._stream.tell() + self._open_chunk >= self.split_size_bytes):
            self._split()
            return True
        return False

    def _split(self) -> None:
        self._close_file()
        self._open_file()

    # -- metadata (rosbag2_storage BagMetadata, version 9)

    def _metadata(self) -> dict[str, Any]:
        starts = [f.start for f in self.files if f.start is not None]
        ends = [f.end for f in self.files if f.end is not None]
        start = min(starts) if starts else 0
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(t.count for t in self.topics.values()),
            "topics_with_message_count": [
                {"topic_metadata": {
                    "name": t.name,
                    "type": t.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": ros2_schemas.parse_offered_qos(t.qos_yaml),
                    "type_description_hash": t.type_hash,
                }, "message_count": t.count}
                for t in self.topics.values()
            ],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path.name for f in self.files],
            "files": [
                {"path": f.path.name,
                 "starting_time": {"nanoseconds_since_epoch": f.start or 0},
                 "duration": {"nanoseconds": (f.end - f.start) if f.start is not None else 0},
                 "message_count": f.count}
                for f in self.files
            ],
            "custom_data": None,
            "ros_distro": self.ros_distro,
        }


def _scalar(value: Any) -> str:
    if value is None:
        return "~"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    text = str(value)
    plain = text and text.replace("_", "a").replace("/", "a").replace(".", "a").replace("-", "a").isalnum() \
        and not text[0].isdigit() and text.lower() not in ("true", "false", "null", "yes", "no", "on", "off", "~")
    return text if plain else json.dumps(text)


def _yaml(value: Any, indent: int = 0) -> str:
    """Block-style YAML of nested dicts/lists/scalars (the subset bag metadata needs)."""
    pad = " " * indent
    if isinstance(value, dict):
        if not value:
            return pad + "{}"
        lines = []
        for k, v in value.items():
            if isinstance(v, (dict, list)) and v:
                lines.append(f"{pad}{k}:\n{_yaml(v, indent + 2)}")
            else:
                lines.append(f"{pad}{k}: {_inline(v)}")
        return "\n".join(lines)
    if isinstance(value, list):
        if not value:
            return pad + "[]"
        items = []
        for v in value:
            body = _yaml(v, indent + 2) if isinstance(v, (dict, list)) and v else pad + "  " + _inline(v)
            items.append(pad + "- " + body[indent + 2:])
        return "\n".join(items)
    return pad + _scalar(value)


def _inline(v: Any) -> str:
    if isinstance(v, dict):
        return "{}"
    if isinstance(v, list):
        return "[]"
    return _scalar(v)
