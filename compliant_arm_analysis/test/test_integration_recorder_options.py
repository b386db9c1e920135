"""What the `recorder` executable's options do, checked in the bag it writes: -d splits by duration,
-a records every topic including one that appears later, --topics records exactly those, --compression
sets the chunks' compression, and the subscription QoS follows the publishers' (rosbag2's adaptation)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from compliant_arm_analysis import ros2_schemas

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 1000.0
BASE_NS = 1_700_000_000_000_000_000  # header stamps are fixed (BASE_NS + i ms): runs give identical bytes


def start_recorder(domain_id: int, log_path: Path, *args: str) -> subprocess.Popen:
    """`recorder ARGS` in its own process on the test's domain (stdout+stderr to log_path)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_STATIC_PEERS="", PYTHONUNBUFFERED="1",
               PYTHONPATH=os.pathsep.join([str(PACKAGE_ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("ROS_LOCALHOST_ONLY", None)
    with open(log_path, "wb") as log:
        return subprocess.Popen([sys.executable, "-m", "compliant_arm_analysis.recorder_node", *args],
                                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                start_new_session=True)


@pytest.fixture
def recorder(ros_domain, tmp_path):
    procs = []

    def start(*args: str) -> subprocess.Popen:
        proc = start_recorder(ros_domain, tmp_path / f"recorder-{len(procs)}.log", *args)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def log_of(tmp_path: Path, k: int = 0) -> str:
    return (tmp_path / f"recorder-{k}.log").read_text(errors="replace")


def stop(proc: subprocess.Popen, tmp_path: Path, k: int = 0) -> None:
    proc.send_signal(signal.SIGINT)
    assert proc.wait(15) == 0, log_of(tmp_path, k)


def publisher(ros_node, topic: str, qos=10):
    from sensor_msgs.msg import JointState

    return ros_node.node.create_publisher(JointState, topic, qos)


def wait_subscribed(ros_node, procs, tmp_path, pubs, count: int = 1) -> None:
    ok = ros_node.wait_for(lambda: all(p.get_subscription_count() >= count for p in pubs)
                           or any(proc.poll() is not None for proc in procs), timeout=30.0)
    assert ok and all(proc.poll() is None for proc in procs), f"recorder did not subscribe:\n{log_of(tmp_path)}"


def joint_state(i: int):
    from sensor_msgs.msg import JointState

    msg = JointState(name=["limb_1", "limb_2", "limb_3"], position=[float(i), 0.5, 0.25],
                     velocity=[0.0, 0.0, 0.0], effort=[1.0, 2.0, 3.0])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(BASE_NS + i * 1_000_000, 1_000_000_000)
    return msg


def publish_at_rate(pubs, count: int, first: int = 0) -> None:
    """`count` messages on every publisher at RATE_HZ; message i carries i in position[0]."""
    start = time.perf_counter()
    for i in range(first, first + count):
        target = start + (i - first) / RATE_HZ
        while (delay := target - time.perf_counter()) > 0:
            time.sleep(delay * 0.8 if delay > 2e-4 else 0)
        msg = joint_state(i)
        for pub in pubs:
            pub.publish(msg)


def read_messages(path: Path) -> dict[str, list]:
    """topic -> [(log_time, publish_time, data bytes)] of one MCAP file, read with the mcap library."""
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, message.publish_time, bytes(message.data)))
    return out


def indices(records) -> np.ndarray:
    """position[0] of each JointState record: the publisher's message number."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState

    return np.array([deserialize_message(data, JointState).position[0] for _, _, data in records])


def channels(path: Path) -> dict:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: c for c in summary.channels.values()}


def test_max_bag_duration_splits_into_files_of_that_span_losing_nothing(recorder, ros_node, tmp_path):
    out = tmp_path / "split"
    proc = recorder("-o", str(out), "-d", "1.0", "--chunk-size", "8192", "/split_states")
    pub = publisher(ros_node, "/split_states")
    wait_subscribed(ros_node, [proc], tmp_path, [pub])
    publish_at_rate([pub], 3500)  # 3.5 s
    time.sleep(0.5)
    stop(proc, tmp_path)
    files = sorted(out.glob("split_*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))
    assert len(files) == 4, files  # 3.5 s of messages in files of < 1 s each
    spans = []
    records = []
    for path in files:
        got = read_messages(path).get("/split_states", [])
        assert got, f"{path.name} has no /split_states message"
        log_times = np.array([r[0] for r in got])
        spans.append((log_times.min(), log_times.max()))
        records += got
    for k, (first, last) in enumerate(spans):
        assert last - first < 1_000_000_000, f"file {k} spans {(last - first) * 1e-9:.3f} s, more than -d 1.0"
        if k < len(spans) - 1:  # a file that was split off is full: it spans almost the whole second
            assert last - first > 900_000_000, f"file {k} spans only {(last - first) * 1e-9:.3f} s"
        if k:
            assert first >= spans[k - 1][0] + 1_000_000_000  # split when the span reached 1 s
            assert first - spans[k - 1][1] < 100_000_000  # continuous at 1 kHz: no gap at a split
    np.testing.assert_array_equal(indices(records), np.arange(3500))  # none lost or repeated across splits
    metadata = (out / "metadata.yaml").read_text()
    for path in files:
        assert path.name in metadata


def test_all_records_every_topic_including_one_that_appears_after_start(recorder, ros_node, tmp_path):
    out = tmp_path / "all.mcap"
    proc = recorder("-o", str(out), "-a")
    early = publisher(ros_node, "/early_states")
    wait_subscribed(ros_node, [proc], tmp_path, [early])
    publish_at_rate([early], 300)
    late = publisher(ros_node, "/late_states")  # a topic the recorder has not seen before
    wait_subscribed(ros_node, [proc], tmp_path, [late])
    publish_at_rate([early, late], 300, first=300)
    time.sleep(0.5)
    stop(proc, tmp_path)
    got = read_messages(out)
    np.testing.assert_array_equal(indices(got["/early_states"]), np.arange(600))
    np.testing.assert_array_equal(indices(got["/late_states"]), np.arange(300, 600))
    # -a means every topic: the test node's and the recorder's own graph topics as well
    assert {"/parameter_events", "/rosout"} <= set(channels(out))


def test_topics_records_exactly_the_listed_ones(recorder, ros_node, tmp_path):
    out = tmp_path / "listed.mcap"
    proc = recorder("-o", str(out), "--topics", "/wanted_a", "/wanted_b")
    pubs = [publisher(ros_node, t) for t in ("/wanted_a", "/wanted_b")]
    other = publisher(ros_node, "/not_wanted")
    wait_subscribed(ros_node, [proc], tmp_path, pubs)
    publish_at_rate([*pubs, other], 200)
    time.sleep(0.5)
    assert other.get_subscription_count() == 0  # offered all along, never subscribed
    stop(proc, tmp_path)
    assert set(channels(out)) == {"/wanted_a", "/wanted_b"}
    got = read_messages(out)
    for topic in ("/wanted_a", "/wanted_b"):
        np.testing.assert_array_equal(indices(got[topic]), np.arange(200))


def test_compression_sets_every_chunks_compression_and_the_messages_are_identical(recorder, ros_node, tmp_path):
    kinds = {"zstd": "zstd", "lz4": "lz4", "none": ""}  # MCAP writes "" for uncompressed chunks
    procs = [recorder("-o", str(tmp_path / f"{kind}.mcap"), "--compression", kind, "--chunk-size", "4096",
                      "/comp_states") for kind in kinds]
    pub = publisher(ros_node, "/comp_states")
    wait_subscribed(ros_node, procs, tmp_path, [pub], count=len(procs))
    publish_at_rate([pub], 1000)
    time.sleep(0.5)
    for k, proc in enumerate(procs):
        stop(proc, tmp_path, k)
    payloads = {}
    for kind, written in kinds.items():
        path = tmp_path / f"{kind}.mcap"
        with open(path, "rb") as f:
            chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
        assert len(chunks) > 5, f"{kind}: {len(chunks)} chunks"  # 1000 messages of ~100 B in 4 KiB chunks
        assert {c.compression for c in chunks} == {written}, kind
        if kind != "none":  # compression did something: the stored chunk is smaller than its content
            assert sum(len(c.data) for c in chunks) < sum(c.uncompressed_size for c in chunks)
        records = read_messages(path)["/comp_states"]
        np.testing.assert_array_equal(indices(records), np.arange(1000))
        payloads[kind] = [(publish, data) for _, publish, data in records]
    assert payloads["lz4"] == payloads["zstd"] == payloads["none"]
    assert payloads["none"][0][0] == BASE_NS  # publish_time is the header stamp


def test_qos_follows_the_publisher_best_effort_or_reliable(recorder, ros_node, tmp_path):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    out = tmp_path / "qos.mcap"
    proc = recorder("-o", str(out), "/be_states", "/rel_states")
    best_effort = publisher(ros_node, "/be_states", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    reliable = publisher(ros_node, "/rel_states", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    wait_subscribed(ros_node, [proc], tmp_path, [best_effort, reliable])
    requested = {t: [s.qos_profile.reliability for s in ros_node.node.get_subscriptions_info_by_topic(t)]
                 for t in ("/be_states", "/rel_states")}
    # the recorder asks for what is offered (a reliable request would not match a best-effort offer)
    assert requested == {"/be_states": [ReliabilityPolicy.BEST_EFFORT], "/rel_states": [ReliabilityPolicy.RELIABLE]}
    publish_at_rate([best_effort, reliable], 500)
    time.sleep(0.5)
    stop(proc, tmp_path)
    chans = channels(out)
    offered = {t: ros2_schemas.parse_offered_qos(chans[t].metadata["offered_qos_profiles"]) for t in chans}
    assert [q["reliability"] for q in offered["/be_states"]] == ["best_effort"]
    assert [q["reliability"] for q in offered["/rel_states"]] == ["reliable"]
    got = read_messages(out)
    np.testing.assert_array_equal(indices(got["/rel_states"]), np.arange(500))
    be = indices(got["/be_states"])
    # best effort may drop on a loaded machine, but what arrives is in order and most of it arrives
    assert len(be) >= 450 and (np.diff(be) > 0).all() and set(be) <= set(range(500))
