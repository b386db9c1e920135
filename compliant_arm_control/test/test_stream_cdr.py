"""stream_cdr: the plain readers of the streamed messages give, for any message rclpy serializes, exactly the
fields rclpy's deserializer gives; for any other bytes they either agree with rclpy or leave the bytes
to it (None), so what is read or refused, and its words, stay rclpy's."""
import struct

from geometry_msgs.msg import PoseStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from compliant_arm_control import stream_cdr
from compliant_arm_msgs.msg import CartesianStiffness

doubles = st.floats(width=64)  # NaN and infinities too: the checks refuse them, the readers must carry them
sec = st.integers(min_value=-(2**31), max_value=2**31 - 1)
nanosec = st.integers(min_value=0, max_value=2**32 - 1)
frames = st.one_of(st.sampled_from(["arm_base", "", "world"]), st.text(max_size=12))
READERS = {
    CartesianStiffness: (stream_cdr.read_stiffness_command, stream_cdr.stiffness_command_of),
    PoseStamped: (stream_cdr.read_pose_target, stream_cdr.pose_target_of),
    WrenchStamped: (stream_cdr.read_wrench_target, stream_cdr.wrench_target_of),
}


def _bits(fields) -> tuple:
    """Fields with every float as its bytes (NaN == NaN, -0.0 != 0.0): 'the same' means bit for bit."""
    def plain(v):
        if isinstance(v, float):
            return struct.pack("<d", v)
        if isinstance(v, tuple):
            return tuple(plain(x) for x in v)
        return v
    return tuple(plain(v) for v in fields)


def _header(msg, frame, s, ns):
    msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = frame, s, ns
    return msg


@st.composite
def stiffness_commands(draw):
    msg = _header(CartesianStiffness(), draw(frames), draw(sec), draw(nanosec))
    msg.stiffness = draw(st.lists(doubles, min_size=9, max_size=9))
    msg.preload_wrench = draw(st.lists(doubles, min_size=3, max_size=3))
    msg.home_pose = draw(st.lists(doubles, min_size=3, max_size=3))
    msg.damping = draw(st.lists(doubles, max_size=12))  # none (the common K-only command) or any count
    return msg


@st.composite
def pose_targets(draw):
    msg = _header(PoseStamped(), draw(frames), draw(sec), draw(nanosec))
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = draw(st.lists(doubles, min_size=7, max_size=7))
    return msg


@st.composite
def wrench_targets(draw):
    msg = _header(WrenchStamped(), draw(frames), draw(sec), draw(nanosec))
    f, m = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, m.x, m.y, m.z = draw(st.lists(doubles, min_size=6, max_size=6))
    return msg


messages = st.one_of(stiffness_commands(), pose_targets(), wrench_targets())


@settings(max_examples=400, deadline=None)
@given(messages)
def test_a_serialized_message_reads_as_rclpy_reads_it(msg):
    read, fields_of = READERS[type(msg)]
    data = serialize_message(msg)
    expected = fields_of(deserialize_message(data, type(msg)))
    got = read(data)
    assert got is not None, "a message rclpy wrote is the common case unless its frame has a NUL"
    assert _bits(got) == _bits(expected)
    assert got.stamp_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def _rclpy_reads(data, kind):
    try:
        return READERS[kind][1](deserialize_message(data, kind))
    except Exception:  # noqa: BLE001 - rclpy raises its own types; refused is all this needs
        return None


@settings(max_examples=400, deadline=None)
@given(messages, st.data())
def test_damaged_bytes_are_read_as_rclpy_reads_them_or_left_to_it(msg, data):
    """Cut, extended or with bytes changed (lengths, padding, encapsulation): the reader's answer, when it
    gives one, is rclpy's; rclpy refusing means the reader gave none."""
    raw = bytearray(serialize_message(msg))
    for _ in range(data.draw(st.integers(0, 4))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(raw) + 16))
    raw = bytes(raw[:cut]) + bytes(max(0, cut - len(raw)))
    got = READERS[type(msg)][0](raw)
    if got is not None:
        expected = _rclpy_reads(raw, type(msg))
        assert expected is not None and _bits(got) == _bits(expected)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200), st.sampled_from(list(READERS)))
def test_arbitrary_bytes_are_read_as_rclpy_reads_them_or_left_to_it(raw, kind):
    got = READERS[kind][0](raw)
    if got is not None:
        expected = _rclpy_reads(raw, kind)
        assert expected is not None and _bits(got) == _bits(expected)


def test_the_cases_left_to_rclpy():
    msg = _header(PoseStamped(), "arm_base", 1, 2)
    data = serialize_message(msg)
    assert stream_cdr.read_pose_target(b"") is None
    assert stream_cdr.read_pose_target(b"\x00\x00" + data[2:]) is None  # big-endian encapsulation
    assert stream_cdr.read_pose_target(data[:-1]) is None  # cut short
    bad_utf8 = data.replace(b"arm_base", b"arm\xffbase")
    assert stream_cdr.read_pose_target(bad_utf8) is None  # rclpy replaces it: its reading stands
    assert stream_cdr.read_pose_target(data.replace(b"arm_base", b"arm\x00base")) is None  # rclpy cuts at NUL
    assert stream_cdr.read_pose_target(data) == stream_cdr.PoseTarget("arm_base", 1_000_000_002, (0.0, 0.0, 0.0),
                                                                      (0.0, 0.0, 0.0, 1.0))


def test_a_stiffness_command_with_damping():
    msg = _header(CartesianStiffness(), "arm_base", 3, 4)
    msg.stiffness = [float(i) for i in range(9)]
    msg.damping = [0.5 * i for i in range(9)]
    got = stream_cdr.read_stiffness_command(serialize_message(msg))
    assert got.stiffness == tuple(float(i) for i in range(9))
    assert got.damping == tuple(0.5 * i for i in range(9))
    assert got.home_pose == (0.0, 0.0, 0.0) and got.stamp_ns == 3_000_000_004
