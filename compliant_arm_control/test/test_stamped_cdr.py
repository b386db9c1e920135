"""stamped_cdr: the raw PoseStamped / WrenchStamped bytes are, for rclpy, the messages the node used to fill
field by field (same stamp, frame and numbers)."""
import math

from geometry_msgs.msg import PoseStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message

from compliant_arm_control.stamped_cdr import PoseStampedEncoder, WrenchStampedEncoder

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
stamps = st.integers(min_value=-(2**31) * 1_000_000_000, max_value=(2**31 - 1) * 1_000_000_000)
frames = st.sampled_from(["arm_base", "", "a", "robot/arm_base_link"])


def _stamp(msg, stamp_ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)


@settings(max_examples=200, deadline=None)
@given(stamps, frames, finite, finite, st.floats(-10.0, 10.0))
def test_pose_bytes_are_the_filled_message(stamp_ns, frame, x, y, theta):
    expected = PoseStamped()
    expected.header.frame_id = frame
    _stamp(expected, stamp_ns)
    expected.pose.position.x, expected.pose.position.y = x, y
    expected.pose.orientation.z, expected.pose.orientation.w = math.sin(0.5 * theta), math.cos(0.5 * theta)
    data = PoseStampedEncoder(frame)(stamp_ns, x, y, theta)
    assert deserialize_message(data, PoseStamped) == expected


@settings(max_examples=200, deadline=None)
@given(stamps, frames, finite, finite, finite)
def test_wrench_bytes_are_the_filled_message(stamp_ns, frame, fx, fy, mz):
    expected = WrenchStamped()
    expected.header.frame_id = frame
    _stamp(expected, stamp_ns)
    expected.wrench.force.x, expected.wrench.force.y, expected.wrench.torque.z = fx, fy, mz
    data = WrenchStampedEncoder(frame)(stamp_ns, fx, fy, mz)
    assert deserialize_message(data, WrenchStamped) == expected


def test_one_encoder_writes_each_sample_afresh():
    encode = WrenchStampedEncoder("arm_base")
    first = encode(1, 1.0, 2.0, 3.0)
    encode(2_000_000_001, -4.0, 5.0, -6.0)
    again = deserialize_message(encode(1, 1.0, 2.0, 3.0), WrenchStamped)
    assert encode(1, 1.0, 2.0, 3.0) == first
    assert (again.header.stamp.sec, again.header.stamp.nanosec) == (0, 1)
    assert (again.wrench.force.x, again.wrench.force.y, again.wrench.torque.z) == (1.0, 2.0, 3.0)
