"""player_source: a bag's topics, recorded QoS and raw records in time order over a window."""
from __future__ import annotations

import pytest

from compliant_arm_analysis.bag_reader import BagError
from compliant_arm_analysis.bag_writer import Ros2BagWriter
from compliant_arm_analysis.playback_schedule import Window
from compliant_arm_analysis.player_source import BagSource
from compliant_arm_analysis.synthetic_bags import START_NS, write_timed_bag
from compliant_arm_control.joint_state_cdr import encode_joint_state

MS = 1_000_000


def test_topics_qos_span_and_every_record_in_order(tmp_path):
    write_timed_bag(tmp_path / "b", 0.5, 100.0, ["/a", "/b"])
    src = BagSource(tmp_path / "b")
    assert set(src.topics) == {"/a", "/b"}
    assert src.topics["/a"].type_name == "sensor_msgs/msg/JointState"
    assert src.topics["/a"].message_count == 50
    assert src.topics["/a"].offered_qos[0]["reliability"] == "reliable"
    assert (src.start_ns, src.end_ns) == (START_NS, START_NS + 49 * 10 * MS + 1000)
    records = list(src.records(["/a", "/b"], Window(src.start_ns, None)))
    assert len(records) == 100
    assert [r.log_time for r in records] == sorted(r.log_time for r in records)
    assert records[0].topic == "/a" and records[1].topic == "/b"


def test_window_is_inclusive_and_topics_filter(tmp_path):
    write_timed_bag(tmp_path / "b", 0.5, 100.0, ["/a", "/b"])
    src = BagSource(tmp_path / "b")
    records = list(src.records(["/b"], Window(START_NS + 100 * MS, START_NS + 200 * MS + 1000)))
    assert [r.log_time - START_NS for r in records] == [k * 10 * MS + 1000 for k in range(10, 21)]
    assert list(src.records([], Window(START_NS, None))) == []


def test_messages_written_out_of_order_are_played_in_time_order(tmp_path):
    path = tmp_path / "shuffled.mcap"
    order = [0, 2, 1, 5, 3, 4, 9, 6, 8, 7]  # as a recorder taking queues in batches may write them
    with Ros2BagWriter(path, chunk_size=200) as w:  # several chunks
        w.add_topic("/a", "sensor_msgs/msg/JointState")
        for k in order:
            w.write("/a", encode_joint_state(0, "", ["j"], [float(k)]), START_NS + k * 10 * MS)
    records = list(BagSource(path).records(["/a"], Window(START_NS, None)))
    assert [r.log_time - START_NS for r in records] == [k * 10 * MS for k in range(10)]


def test_not_a_bag_says_so(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="x.mcap"):
        BagSource(tmp_path / "x.mcap")
    with pytest.raises(BagError, match="no such bag"):
        BagSource(tmp_path / "missing")


def _mcap_library_records(files):
    """Every message as the `mcap` library reads it: (log_time, topic, data)."""
    from mcap.reader import make_reader

    out = []
    for f in files:
        with open(f, "rb") as stream:
            for _s, channel, message in make_reader(stream).iter_messages(log_time_order=True):
                out.append((message.log_time, channel.topic, bytes(message.data)))
    return out


@pytest.mark.parametrize("bag", ["table1_experiment_1", "sweep_limb_1_clamped"])
def test_sample_bags_give_the_same_bytes_as_the_mcap_library(bag):
    """The suite's reader in raw mode loses, adds and alters nothing: every message of a recorded bag
    (several topics and types, the recorder's out-of-order batches) as the mcap library reads it."""
    from pathlib import Path

    src = BagSource(Path(__file__).resolve().parents[2] / "bags" / bag)
    expected = _mcap_library_records(src.files)
    got = list(src.records(list(src.topics), Window(src.start_ns, None)))
    assert len(got) == len(expected) and len(got) > 1000
    assert sorted(got) == sorted(expected)  # the same messages, bytes for bytes
    assert [r.log_time for r in got] == sorted(r.log_time for r in got)  # played in time order
    assert (src.start_ns, src.end_ns) == (expected[0][0], max(t for t, _, _ in expected))
    counts = {}
    for _, topic, _ in expected:
        counts[topic] = counts.get(topic, 0) + 1
    assert {t: src.topics[t].message_count for t in counts} == counts


def test_a_bag_cut_off_mid_write_plays_its_complete_chunks(tmp_path):
    write_timed_bag(tmp_path / "b", 10.0, 1000.0, ["/a"])
    data = BagSource(tmp_path / "b").files[0].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])  # no summary, no footer, a chunk cut in two
    src = BagSource(cut)
    assert any("truncated" in n for n in src.notes)
    got = list(src.records(["/a"], Window(src.start_ns, None)))
    assert 1000 < len(got) < 10000
    assert [r.log_time for r in got] == [START_NS + k * MS for k in range(len(got))]  # a prefix, in order
    assert src.end_ns == got[-1].log_time


def test_a_window_late_in_the_bag_skips_the_chunks_before_it(tmp_path):
    write_timed_bag(tmp_path / "b", 4.0, 1000.0, ["/a"])
    src = BagSource(tmp_path / "b")
    batches = []
    src.read(["/a"], Window(START_NS + 3900 * MS, None), batches.append)
    got = [t for batch in batches for t, _, _ in batch]
    assert got == [START_NS + k * MS for k in range(3900, 4000)]
    assert sum(len(b) for b in batches) == 100


def test_stop_reading_ends_a_read_early(tmp_path):
    from compliant_arm_analysis.player_source import StopReading

    write_timed_bag(tmp_path / "b", 2.0, 1000.0, ["/a"])
    src = BagSource(tmp_path / "b")
    seen = []

    def deliver(batch):
        seen.append(len(batch))
        raise StopReading

    src.read(["/a"], Window(src.start_ns, None), deliver)  # returns, no exception
    assert len(seen) == 1
