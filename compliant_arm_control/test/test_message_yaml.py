"""message_yaml: `ros2 topic echo`'s YAML (rosidl_runtime_py.message_to_yaml's rules) and `hz`'s figures."""
from __future__ import annotations

import yaml
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import String, UInt8MultiArray

from compliant_arm_control.message_yaml import RateMeter, field_of, format_rate, message_to_yaml


def test_pose_stamped_as_ros2_topic_echo_prints_it():
    msg = PoseStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 5
    msg.header.frame_id = "arm_base"
    msg.pose.position.x, msg.pose.orientation.w = 0.5, 1.0
    assert message_to_yaml(msg) == (
        "header:\n  stamp:\n    sec: 12\n    nanosec: 5\n  frame_id: arm_base\n"
        "pose:\n  position:\n    x: 0.5\n    y: 0.0\n    z: 0.0\n"
        "  orientation:\n    x: 0.0\n    y: 0.0\n    z: 0.0\n    w: 1.0\n")


def test_arrays_strings_and_bytes_truncate_with_an_ellipsis():
    msg = JointState(name=["limb_1", "limb_2", "limb_3"], position=[0.5, 0.6, 0.7])
    doc = yaml.safe_load(message_to_yaml(msg, truncate_length=2))
    assert doc["name"] == ["li...", "li...", "..."]  # items are truncated too, as rosidl_runtime_py does
    assert doc["position"] == [0.5, 0.6, "..."]
    assert doc["velocity"] == [] and doc["header"]["frame_id"] == ""
    assert yaml.safe_load(message_to_yaml(String(data="abcdef"), truncate_length=3)) == {"data": "abc..."}
    assert yaml.safe_load(message_to_yaml(msg, truncate_length=None))["position"] == [0.5, 0.6, 0.7]
    raw = UInt8MultiArray(data=b"\x41\x42\x43")
    assert yaml.safe_load(message_to_yaml(raw))["data"] == [65, 66, 67]


def test_no_arr_and_no_str_notes_as_rosidl_runtime_py():
    msg = JointState(name=["limb_1"], position=[0.5, 0.6])
    doc = yaml.safe_load(message_to_yaml(msg, no_arr=True, no_str=True))
    assert doc["position"] == "<sequence type: double, length: 2>"
    assert doc["header"]["frame_id"] == "<string length: <0>>"


def test_flow_style_puts_arrays_inline_and_keeps_mappings_in_block_style_as_ros2cli():
    # rosidl_runtime_py's OrderedDict representer makes block mappings whatever the flow style
    text = message_to_yaml(JointState(name=["limb_1"], position=[0.5, 0.6]), flow_style=True)
    assert "position: [0.5, 0.6]\n" in text and "name: [limb_1]\n" in text and text.startswith("header:\n")


def test_field_paths():
    msg = PoseStamped()
    msg.header.stamp.sec = 7
    assert field_of(msg, "header.stamp.sec") == 7
    assert field_of(msg, "") is msg
    for bad in ("header.nope", "header.stamp.sec.more"):
        try:
            field_of(msg, bad)
        except AttributeError as exc:
            assert bad.split(".")[-1] in str(exc) or "more" in str(exc)
        else:
            raise AssertionError(bad)


def test_rate_meter_reports_once_a_second_of_message_time_like_ros2_topic_hz():
    meter = RateMeter(window=10000)
    reports = []
    for i in range(3001):  # 3 s at 1 kHz, every 10th interval 2 ms instead of 1 ms
        meter.add(i * 1_000_000 + (i // 10) * 1_000_000)
        r = meter.report()
        if r:
            reports.append(r)
    assert len(reports) == 3  # 3.3 s of messages: the first report marks the start, then one per second
    rate, lo, hi, std, n = reports[-1]
    assert (lo, hi) == (0.001, 0.002)
    assert abs(rate - 1e9 / (1.1e6)) < 1e-6
    assert abs(std - 0.0003) < 1e-9  # one interval in ten 1 ms longer: sqrt(0.1 * 0.9) ms
    assert format_rate(reports[-1]).startswith("average rate: 909.091\n\tmin: 0.001s max: 0.002s std dev: 0.00030s")


def test_rate_meter_window_and_time_reset():
    meter = RateMeter(window=5)
    for i in range(100):
        meter.add(i * 10)
    assert len(meter.intervals) == 5
    meter.add(0)  # time ran backwards (a bag loop under sim time): start again
    assert len(meter.intervals) == 0
