"""The third round of the 1 kHz loop's fast paths, each against the general code it stands for, on any
input: safety.clamp_and_limit as clamp_to_stroke then limit_speed (the same floats and flags, NaN and
infinities included); one JointStateDecoder over a stream of mixed layouts as decoding each message
afresh; the one-call stamped encoders as cdr.encode_message of the filled fields, byte for byte."""
import math

from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from compliant_arm_control.cdr import encode_message, parse_schema
from compliant_arm_control.joint_state_cdr import JointStateDecoder, decode_joint_state
from compliant_arm_control.safety import clamp_and_limit, clamp_to_stroke, limit_speed
from compliant_arm_control.stamped_cdr import (
    POSE_STAMPED,
    POSE_STAMPED_SCHEMA,
    WRENCH_STAMPED,
    WRENCH_STAMPED_SCHEMA,
    PoseStampedEncoder,
    WrenchStampedEncoder,
)

STROKE = (-0.02, 0.02)
edge = st.sampled_from([math.nan, math.inf, -math.inf, 0.02, -0.02, 0.0, -0.0, 0.020000000000000004])
setpoint = st.one_of(st.floats(-0.03, 0.03), edge)


def _same(a, b) -> bool:
    """Equal lists of floats, NaN equal to NaN, 0.0 told from -0.0."""
    return len(a) == len(b) and all(
        (math.isnan(x) and math.isnan(y)) or (x == y and math.copysign(1.0, x) == math.copysign(1.0, y))
        for x, y in zip(a, b, strict=True))


@settings(max_examples=1000, deadline=None)
@given(st.lists(setpoint, min_size=3, max_size=3), st.lists(setpoint, min_size=3, max_size=3),
       st.one_of(st.floats(0.0, 0.01), st.sampled_from([0.0, 1e-6, math.inf, math.nan])))
def test_clamp_and_limit_is_the_two_clamps(law, previous, max_step):
    r, stroke_hit, speed_hit = clamp_and_limit(law, previous, *STROKE, max_step)
    clamped, expected_stroke = clamp_to_stroke(law, *STROKE)
    expected, expected_speed = limit_speed(clamped, previous, max_step)
    assert _same(r, expected)
    assert stroke_hit == expected_stroke and speed_hit == expected_speed
    assert type(r) is list and type(stroke_hit) is list and type(speed_hit) is list


def _joint_state(names, position, velocity, effort, sec, frame):
    msg = JointState()
    msg.header.stamp.sec, msg.header.frame_id = sec, frame
    msg.name, msg.position, msg.velocity, msg.effort = list(names), position, velocity, effort
    return serialize_message(msg)


_floats = st.lists(st.floats(width=64), max_size=4)
_message = st.builds(
    _joint_state, st.one_of(st.just(("limb_1", "limb_2", "limb_3")), st.lists(st.sampled_from(["a", "bc", ""]),
                                                                             max_size=3)),
    _floats, _floats, _floats, st.integers(0, 2**31 - 1), st.sampled_from(["", "arm_base", "x"]))


@settings(max_examples=300, deadline=None)
@given(st.lists(_message, min_size=1, max_size=12))
def test_one_decoder_over_any_stream_reads_each_message_as_decoding_it_afresh(stream):
    decode = JointStateDecoder()
    for data in stream:
        got, expected = decode(data), decode_joint_state(data)
        assert got.stamp_ns == expected.stamp_ns and got.frame_id == expected.frame_id
        assert got.name == expected.name
        for a, b in zip(got[3:], expected[3:], strict=True):
            assert _same(a, b)
        assert type(got) is type(expected)


stamps = st.integers(min_value=-(2**31) * 1_000_000_000, max_value=(2**31 - 1) * 1_000_000_000)
frames = st.sampled_from(["arm_base", "", "a", "robot/arm_base_link"])
numbers = st.floats(width=64)


@settings(max_examples=300, deadline=None)
@given(stamps, frames, numbers, numbers, st.floats(width=64, allow_infinity=False), numbers, numbers, numbers)
def test_stamped_encoders_write_what_encode_message_writes(stamp_ns, frame, a, b, c, fx, fy, mz):
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    header = {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame}
    pose = {"header": header, "pose": {"position": {"x": a, "y": b, "z": 0.0},
                                       "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * c),
                                                       "w": math.cos(0.5 * c)}}}
    wrench = {"header": header, "wrench": {"force": {"x": fx, "y": fy, "z": 0.0},
                                           "torque": {"x": 0.0, "y": 0.0, "z": mz}}}
    assert PoseStampedEncoder(frame)(stamp_ns, a, b, c) == encode_message(
        parse_schema(POSE_STAMPED, POSE_STAMPED_SCHEMA), POSE_STAMPED, pose)
    assert WrenchStampedEncoder(frame)(stamp_ns, fx, fy, mz) == encode_message(
        parse_schema(WRENCH_STAMPED, WRENCH_STAMPED_SCHEMA), WRENCH_STAMPED, wrench)
