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
