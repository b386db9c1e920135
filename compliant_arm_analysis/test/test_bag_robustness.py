"""Damaged bags: a file cut off mid-write, a corrupt chunk, a corrupt message index, and asking for what
the bag does not have."""
from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import bag_fixtures as fx  # shared test data; this folder is on pytest's pythonpath
from compliant_arm_analysis.bag_reader import BagError, BagWarning, MissingTopicError, read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter

COUNT = 3000
TYPES = {"/limb_states": "sensor_msgs/msg/JointState", "/ee_wrench": "geometry_msgs/msg/WrenchStamped"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    """A complete bag of two topics, 1 kHz, in many small chunks."""
    path = tmp_path_factory.mktemp("robust") / "full.mcap"
    sent = {t: fx.serialized(ty, COUNT, seed=3) for t, ty in TYPES.items()}
    with Ros2BagWriter(path, chunk_size=16 * 1024) as w:
        for t, ty in TYPES.items():
            w.add_topic(t, ty)
        for i in range(COUNT):
            for t in TYPES:
                w.write(t, sent[t][i][1], fx.BASE_NS + i * 1_000_000)
    return path


def _chunks(path: Path):
    with open(path, "rb") as f:
        return sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _complete_messages_before(path: Path, cut: int) -> int:
    """Messages (all topics) in the chunks whose record ends before byte `cut`."""
    total = 0
    for c in _chunks(path):
        if c.chunk_start_offset + c.chunk_length <= cut:
            total += sum(len(_index_entries(path, off)) for off in c.message_index_offsets.values())
    return total


def _index_entries(path: Path, offset: int) -> np.ndarray:
    raw = path.read_bytes()
    n = int.from_bytes(raw[offset + 11:offset + 15], "little")
    return np.frombuffer(raw, "<u8", n // 8, offset + 15).reshape(-1, 2)


def _cut(src: Path, dst: Path, size: int) -> Path:
    dst.write_bytes(src.read_bytes()[:size])
    return dst


def _read_with_warnings(path: Path, topics=None):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_bag(path, topics)
    return data, [str(w.message) for w in caught if issubclass(w.category, BagWarning)]


@pytest.mark.parametrize("where", [0.37, 0.5, 0.93])
def test_truncated_file_yields_every_complete_chunk(bag, tmp_path, where):
    full = read_bag(bag)
    chunks = _chunks(bag)
    middle = chunks[int(len(chunks) * where)]
    cut = middle.chunk_start_offset + middle.chunk_length // 2  # inside a chunk
    data, messages = _read_with_warnings(_cut(bag, tmp_path / "cut.mcap", cut))
    assert len(messages) == 1 and "truncated" in messages[0] and "after t = " in messages[0]
    assert data.warnings == messages
    n = sum(len(d) for d in data.values())
    assert n == _complete_messages_before(bag, cut) > 0
    ls, ls_full = data["limb_states"], full["limb_states"]
    k = len(ls)
    np.testing.assert_array_equal(ls.position, ls_full.position[:k])
    np.testing.assert_array_equal(ls.log_time, ls_full.log_time[:k])
    t_last = (ls_full.log_time[k - 1] - ls_full.log_time[0]) * 1e-9
    assert f"after t = {t_last:.3f} s" in messages[0]


def test_file_cut_between_chunks_loses_nothing_before_the_cut(bag, tmp_path):
    chunks = _chunks(bag)
    c = chunks[len(chunks) // 2]
    cut = c.chunk_start_offset + c.chunk_length  # chunk complete, its message index not
    data, messages = _read_with_warnings(_cut(bag, tmp_path / "cut.mcap", cut + 5))
    assert any("truncated" in m for m in messages)
    assert sum(len(d) for d in data.values()) == _complete_messages_before(bag, cut)


def test_file_cut_after_the_header_has_no_topics(bag, tmp_path):
    data, messages = _read_with_warnings(_cut(bag, tmp_path / "head.mcap", 40))
    assert dict(data) == {} and messages
    with pytest.raises(MissingTopicError, match="limb_states"):
        _read_with_warnings(tmp_path / "head.mcap", ["limb_states"])


@pytest.mark.parametrize("truncate", [False, True])
def test_corrupt_chunk_is_reported_by_position_and_skipped(bag, tmp_path, truncate):
    chunks = _chunks(bag)
    bad = chunks[3]
    raw = bytearray(bag.read_bytes())
    mid = bad.chunk_start_offset + bad.chunk_length // 2
    raw[mid:mid + 16] = bytes(16)  # zero a run inside the compressed records
    if truncate:  # and lose the summary too: the linear reader must cope as well
        raw = raw[:chunks[-2].chunk_start_offset + 100]
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(bytes(raw))
    data, messages = _read_with_warnings(path)
    corrupt = [m for m in messages if "is corrupt" in m]
    assert len(corrupt) == 1 and f"chunk at byte {bad.chunk_start_offset} " in corrupt[0]
    lost = sum(len(_index_entries(bag, off)) for off in bad.message_index_offsets.values())
    expected = (_complete_messages_before(bag, len(raw)) if truncate else 2 * COUNT) - lost
    assert sum(len(d) for d in data.values()) == expected
    full = read_bag(bag)["limb_states"]
    ls = data["limb_states"]
    kept = np.isin(full.log_time, ls.log_time)
    assert kept.sum() == len(ls) < len(full)
    np.testing.assert_array_equal(ls.position, full.position[kept])


def test_corrupt_uncompressed_chunk_fails_its_crc(tmp_path):
    path = tmp_path / "plain.mcap"
    sent = fx.serialized("geometry_msgs/msg/WrenchStamped", 500)
    with Ros2BagWriter(path, compression="none", chunk_size=4096) as w:
        w.add_topic("/ee_wrench", "geometry_msgs/msg/WrenchStamped")
        for i, (_, data) in enumerate(sent):
            w.write("/ee_wrench", data, fx.BASE_NS + i)
    bad = _chunks(path)[2]
    raw = bytearray(path.read_bytes())
    raw[bad.chunk_start_offset + bad.chunk_length - 20] ^= 0xFF  # flip a value byte: still parses
    path.write_bytes(bytes(raw))
    data, messages = _read_with_warnings(path)
    assert len(messages) == 1 and "CRC" in messages[0] and str(bad.chunk_start_offset) in messages[0]
    assert len(data["ee_wrench"]) == 500 - len(_index_entries(path, next(iter(bad.message_index_offsets.values()))))


def test_corrupt_message_index_falls_back_to_the_records(bag, tmp_path):
    c = _chunks(bag)[1]
    offset = c.message_index_offsets[min(c.message_index_offsets)]
    raw = bytearray(bag.read_bytes())
    raw[offset + 15 + 8:offset + 15 + 16] = (10**9).to_bytes(8, "little")  # first entry's offset
    path = tmp_path / "badindex.mcap"
    path.write_bytes(bytes(raw))
    data, full = read_bag(path), read_bag(bag)
    for topic in TYPES:
        np.testing.assert_array_equal(data[topic].log_time, full[topic].log_time)
    np.testing.assert_array_equal(data["limb_states"].position, full["limb_states"].position)


def test_missing_topic_is_named_with_the_topics_there_are(bag):
    with pytest.raises(MissingTopicError, match=r"no topic 'stiffness_estimate'.*/ee_wrench, /limb_states"):
        read_bag(bag, ["limb_states", "stiffness_estimate"])
    data = read_bag(bag, ["limb_states"])
    with pytest.raises(BagError, match="ee_pose"):
        data["ee_pose"]


def test_unexpected_type_is_named(bag):
    with pytest.raises(BagError, match=r"/ee_wrench has type geometry_msgs/msg/WrenchStamped, expected "
                                       r"geometry_msgs/msg/PoseStamped"):
        read_bag(bag, {"ee_wrench": "geometry_msgs/msg/PoseStamped"})
    assert len(read_bag(bag, {"ee_wrench": "geometry_msgs/WrenchStamped"})["ee_wrench"]) == COUNT


def test_not_a_bag(tmp_path):
    (tmp_path / "x.mcap").write_bytes(b"hello world, not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_bag(tmp_path / "x.mcap")
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="empty"):
        read_bag(tmp_path / "empty.mcap")
    with pytest.raises(BagError, match="no such"):
        read_bag(tmp_path / "absent.mcap")


def test_truncated_split_bag_reads_the_complete_files(bag, tmp_path):
    src = tmp_path / "run"
    sent = fx.serialized("sensor_msgs/msg/JointState", 1500)
    with Ros2BagWriter(src, chunk_size=4096, split_size_bytes=30_000) as w:
        w.add_topic("/limb_states", "sensor_msgs/msg/JointState")
        for i, (_, data) in enumerate(sent):
            w.write("/limb_states", data, fx.BASE_NS + i * 1_000_000)
    files = sorted(src.glob("run_*.mcap"), key=lambda p: int(p.stem.split("_")[1]))
    dst = tmp_path / "crashed"
    shutil.copytree(src, dst)
    (dst / "metadata.yaml").unlink()  # as after a crash: no metadata.yaml, last file cut
    last = dst / files[-1].name
    last.write_bytes(last.read_bytes()[:last.stat().st_size // 2])
    data, messages = _read_with_warnings(dst)
    complete = sum(len(read_bag(f)["limb_states"]) for f in files[:-1])
    assert len(data["limb_states"]) >= complete and any("truncated" in m for m in messages)
    np.testing.assert_array_equal(np.diff(data["limb_states"].log_time), 1_000_000)


# ----------------------------------------------------------------- garbage anywhere in a sample bag

SAMPLE = Path(__file__).resolve().parents[2] / "bags" / "table1_experiment_2" / "table1_experiment_2_0.mcap"


def _messages_by_chunk(path: Path) -> list[tuple[int, int, dict[str, np.ndarray]]]:
    """(start byte, end byte, topic -> log times) of every chunk, from the summary of an intact bag."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    out = []
    for c in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        times = {summary.channels[cid].topic: _index_entries(path, off)[:, 0].astype(np.int64)
                 for cid, off in c.message_index_offsets.items()}
        # a chunk's message indexes follow it: damage there costs nothing (the records are walked)
        out.append((c.chunk_start_offset, c.chunk_start_offset + c.chunk_length, times))
    return out


def _damage(raw: bytearray, seed: int, count: int = 10, longest: int = 20_000) -> list[tuple[int, int]]:
    rng = np.random.default_rng(seed)
    spans = []
    for _ in range(count):
        start = int(rng.integers(8, len(raw) - 1))
        stop = min(len(raw), start + int(rng.integers(1, longest)))
        raw[start:stop] = rng.integers(0, 256, stop - start, dtype=np.uint8).tobytes()
        spans.append((start, stop))
    return spans


def _check_damaged_read(full, data, messages, chunks, spans) -> None:
    """Every message of an untouched chunk comes back, nothing comes back that was not sent, and every
    chunk whose messages are missing is named by its byte position or inside a named damaged range."""
    for topic, ours in data.items():
        original = full[topic]
        assert np.isin(ours.log_time, original.log_time).all(), f"{topic}: messages that were never written"
        if topic == "/limb_states":
            kept = np.isin(original.log_time, ours.log_time)
            np.testing.assert_array_equal(ours.position, original.position[kept])
    for start, end, times in chunks:
        touched = any(a < end and b > start for a, b in spans)
        missing = {t: ~np.isin(v, data[t].log_time) if t in data else np.ones(len(v), bool)
                   for t, v in times.items()}
        if not touched:  # unless every copy of the topic's definition was destroyed, and that is said
            lost = [t for t, m in missing.items() if m.any() and not any(
                f"topic {t} skipped" in w or "channel record was lost" in w for w in messages)]
            assert not lost, f"intact chunk at byte {start} lost messages of {lost}"
        elif any(m.any() for m in missing.values()):
            named = any(f"chunk at byte {start} " in m for m in messages) or any(
                _range_covers(m, start) for m in messages)
            assert named, f"chunk at byte {start} lost messages silently: {messages}"


def _range_covers(message: str, offset: int) -> bool:
    import re

    m = re.search(r"bytes (\d+) … (\d+) are damaged", message)
    return bool(m) and int(m.group(1)) <= offset + 9 and offset < int(m.group(2))


@pytest.mark.parametrize("seed", range(8))
def test_garbage_at_ten_places_loses_only_the_chunks_it_hits(tmp_path, seed):
    raw = bytearray(SAMPLE.read_bytes())
    spans = _damage(raw, seed)
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(raw))
    data, messages = _read_with_warnings(path)
    assert messages, "damage that nothing reports"
    assert not any("truncated" in m for m in messages if "at byte" in m and str(len(raw)) not in m) or \
        any(b >= len(raw) - 40 for _, b in spans)
    _check_damaged_read(read_bag(SAMPLE), data, messages, _messages_by_chunk(SAMPLE), spans)


@pytest.mark.parametrize("seed", range(4))
def test_garbage_and_a_damaged_summary_resynchronise_on_the_next_record(tmp_path, seed):
    raw = bytearray(SAMPLE.read_bytes())
    spans = _damage(raw, 100 + seed)
    tail = len(raw) - 200  # the summary and footer: the reader must walk the records
    raw[tail:tail + 150] = bytes(150)
    spans.append((tail, tail + 150))
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(raw))
    data, messages = _read_with_warnings(path)
    _check_damaged_read(read_bag(SAMPLE), data, messages, _messages_by_chunk(SAMPLE), spans)


def test_20_kb_across_a_chunk_boundary_with_the_summary_intact(tmp_path):
    """The case of the bug report: the summary's chunk index says where every other chunk is."""
    chunks = _messages_by_chunk(SAMPLE)
    boundary = chunks[len(chunks) // 2][0]
    raw = bytearray(SAMPLE.read_bytes())
    rng = np.random.default_rng(7)
    raw[boundary - 10_000:boundary + 10_000] = rng.integers(0, 256, 20_000, dtype=np.uint8).tobytes()
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(raw))
    data, messages = _read_with_warnings(path)
    assert not any("truncated" in m for m in messages), messages
    assert f"chunk at byte {boundary} " in " ".join(messages)
    _check_damaged_read(read_bag(SAMPLE), data, messages, chunks, [(boundary - 10_000, boundary + 10_000)])
    full = read_bag(SAMPLE)["limb_states"]
    assert len(data["limb_states"]) > 0.85 * len(full)  # two chunks of 26 at most
    assert data["limb_states"].log_time[-1] == full.log_time[-1]  # the end of the bag is there


def test_a_100_byte_stub_says_it_is_truncated(tmp_path):
    path = _cut(SAMPLE, tmp_path / "stub.mcap", 100)
    with pytest.raises(MissingTopicError, match="truncated at byte"):
        _read_with_warnings(path, ["limb_states"])


def test_identify_names_what_was_lost_and_fails_only_when_nothing_is_left(tmp_path, capsys):
    from compliant_arm_analysis.identify import main

    chunks = _messages_by_chunk(SAMPLE)
    raw = bytearray(SAMPLE.read_bytes())
    lost = chunks[5][0]
    raw[lost + 200:lost + 2200] = bytes(2000)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(raw))
    assert main([str(damaged), "--json"]) == 0
    out = capsys.readouterr()
    assert f"chunk at byte {lost} is corrupt" in out.err and "losing t = " in out.err
    assert json.loads(out.out)["segments"][0]["samples"] > 10_000
    stub = _cut(SAMPLE, tmp_path / "stub.mcap", 100)
    assert main([str(stub)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truncated at byte" in err[0], err
