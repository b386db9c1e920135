"""Bags of known timing for testing and benchmarking `player` (no ROS needed to write them).

`write_timed_bag(path, seconds, rate_hz, topics)` writes sensor_msgs/JointState messages on each
topic at a fixed rate, through the suite's rosbag2 writer, with reliable / volatile offered QoS as
the suite's 1 kHz publishers offer. Message k of every topic carries k in `position[0]` and its
log time in the header stamp, so a receiver can tell exactly which message arrived and when it was
due: due_k = (log_time_k - start) / rate after the player's start.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from compliant_arm_control.joint_state_cdr import encode_joint_state

from .bag_writer import Ros2BagWriter

START_NS = 1_800_000_000_000_000_000  # an arbitrary fixed epoch time, so bags are reproducible
RELIABLE_VOLATILE_QOS = (
    "- history: unknown\n  depth: 0\n  reliability: reliable\n  durability: volatile\n"
    "  deadline:\n    sec: 9223372036\n    nsec: 854775807\n"
    "  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: automatic\n"
    "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n"
    "  avoid_ros_namespace_conventions: false"
)
NAMES = ("limb_1", "limb_2", "limb_3")


def write_timed_bag(path: str | Path, seconds: float, rate_hz: float, topics: Sequence[str],
                    start_ns: int = START_NS) -> int:
    """Write the bag; returns the number of messages. Topics take turns 1 us apart within a period,
    as a recorder receiving several 1 kHz topics would log them."""
    period_ns = int(round(1e9 / rate_hz))
    count = int(round(seconds * rate_hz))
    with Ros2BagWriter(path) as writer:
        for t in topics:
            writer.add_topic(t, "sensor_msgs/msg/JointState", qos_yaml=RELIABLE_VOLATILE_QOS)
        for k in range(count):
            for j, t in enumerate(topics):
                log_ns = start_ns + k * period_ns + j * 1000
                data = encode_joint_state(log_ns, "", NAMES, (float(k), float(j), 0.0), (0.0,) * 3, (0.0,) * 3)
                writer.write(t, data, log_ns, log_ns)
    return count * len(topics)
