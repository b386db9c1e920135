"""Bag decode speed: read_bag vs mcap_ros2 (DecoderFactory) vs rosbags on the same 200k JointState bag.

The bag is written by Ros2BagWriter from rclpy-serialized messages (3 joints, 1 kHz, zstd chunks of
256 KiB, as the recorder writes them). Each reader turns every message into arrays of position,
velocity and effort; the rates and our speed-up over each baseline are printed, measured in this run.
Targets: >= 30x mcap_ros2 and >= 1 M limb-state messages/s.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from compliant_arm_analysis import ros2_schemas
from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter
from compliant_arm_control.cdr import message_size, parse_schema

TYPE = "sensor_msgs/msg/JointState"
TOPIC = "/limb_states"


def make_bag(path: Path, count: int) -> None:
    """`count` limb states at 1 kHz, serialized by rclpy (trimmed to the bytes a publisher sends)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    defs = parse_schema(TYPE, ros2_schemas.message_definition(TYPE))
    rng = np.random.default_rng(1)
    values = rng.normal(size=(count, 9))
    msg = JointState(name=["limb_1", "limb_2", "limb_3"])
    msg.header.frame_id = "arm_base"
    t0 = 1_700_000_000_000_000_000
    size = None  # every message has the same layout, hence the same wire size
    with Ros2BagWriter(path) as writer:
        writer.add_topic(TOPIC, TYPE)
        for i in range(count):
            ns = t0 + i * 1_000_000
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.position, msg.velocity, msg.effort = (values[i, 0:3].tolist(), values[i, 3:6].tolist(),
                                                      values[i, 6:9].tolist())
            data = serialize_message(msg)
            size = size or message_size(defs, TYPE, data)
            writer.write(TOPIC, data[:size], ns + 50_000, ns)


def ours(path: Path) -> np.ndarray:
    d = read_bag(path, [TOPIC])[TOPIC]
    return np.hstack([d.position, d.velocity, d.effort])


def with_mcap_ros2(path: Path, limit: int) -> np.ndarray:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    rows = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=[TOPIC]):
            rows.append((*m.position, *m.velocity, *m.effort))
            if len(rows) >= limit:
                break
    return np.array(rows)


def with_rosbags(path: Path, limit: int) -> np.ndarray:
    from rosbags.highlevel import AnyReader

    rows = []
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC]
        for conn, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            rows.append(np.concatenate([m.position, m.velocity, m.effort]))
            if len(rows) >= limit:
                break
    return np.array(rows)


def _timed(fn, *args, repeat: int = 1) -> tuple[float, np.ndarray]:
    best, result = float("inf"), None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn(*args)
        best = min(best, time.perf_counter() - t)
    return best, result


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Write the bag, time the three readers on it, print rates and ratios; returns them."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=200_000, help="messages in the bag (default 200000)")
    parser.add_argument("--baseline-messages", type=int, default=0,
                        help="decode only this many with the baselines (default: all)")
    args = parser.parse_args(argv)
    n = args.messages
    limit = args.baseline_messages or n
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "limb_states.mcap"
        t = time.perf_counter()
        make_bag(path, n)
        print(f"bag: {n} JointState messages, {path.stat().st_size / 1e6:.1f} MB, written in "
              f"{time.perf_counter() - t:.1f} s")
        t_ours, a = _timed(ours, path, repeat=3)
        t_mcap, b = _timed(with_mcap_ros2, path, limit)
        t_rosbags, c = _timed(with_rosbags, path, limit)
    if not (np.array_equal(a[:len(b)], b) and np.array_equal(a[:len(c)], c)):
        raise SystemExit("bench_bag_decode: the readers disagree on the decoded values")
    rates = {"ours": n / t_ours, "mcap_ros2": len(b) / t_mcap, "rosbags": len(c) / t_rosbags}
    print(f"{'reader':<12} {'msgs/s':>12}")
    for name, rate in rates.items():
        print(f"{name:<12} {rate:>12,.0f}")
    result = {
        "ours_msgs_per_s": rates["ours"],
        "mcap_ros2_msgs_per_s": rates["mcap_ros2"],
        "rosbags_msgs_per_s": rates["rosbags"],
        "ratio_vs_mcap_ros2": rates["ours"] / rates["mcap_ros2"],
        "ratio_vs_rosbags": rates["ours"] / rates["rosbags"],
    }
    print(f"ours / mcap_ros2 = {result['ratio_vs_mcap_ros2']:.0f}x (target >= 30x: "
          f"{'met' if result['ratio_vs_mcap_ros2'] >= 30 else 'MISSED'})")
    print(f"ours / rosbags   = {result['ratio_vs_rosbags']:.0f}x")
    print(f"ours >= 1 M msgs/s: {'met' if rates['ours'] >= 1e6 else 'MISSED'}")
    return result


if __name__ == "__main__":
    main()
