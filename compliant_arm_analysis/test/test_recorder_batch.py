"""recorder_node.received_batch: one take of every queue in receive order, with the send times the recorder
writes (header stamp of stamped messages, else the source timestamp, else the receive time), and
Ros2BagWriter.write_batch writing it as write() one message at a time does."""
from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter
from compliant_arm_analysis.recorder_node import received_batch

NOW = 1_797_000_000_000_000_000


class Queue:
    def __init__(self, items):
        self.items = items

    def take_all(self):
        items, self.items = self.items, []
        return items


def stamped(sec: int, nanosec: int, little: bool = True) -> bytes:
    """CDR bytes beginning with a header stamp (then a frame_id of length 0)."""
    order = "<" if little else ">"
    return bytes((0, 1 if little else 0, 0, 0)) + struct.pack(order + "iII", sec, nanosec, 0)


def info(received: int, source: int) -> dict:
    return {"received_timestamp": received, "source_timestamp": source}


def test_send_times_and_receive_order():
    queues = {
        "/stamped": (Queue([(stamped(5, 7), info(30, 1)), (stamped(-5, 0), info(10, 2)),
                            (stamped(6, 1, little=False), info(20, 3)), (b"\x00\x01", info(0, 4))]), True),
        "/plain": (Queue([(b"abc", info(15, 9)), (b"def", info(25, 0))]), False),
    }
    batch = received_batch(queues.items(), NOW)
    assert batch == [
        (10, "/stamped", stamped(-5, 0), 2),  # a stamp before 1970: the source timestamp
        (15, "/plain", b"abc", 9),
        (20, "/stamped", stamped(6, 1, little=False), 6_000_000_001),
        (25, "/plain", b"def", 25),  # no source timestamp: the receive time
        (30, "/stamped", stamped(5, 7), 5_000_000_007),
        (NOW, "/stamped", b"\x00\x01", 4),  # no receive time from the rmw: now; too short for a stamp
    ]


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["/a", "/b", "/c"]), st.integers(0, 2**63), st.integers(0, 2**63),
                          st.binary(max_size=64)), max_size=80),
       st.sampled_from([None, 2000, 50_000]))
def test_write_batch_writes_what_write_writes(tmp_path_factory, messages, split_size):
    bags = []
    for batched in (False, True):
        path = tmp_path_factory.mktemp("bag") / "bag"
        with Ros2BagWriter(path, chunk_size=700, split_size_bytes=split_size) as writer:
            for name in ("/a", "/b", "/c"):
                writer.add_topic(name, "std_msgs/msg/String")
            rows = [(log, name, data, pub) for name, log, pub, data in messages]
            if batched:
                writer.write_batch(rows)
            else:
                for log, name, data, pub in rows:
                    writer.write(name, data, log, pub)
        bags.append(sorted(p.name for p in path.iterdir()))
        bags.append([p.read_bytes() for p in sorted(path.glob("*.mcap"))])
    assert bags[0] == bags[2]
    assert bags[1] == bags[3]


def test_write_batch_refuses_a_bad_message_after_writing_those_before_it(tmp_path):
    path = tmp_path / "bag.mcap"
    with Ros2BagWriter(path) as writer:
        writer.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(ValueError, match="/b"):
            writer.write_batch([(1, "/a", b"\x00\x01\x00\x00\x01\x00\x00\x00\x00", 1), (2, "/b", b"", 2)])
        with pytest.raises(ValueError, match="negative timestamp"):
            writer.write_batch([(3, "/a", b"", -1)])
        with pytest.raises(ValueError, match="integer nanoseconds"):
            writer.write_batch([(3.5, "/a", b"", 3)])
    assert writer.message_counts == {"/a": 1}
    assert len(read_bag(path)["/a"]) == 1
