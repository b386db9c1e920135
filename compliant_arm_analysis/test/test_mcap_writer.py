"""mcap_writer.ChunkedMcapWriter writes the bytes mcap.writer.Writer writes for the same calls (the general
writer it replaces on the recorder's path), for any sequence of schemas, channels, messages, flushes and
metadata, in each compression; and what it writes reads back through the `mcap` library's reader."""
from __future__ import annotations

import io

from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from compliant_arm_analysis.mcap_writer import ChunkedMcapWriter

LIBRARY = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}

times = st.integers(min_value=0, max_value=2**64 - 1)
message = st.tuples(st.just("message"), st.integers(0, 7), times, st.binary(max_size=300), times,
                    st.integers(0, 2**32 - 1))
operation = st.one_of(
    message, message, message, message,
    st.tuples(st.just("channel"), st.text(max_size=12), st.dictionaries(st.text(max_size=5), st.text(max_size=8),
                                                                        max_size=2)),
    st.tuples(st.just("schema"), st.text(max_size=12), st.binary(max_size=40)),
    st.just(("flush",)),
    st.tuples(st.just("metadata"), st.text(max_size=8), st.dictionaries(st.text(max_size=5), st.text(max_size=8),
                                                                        max_size=2)),
)


def _replay(writer, operations) -> None:
    """The operations on `writer` (either class); messages go to channels that exist (or channel 0)."""
    writer.start(profile="ros2", library="test")
    channels = 0
    for op in operations:
        if op[0] == "message":
            _, channel, log_time, data, publish_time, sequence = op
            writer.add_message(channel % (channels + 1), log_time, data, publish_time, sequence)
        elif op[0] == "channel":
            channels += 1
            writer.register_channel(op[1], "cdr", 0, op[2])
        elif op[0] == "schema":
            writer.register_schema(op[1], "ros2msg", op[2])
        elif op[0] == "flush":
            writer.flush()
        else:
            writer.add_metadata(op[1], op[2])
    writer.finish()


def _both(operations, compression: str) -> tuple[bytes, bytes]:
    ours, theirs = io.BytesIO(), io.BytesIO()
    _replay(ChunkedMcapWriter(ours, compression), operations)
    _replay(Writer(theirs, chunk_size=2**62, compression=LIBRARY[compression]), operations)
    return ours.getvalue(), theirs.getvalue()


@settings(max_examples=150, deadline=None)
@given(st.lists(operation, max_size=60), st.sampled_from(sorted(LIBRARY)))
def test_the_same_bytes_as_the_mcap_library(operations, compression):
    ours, theirs = _both(operations, compression)
    assert ours == theirs


def test_a_recording_reads_back_with_the_mcap_reader():
    stream = io.BytesIO()
    writer = ChunkedMcapWriter(stream, "zstd")
    writer.start(profile="ros2", library="test")
    schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channels = [writer.register_channel(f"/t{k}", "cdr", schema, {"k": str(k)}) for k in range(3)]
    sent = []
    for i in range(2000):
        channel = channels[i % 3]
        data = bytes([i % 251]) * (i % 40)
        writer.add_message(channel, 1_000_000 * i, data, 1_000_000 * i + 7, i // 3)
        sent.append((channel, 1_000_000 * i, data))
        if i % 700 == 699:
            writer.flush()
    writer.finish()
    stream.seek(0)
    reader = make_reader(stream)
    got = [(m.channel_id, m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=True)]
    assert got == sent
    summary = reader.get_summary()
    assert summary.statistics.message_count == 2000
    assert summary.statistics.chunk_count == 3
    assert dict(summary.statistics.channel_message_counts) == dict(zip(channels, (667, 667, 666), strict=True))
