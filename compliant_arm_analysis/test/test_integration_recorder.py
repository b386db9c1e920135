"""The `recorder` executable as a separate process: 1 kHz limb states from the test, then SIGINT, SIGTERM
or SIGKILL, and the bag it leaves behind."""
from __future__ import annotations

import signal
import subprocess
import time
import warnings
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from compliant_arm_analysis.bag_reader import BagWarning, read_bag

RATE_HZ = 1000.0


def stop(proc: subprocess.Popen, sig: int, timeout: float = 15.0) -> int:
    proc.send_signal(sig)
    try:
        return proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise


def _log(tmp_path: Path, k: int = 0) -> str:
    return (tmp_path / f"recorder-{k}.log").read_text(errors="replace")


def _publishers(ros_node, proc, tmp_path, *topics):
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    types = {"limb_states": JointState, "ee_wrench": WrenchStamped}
    pubs = {t: ros_node.node.create_publisher(types[t], t, 10) for t in topics}
    ok = ros_node.wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values())
                           or proc.poll() is not None, timeout=30.0)
    assert ok and proc.poll() is None, f"recorder did not subscribe:\n{_log(tmp_path)}"
    return pubs


def publish_at_rate(pubs: dict, count: int, first: int = 0) -> None:
    """`count` messages per publisher at RATE_HZ; message i carries i in position[0] / force.x."""
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    js = JointState(name=["limb_1", "limb_2", "limb_3"])
    wr = WrenchStamped()
    start = time.perf_counter()
    for i in range(first, first + count):
        target = start + (i - first) / RATE_HZ
        while (delay := target - time.perf_counter()) > 0:
            time.sleep(delay * 0.8 if delay > 2e-4 else 0)
        ns = time.time_ns()
        for msg in (js, wr):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        js.position = [float(i), 0.5, 0.25]
        js.velocity = [0.0, 0.0, 0.0]
        js.effort = [1.0, 2.0, 3.0]
        wr.wrench.force.x = float(i)
        for topic, pub in pubs.items():
            pub.publish(js if topic == "limb_states" else wr)


def _wire_size_of_limb_state() -> int:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from compliant_arm_analysis import ros2_schemas
    from compliant_arm_control.cdr import message_size, parse_schema

    name = "sensor_msgs/msg/JointState"
    msg = JointState(name=["limb_1", "limb_2", "limb_3"], position=[0.0] * 3, velocity=[0.0] * 3,
                     effort=[0.0] * 3)
    return message_size(parse_schema(name, ros2_schemas.message_definition(name)), name, serialize_message(msg))


def _read_quietly(path: Path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data = read_bag(path)
    return data, [str(w.message) for w in caught if issubclass(w.category, BagWarning)]


def test_sigint_closes_a_complete_bag_with_every_message(recorder, ros_node, tmp_path):
    out = tmp_path / "run.mcap"
    proc = recorder("-o", str(out), "limb_states")
    pubs = _publishers(ros_node, proc, tmp_path, "limb_states")
    publish_at_rate(pubs, 2000)
    time.sleep(0.5)
    assert stop(proc, signal.SIGINT) == 0, _log(tmp_path)
    data, problems = _read_quietly(out)
    assert problems == []
    ls = data["limb_states"]
    np.testing.assert_array_equal(ls.position[:, 0], np.arange(2000))
    np.testing.assert_array_equal(ls.publish_time, ls["header.stamp.sec"].astype(np.int64) * 10**9
                                  + ls["header.stamp.nanosec"])
    assert (ls.log_time >= ls.publish_time).all()
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 2000
    assert "/limb_states: 2000" in _log(tmp_path)


def test_sigkill_loses_at_most_the_open_chunk(recorder, ros_node, tmp_path):
    chunk_size = 32 * 1024
    out = tmp_path / "killed.mcap"
    proc = recorder("-o", str(out), "--chunk-size", str(chunk_size), "--flush-interval", "1.0", "limb_states")
    pubs = _publishers(ros_node, proc, tmp_path, "limb_states")
    publish_at_rate(pubs, 300)
    time.sleep(2.5)  # longer than the flush interval: these must be on disk
    publish_at_rate(pubs, 1700, first=300)
    proc.send_signal(signal.SIGKILL)
    proc.wait(10)
    data, problems = _read_quietly(out)
    assert any("truncated" in p for p in problems)
    recorded = data["limb_states"].position[:, 0]
    np.testing.assert_array_equal(recorded, np.arange(len(recorded)))  # a prefix, no holes
    assert len(recorded) >= 300
    in_flight = 50
    record_size = 31 + _wire_size_of_limb_state()
    assert 2000 - len(recorded) <= chunk_size // record_size + 1 + in_flight


def test_sigterm_closes_a_split_bag_directory_of_the_default_topics(recorder, ros_node, tmp_path):
    out = tmp_path / "session"
    proc = recorder("-o", str(out), "-b", "20000", "--chunk-size", "4096")
    pubs = _publishers(ros_node, proc, tmp_path, "limb_states", "ee_wrench")
    publish_at_rate(pubs, 1000)
    time.sleep(0.5)
    assert stop(proc, signal.SIGTERM) == 0, _log(tmp_path)
    files = sorted(out.glob("session_*.mcap"))
    assert len(files) > 1 and (out / "metadata.yaml").exists()
    data, problems = _read_quietly(out)
    assert problems == []
    np.testing.assert_array_equal(data["limb_states"].position[:, 0], np.arange(1000))
    np.testing.assert_array_equal(data["ee_wrench"].force[:, 0], np.arange(1000))
    assert "/parameter_events" in data  # a default topic the recorder itself publishes on
