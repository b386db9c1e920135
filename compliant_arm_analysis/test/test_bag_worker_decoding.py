"""Chunks decoded on the decompression threads (the summary path's plain case: one layout, columns made at
the length the message indexes announce) give the same arrays as the reading thread, also when a corrupt
chunk shifts every later row back, when a chunk its index does not count shifts them on while slow workers
are still decoding, when the joints change order after the first chunks, and when a second file continues
the same topic."""
from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from sensor_msgs.msg import JointState

import bag_fixtures as fx  # shared test data; this folder is on pytest's pythonpath
from compliant_arm_analysis import bag_columns, chunk_decompression
from compliant_arm_analysis.bag_reader import BagWarning, read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter

COUNT = 4000
NAMES = ["limb_1", "limb_2", "limb_3"]


def _joint_state(i: int, names: list[str]) -> bytes:
    msg = JointState(name=names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(fx.BASE_NS + i * 1_000_000, 1_000_000_000)
    values = {n: 10.0 * i + NAMES.index(n) for n in names}  # limb_k's value names it: order checks itself
    msg.position = [values[n] for n in names]
    msg.velocity = [-values[n] for n in names]
    msg.effort = [0.5 * values[n] for n in names]
    return fx.wire_bytes("sensor_msgs/msg/JointState", msg)


def _write(path: Path, first: int, count: int, reorder_from: int | None = None) -> Path:
    with Ros2BagWriter(path, chunk_size=8 * 1024) as w:
        w.add_topic("/limb_states", "sensor_msgs/msg/JointState")
        for i in range(first, first + count):
            names = NAMES if reorder_from is None or i < reorder_from else ["limb_3", "limb_1", "limb_2"]
            w.write("/limb_states", _joint_state(i, names), fx.BASE_NS + i * 1_000_000)
    return path


def _expected_position(indices: np.ndarray) -> np.ndarray:
    return 10.0 * indices[:, None] + np.arange(3)


def _read(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_bag(path, ["limb_states"])["limb_states"]
    return data, [str(w.message) for w in caught if issubclass(w.category, BagWarning)]


@pytest.fixture
def committed(monkeypatch) -> dict[str, int]:
    """How many blocks the worker threads decoded and the reading thread counted (or refused)."""
    counts = {"committed": 0, "refused": 0}
    original = bag_columns.TopicAccumulator.commit_fast

    def commit(self, fast, m):
        ok = original(self, fast, m)
        counts["committed" if ok else "refused"] += 1
        return ok

    monkeypatch.setattr(bag_columns.TopicAccumulator, "commit_fast", commit)
    return counts


def test_worker_decoded_chunks_hold_every_message_in_order(tmp_path, committed):
    data, messages = _read(_write(tmp_path / "plain.mcap", 0, COUNT))
    assert messages == []
    assert committed["committed"] > 10  # most chunks took the worker path (the first ones cannot)
    assert len(data) == COUNT and data.names == tuple(NAMES)
    np.testing.assert_array_equal(data.position, _expected_position(np.arange(COUNT)))
    np.testing.assert_array_equal(data.velocity, -data.position)
    np.testing.assert_array_equal(data.effort, 0.5 * data.position)
    np.testing.assert_array_equal(data.log_time, fx.BASE_NS + np.arange(COUNT) * 1_000_000)


def test_a_corrupt_chunk_shifts_the_later_rows_and_loses_only_its_own(tmp_path, committed):
    path = _write(tmp_path / "corrupt.mcap", 0, COUNT)
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    bad = chunks[len(chunks) // 3]
    raw = bytearray(path.read_bytes())
    mid = bad.chunk_start_offset + bad.chunk_length // 2
    raw[mid:mid + 16] = bytes(16)
    path.write_bytes(bytes(raw))
    data, messages = _read(path)
    assert len([m for m in messages if f"chunk at byte {bad.chunk_start_offset} is corrupt" in m]) == 1
    index = np.rint((data.log_time - fx.BASE_NS) / 1_000_000).astype(np.int64)
    lost = np.setdiff1d(np.arange(COUNT), index)
    assert 0 < len(lost) < COUNT // 10 and np.all(np.diff(lost) == 1)  # one run: the corrupt chunk's
    np.testing.assert_array_equal(data.position, _expected_position(index))
    assert committed["committed"] > 10  # the chunks after the lost one still took the worker path
    np.testing.assert_array_equal(data.effort, 0.5 * data.position)


def test_a_chunk_its_index_does_not_count_moves_the_rows_on_while_slow_workers_decode(tmp_path, committed,
                                                                                    monkeypatch):
    """The chunk's messages are read by walking its records, so every later chunk's rows are further on
    than its index said; workers slowed down are still decoding those later chunks when the reading
    thread has filled the rows they would have been given. (Workers once wrote straight into the
    columns at the announced rows: under load they overwrote messages already in place.)"""
    path = _write(tmp_path / "uncounted.mcap", 0, COUNT)
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    uncounted = chunks[len(chunks) // 3]
    raw = bytearray(path.read_bytes())
    start = min(uncounted.message_index_offsets.values())
    raw[start:start + uncounted.message_index_length] = b"\xff" * uncounted.message_index_length
    path.write_bytes(bytes(raw))
    decompress = chunk_decompression.decompress_chunk

    def slow(*args):
        time.sleep(0.01)
        return decompress(*args)

    monkeypatch.setattr(chunk_decompression, "decompress_chunk", slow)
    data, _ = _read(path)
    assert committed["committed"] > 10
    np.testing.assert_array_equal(data.position, _expected_position(np.arange(COUNT)))
    np.testing.assert_array_equal(data.log_time, fx.BASE_NS + np.arange(COUNT) * 1_000_000)


def test_joints_that_change_order_later_are_still_columns_by_name(tmp_path, committed):
    data, _ = _read(_write(tmp_path / "reordered.mcap", 0, COUNT, reorder_from=COUNT // 2))
    assert committed["committed"] > 5
    assert data.names == tuple(NAMES)
    np.testing.assert_array_equal(data.position, _expected_position(np.arange(COUNT)))
    np.testing.assert_array_equal(data.effort, 0.5 * data.position)


def test_a_second_file_continues_the_rows_of_the_first(tmp_path, committed):
    files = [_write(tmp_path / "a.mcap", 0, COUNT // 2), _write(tmp_path / "b.mcap", COUNT // 2, COUNT // 2)]
    data, _ = _read(files)
    np.testing.assert_array_equal(data.position, _expected_position(np.arange(COUNT)))
    np.testing.assert_array_equal(data.log_time, fx.BASE_NS + np.arange(COUNT) * 1_000_000)
