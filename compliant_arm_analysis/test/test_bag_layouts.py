"""Every valid MCAP layout reads: each combination of the writer options rosbag2's mcap storage plugin
exposes (noChunking, noMessageIndex, noChunkIndex, noStatistics, noSummaryOffsets (no summary offset
records), noSummary, noChunkCRC / noSummaryCRC; zstd, lz4, none), written with the `mcap` library's own
Writer, gives the same messages as the `mcap` library's reader."""
from __future__ import annotations

import itertools
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, IndexType, Writer
from rclpy.serialization import deserialize_message

import bag_fixtures as fx  # shared test data; this folder is on pytest's pythonpath
from compliant_arm_analysis import ros2_schemas
from compliant_arm_analysis.bag_reader import BagWarning, read_bag

TOPICS = {"/limb_states": "sensor_msgs/msg/JointState", "/ee_wrench": "geometry_msgs/msg/WrenchStamped"}
COUNT = 400
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def _layouts():
    for chunked, message_index, chunk_index, statistics, summary_offsets, summary, crcs in \
            itertools.product([True, False], repeat=7):
        if not summary and (chunk_index or statistics or summary_offsets):
            continue  # without a summary there is nowhere to put them
        if not chunked and (message_index or chunk_index):
            continue  # indexes describe chunks
        for compression in (COMPRESSIONS if chunked else ["none"]):
            yield pytest.param(chunked, message_index, chunk_index, statistics, summary_offsets, summary, crcs,
                               compression,
                               id=f"{'chunked' if chunked else 'unchunked'}-{compression}"
                                  f"{'' if message_index else '-noMessageIndex'}"
                                  f"{'' if chunk_index else '-noChunkIndex'}{'' if statistics else '-noStatistics'}"
                                  f"{'' if summary_offsets else '-noSummaryOffsets'}"
                                  f"{'' if summary else '-noSummary'}{'' if crcs else '-noCRC'}")


@pytest.fixture(scope="module")
def sent() -> dict[str, list[tuple[object, bytes]]]:
    return {t: fx.serialized(ty, COUNT, seed=k) for k, (t, ty) in enumerate(TOPICS.items())}


def _write(path: Path, sent, chunked, message_index, chunk_index, statistics, summary_offsets, summary, crcs,
           compression) -> None:
    index = IndexType.NONE
    if message_index:
        index |= IndexType.MESSAGE
    if chunk_index:
        index |= IndexType.CHUNK
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=6000, compression=COMPRESSIONS[compression], index_types=index,
                   repeat_channels=summary, repeat_schemas=summary, use_chunking=chunked,
                   use_statistics=statistics, use_summary_offsets=summary_offsets, enable_crcs=crcs,
                   enable_data_crcs=crcs)
        w.start("ros2", "layout test")
        channels = {}
        for t, ty in TOPICS.items():
            sid = w.register_schema(ty, "ros2msg", ros2_schemas.message_definition(ty).encode())
            channels[t] = w.register_channel(t, "cdr", sid)
        for i in range(COUNT):
            for k, t in enumerate(TOPICS):
                stamp = fx.BASE_NS + i * 1_000_000 + k
                w.add_message(channels[t], stamp, sent[t][i][1], stamp - 500, sequence=i)
        w.finish()


def _theirs(path: Path) -> dict[str, list]:
    out: dict[str, list] = {t: [] for t in TOPICS}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=True):
            out[channel.topic].append(message)
    return out


@pytest.mark.parametrize(("chunked", "message_index", "chunk_index", "statistics", "summary_offsets", "summary",
                          "crcs", "compression"), list(_layouts()))
def test_every_layout_reads_like_the_mcap_library(tmp_path, sent, chunked, message_index, chunk_index,
                                                   statistics, summary_offsets, summary, crcs, compression):
    path = tmp_path / "layout.mcap"
    _write(path, sent, chunked, message_index, chunk_index, statistics, summary_offsets, summary, crcs,
           compression)
    with warnings.catch_warnings():
        warnings.simplefilter("error", BagWarning)  # a valid layout is not damage
        ours = read_bag(path)
    theirs = _theirs(path)
    assert sorted(ours) == sorted(TOPICS)
    for topic, ty in TOPICS.items():
        mine, ref = ours[topic], theirs[topic]
        assert len(mine) == len(ref) == COUNT, topic
        np.testing.assert_array_equal(mine.log_time, [m.log_time for m in ref])
        np.testing.assert_array_equal(mine.publish_time, [m.publish_time for m in ref])
        decoded = [deserialize_message(m.data, fx.message_class(ty)) for m in ref]
        if ty.endswith("JointState"):
            names = list(mine.names)
            for row, msg in zip(mine.position, decoded, strict=True):
                expected = dict(zip(msg.name, msg.position, strict=True))
                np.testing.assert_array_equal(row, [expected.get(n, np.nan) for n in names])
        else:
            np.testing.assert_array_equal(mine.force, [[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z]
                                                       for m in decoded])
