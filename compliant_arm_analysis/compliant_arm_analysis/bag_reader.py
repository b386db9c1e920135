"""Fast reader of rosbag2 MCAP bags into numpy arrays, one `TopicData` per topic (numpy + zstandard).

`read_bag(path, topics=None) -> BagData` (a dict topic -> TopicData); the API is documented on
read_bag. Decoding uses the schema text stored in the bag, so no message package needs to be
installed. Messages that share one byte layout (same length, same strings and array lengths — the
usual case for fixed-rate topics) are decoded as one numpy block straight from the decompressed
chunk; others one by one (cdr.decode_message). Chunks are located through the summary when the file
has one, else by walking the records (a file cut off mid-write), and decompressed on worker threads;
on the summary path the workers also copy the common case (one layout) into the columns, which are
made at the length the message indexes announce.

The reader in modules with one job each: bag_folder (which files), mcap_records (record parsing),
mcap_summary / mcap_scan (finding the chunks: summary or record walk, damage), chunk_decompression,
mcap_file (one file: channels, chunk decoding), bag_columns (column assembly), bag_conveniences
(per-type fields), bag_topics (topic-name resolution), bag_data (the result types).
"""
from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from .bag_columns import TopicAccumulator
from .bag_data import BagData, TopicData
from .bag_errors import BagError, BagWarning, MissingTopicError
from .bag_folder import bag_files, bag_files_and_notes
from .bag_topics import resolve_topic
from .mcap_file import McapFileReader


def read_bag(path: str | Path | Sequence[str | Path],
             topics: Iterable[str] | Mapping[str, str] | None = None, *, missing_ok: bool = False) -> BagData:
    """Read a rosbag2 MCAP bag into numpy arrays, one TopicData per topic.

    - `path`: a `.mcap` file, a rosbag2 bag directory (the files its metadata.yaml lists; without one
      its `*.mcap` files in split order; see bag_folder), or a list
      of files.
    - `topics`: None (every topic), names (`["limb_states", "/ee_wrench"]`; a relative name matches
      `/name` or a unique `…/name`), or a mapping name -> expected type (`{"limb_states":
      "sensor_msgs/msg/JointState"}`). The result is keyed by the names asked for (by topic name
      when None); looking up `"limb_states"` or `"/limb_states"` works either way. With
      `missing_ok=True` a name the bag does not have is left out of the result instead of raising.
    - Every TopicData has `topic`, `type_name`, `log_time` (int64 ns, receive time), `publish_time`
      (int64 ns, send time) and `fields`: one array per leaf field by dotted path
      (`header.stamp.sec`, `wrench.force.x`, …), one row per message, rows in log_time order (file
      order for ties). Fields are also attributes and items (`d.position`, `d["header.frame_id"]`).
      Numbers give numeric arrays ((n,), or (n, k) for arrays; bool arrays for bool); strings,
      arrays of messages and anything that varies in shape give object arrays (sequences of floats
      that vary in length are NaN-padded). Added for convenience:
      * each `builtin_interfaces/Time` field P: `fields[P]` in float seconds (P.sec / P.nanosec
        kept), and `stamp` / `frame_id` for `header.stamp` / `header.frame_id`;
      * geometry_msgs Vector3 / Point / Quaternion fields stacked as (n, 3) / (n, 4) (x, y, z[, w]);
      * sensor_msgs/JointState: `names` (tuple), `position`, `velocity`, `effort` (n, len(names)),
        columns in `names` order whatever each message's order, NaN where a message lacks a joint
        or an array is empty (`name` keeps each message's own names);
      * geometry_msgs/WrenchStamped (and Wrench): `force`, `torque` (n, 3); TwistStamped / Twist:
        `linear`, `angular`;
      * geometry_msgs/PoseStamped (and Pose): `position` (n, 3), `orientation` (n, 4) x y z w,
        `yaw` (n,) [rad] about z;
      * compliant_arm_msgs: their fields as declared, e.g. `stiffness` (n, 9) row-major,
        `stroke_saturated` (n, 3) bool, `cycles` (n,) uint64, `mode` object array of str,
        `window_start` (n,) float seconds.
    - Errors: BagError (a ValueError) names the file, topic or type at fault: a topic asked for that
      the bag does not have (MissingTopicError, also a KeyError; the message lists the topics the
      bag has), a type other than the one expected, a schema or encoding that is not ros2msg / cdr,
      a file that is not MCAP.
    - Damage: a file cut off mid-write yields every complete chunk and warns (BagWarning) "… data
      truncated after t = … s"; a corrupt chunk (CRC, header, size or decompression error) is skipped
      with a warning giving its byte position and time span, every other chunk is read: through the
      summary's chunk index when the summary is intact (its CRC checked), else by walking the records
      and resynchronising on the next valid one past garbage ("bytes A … B are damaged …, losing t =
      … s"). Warnings are also listed in `.warnings`; `.topics_seen` names every topic the channels do.
    """
    files, notes = bag_files_and_notes(path)
    expected: dict[str, str] = dict(topics) if isinstance(topics, Mapping) else {}
    wanted = None if topics is None else list(topics)
    if wanted is not None and not wanted:
        raise BagError("no topics asked for (topics=[]); pass None to read every topic")
    messages: list[str] = list(notes)
    for note in notes:
        warnings.warn(BagWarning(note), stacklevel=2)
    found, seen_topics = _read_files(files, wanted, expected, messages)
    if wanted is None:
        return BagData(found, warnings_=messages, files=files, topics_seen=seen_topics)
    return _as_asked(found, wanted, missing_ok, BagData(warnings_=messages, files=files, topics_seen=seen_topics))


def _read_files(files: Sequence[Path], wanted: list[str] | None, expected: Mapping[str, str], messages: list[str]
                ) -> tuple[dict[str, TopicData], set[str]]:
    """Every file's messages into one accumulator per topic; (topic -> TopicData, every topic seen)."""
    accumulators: dict[str, TopicAccumulator] = {}
    seen_topics: set[str] = set()
    for f in files:
        reader = McapFileReader(f, wanted, expected, accumulators, messages)
        reader.read()
        seen_topics |= reader.seen_topics
    found = {t: acc.finish() for t, acc in accumulators.items()}
    for t, acc in accumulators.items():
        if acc.n == 0:
            acc.add_empty_layout()
            found[t] = acc.finish()
    return found, seen_topics


def _as_asked(found: dict[str, TopicData], wanted: list[str], missing_ok: bool, out: BagData) -> BagData:
    """`out` keyed by the names asked for (resolved against the bag's topics); a missing one raises
    MissingTopicError listing the bag's topics, or is left out with `missing_ok`."""
    names = list(found)
    for w in wanted:
        try:
            out[w] = found[resolve_topic(w, names)]
        except MissingTopicError:
            if missing_ok:
                continue
            damage = f" (the bag is damaged: {'; '.join(out.warnings)})" if out.warnings else ""
            raise MissingTopicError(f"{', '.join(str(f) for f in out.files)}: no topic {w!r} in the bag; its "
                                    f"topics: {', '.join(sorted(out.topics_seen)) or 'none'}{damage}") from None
    return out


def seconds(times_ns: np.ndarray, origin_ns: int | None = None) -> np.ndarray:
    """Nanosecond timestamps as float seconds after `origin_ns` (default: the first one)."""
    if len(times_ns) == 0:
        return np.zeros(0)
    origin = int(times_ns[0]) if origin_ns is None else origin_ns
    return (np.asarray(times_ns, np.int64) - origin) * 1e-9


__all__ = ["BagData", "BagError", "BagWarning", "MissingTopicError", "TopicData", "bag_files", "read_bag",
           "seconds"]
