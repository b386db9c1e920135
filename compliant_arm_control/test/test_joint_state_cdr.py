"""joint_state_cdr: every field as rclpy serialises it, the fast path equal to the full decode, bad bytes
refused; encoded bytes read back by rclpy as the message they encode."""
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from compliant_arm_control.joint_state_cdr import (
    JointStateDecodeError,
    JointStateDecoder,
    JointStateEncoder,
    decode_joint_state,
    encode_joint_state,
)


def _message(sec=12, nanosec=345, frame="arm_base", names=("limb_1", "limb_2", "limb_3"),
             position=(0.508, 0.718, 0.508), velocity=(0.001, -0.002, 0.0), effort=(1.5, -2.25, 3.0)):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nanosec, frame
    msg.name, msg.position, msg.velocity, msg.effort = list(names), list(position), list(velocity), list(effort)
    return msg


LAYOUTS = [
    {},
    {"frame": "", "names": (), "position": (), "velocity": (), "effort": ()},  # an empty JointState
    {"sec": -3, "nanosec": 999_999_999},  # a stamp before the epoch
    {"velocity": ()},  # the driver's encoders without a velocity
    {"names": ("a", "longer_joint_name", "c", "d"), "position": (1.0, 2.0, 3.0, 4.0), "effort": (5.0,)},
]


@pytest.mark.parametrize("fields", LAYOUTS)
def test_decode_matches_what_rclpy_serialised(fields):
    msg = _message(**fields)
    sample = decode_joint_state(serialize_message(msg))
    assert sample.stamp_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    assert sample.frame_id == msg.header.frame_id
    assert list(sample.name) == list(msg.name)
    assert list(sample.position) == list(msg.position)
    assert list(sample.velocity) == list(msg.velocity)
    assert list(sample.effort) == list(msg.effort)


def test_fast_path_reads_each_new_sample_and_falls_back_when_the_layout_changes():
    decode = JointStateDecoder()
    stream = [_message(sec=s, position=(0.1 * s, 0.2, 0.3)) for s in range(5)]
    stream.append(_message(names=("limb_1", "limb_2")))  # other names: another layout
    stream.append(_message(velocity=()))  # other lengths
    stream.append(_message(sec=99, effort=(7.0, 8.0, 9.0)))  # the first layout again
    for msg in stream:
        data = serialize_message(msg)
        assert decode(data) == decode_joint_state(data)


def test_fast_path_ignores_the_alignment_padding():
    """The serializer leaves padding uninitialised; other padding bytes must neither miss the cache
    nor change a value."""
    decode = JointStateDecoder()
    data = bytearray(serialize_message(_message(frame="ab")))  # 'ab\0' + 1 byte of padding at 19
    first = decode(bytes(data))
    layout = decode._layout
    data[19] ^= 0xFF
    assert layout.matches(bytes(data))
    assert decode(bytes(data)) == first


def test_truncated_and_corrupt_bytes_are_refused_with_a_reason():
    data = serialize_message(_message())
    with pytest.raises(JointStateDecodeError, match="implausible|message ends at byte"):
        decode_joint_state(data[:-30])
    with pytest.raises(JointStateDecodeError, match="sequence length 3 at byte .* is implausible"):
        decode_joint_state(data[:-12])
    with pytest.raises(JointStateDecodeError, match="not a CDR message"):
        decode_joint_state(b"\x00\x01")
    corrupt = bytearray(data)
    corrupt[28:32] = struct.pack("<I", 1 << 30)  # the number of names (after "arm_base\0" and padding)
    with pytest.raises(JointStateDecodeError, match="implausible"):
        decode_joint_state(bytes(corrupt))
    decode = JointStateDecoder()
    decode(data)
    with pytest.raises(JointStateDecodeError):
        decode(data[:-30])  # the fast path does not hide a short message


def _same_message(a, b) -> bool:
    return (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id, list(a.name), list(a.position),
            list(a.velocity), list(a.effort)) == (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id,
                                                  list(b.name), list(b.position), list(b.velocity), list(b.effort))


@pytest.mark.parametrize("fields", LAYOUTS)
def test_encoded_bytes_are_the_message_for_rclpy_and_the_decoder(fields):
    msg = _message(**fields)
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    data = encode_joint_state(stamp, msg.header.frame_id, msg.name, msg.position, msg.velocity, msg.effort)
    assert _same_message(deserialize_message(data, JointState), msg)
    assert decode_joint_state(data) == decode_joint_state(serialize_message(msg))


def test_stream_encoder_writes_each_sample_into_its_layout():
    names = ("limb_1", "limb_2", "limb_3")
    encode = JointStateEncoder(names, "arm_base", lengths=(3, 3, 3))
    for i, stamp in enumerate([0, 1_000_000, 1_797_444_368_341_592_374, -5]):
        values = [(0.1 * i + j, -0.2 * i * j, 1e3 * i - j) for j in range(3)]
        msg = deserialize_message(encode(stamp, *values), JointState)
        assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(stamp, 1_000_000_000)
        assert msg.header.frame_id == "arm_base" and list(msg.name) == list(names)
        assert [list(msg.position), list(msg.velocity), list(msg.effort)] == [list(v) for v in values]

    positions_only = JointStateEncoder(names, lengths=(3, 0, 0))
    msg = deserialize_message(positions_only(42, (0.5, 0.25, 0.125)), JointState)
    assert list(msg.position) == [0.5, 0.25, 0.125] and list(msg.velocity) == [] == list(msg.effort)
    with pytest.raises(ValueError, match="arrays of 2, 0, 0 values for a layout of 3, 0, 0"):
        positions_only(42, (0.5, 0.25))


_names = st.lists(st.text(st.characters(min_codepoint=33, max_codepoint=126), max_size=12), max_size=4)
_arrays = st.lists(st.floats(allow_nan=False, width=64), max_size=4)


@settings(max_examples=300, deadline=None)
@given(st.integers(-(2**31) * 10**9, (2**31 - 1) * 10**9), st.text(max_size=9), _names, _arrays, _arrays, _arrays)
def test_stream_encoder_writes_what_the_generic_encoder_writes(stamp, frame, names, position, velocity, effort):
    """The one-struct stream encoder against encode_joint_state, byte for byte, on any layout."""
    encode = JointStateEncoder(names, frame, lengths=(len(position), len(velocity), len(effort)))
    encode(0, [1.0] * len(position), [2.0] * len(velocity), [3.0] * len(effort))  # a sample before
    data = encode(stamp, position, velocity, effort)
    assert data == encode_joint_state(stamp, frame, names, position, velocity, effort)
    assert JointStateDecoder()(data) == decode_joint_state(data)
