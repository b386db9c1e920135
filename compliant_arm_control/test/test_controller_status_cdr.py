"""controller_status_cdr / message_encoder: the raw ControllerStatus bytes stiffness_controller publishes are,
for rclpy, the message the node used to build field by field (the snapshot's fields, then the stream
fields TargetStreamInputs.fill_status sets), on random snapshots; the compiled encoder writes the bytes
of cdr.encode_message; the definition is the installed ControllerStatus.msg."""
import struct
from types import SimpleNamespace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message

from compliant_arm_analysis.ros2_schemas import find_interface_file
from compliant_arm_control.cdr import CdrError, encode_message, parse_msg_text, parse_schema
from compliant_arm_control.controller_core import ControllerSnapshot
from compliant_arm_control.controller_status_cdr import (
    CONTROLLER_STATUS,
    CONTROLLER_STATUS_SCHEMA,
    SNAPSHOT_FIELDS,
    ControllerStatusEncoder,
)
from compliant_arm_control.message_encoder import MessageEncoder
from compliant_arm_control.ros.target_stream_inputs import TargetStreamInputs
from compliant_arm_control.stiffness_controller_node import _StreamFields
from compliant_arm_control.target_streams import STREAMS
from compliant_arm_msgs.msg import ControllerStatus

DEFS = parse_schema(CONTROLLER_STATUS, CONTROLLER_STATUS_SCHEMA)
floats = st.floats(width=64)  # NaN and the infinities too: the status reports them (no sample yet, singular)
texts = st.text(max_size=40)
counts = st.integers(min_value=0, max_value=2**64 - 1)
stamps = st.integers(min_value=0, max_value=(2**31 - 1) * 1_000_000_000 + 999_999_999)


def _floats(n):
    return st.lists(floats, min_size=n, max_size=n)


def _bools(n):
    return st.lists(st.booleans(), min_size=n, max_size=n)


snapshots = st.builds(
    ControllerSnapshot,
    mode=st.one_of(st.sampled_from(["cartesian_stiffness", "force", "single_limb", "passive", "hold"]), texts),
    target_stiffness=_floats(9), applied_stiffness=_floats(9), joint_stiffness=_floats(9),
    actuator_setpoints=_floats(3), limb_lengths=_floats(3), limb_forces=_floats(3), condition_number=floats,
    stroke_saturated=_bools(3), speed_saturated=_bools(3), input_stale=st.booleans(), cycles=counts,
    dropped_inputs=counts, fault=texts, level=st.integers(0, 2), target_damping=_floats(9),
)
stream_states = st.fixed_dictionaries({
    "equilibrium_pose": _floats(3), "target_pose": _floats(3), "preload_wrench": _floats(3),
    "target_wrench": _floats(3),
    "streams": st.fixed_dictionaries({topic: st.tuples(counts, counts, texts) for topic in STREAMS}),
    "superseded": st.fixed_dictionaries({topic: counts for topic in STREAMS}),
})


def _stream_inputs(state):
    """What TargetStreamInputs.fill_status reads: its core's stream_status() and its coalescer."""
    status = {k: v for k, v in state.items() if k != "superseded"}
    return SimpleNamespace(_core=SimpleNamespace(stream_status=lambda: status),
                           _coalescer=SimpleNamespace(superseded=state["superseded"]))


def _old_message(stamp_ns, snap, inputs):
    """The message the node built before it published raw bytes."""
    msg = ControllerStatus()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = "arm_base"
    for name in SNAPSHOT_FIELDS:
        setattr(msg, name, getattr(snap, name))
    TargetStreamInputs.fill_status(inputs, msg)
    return msg


def _new_bytes(encoder, stamp_ns, snap, inputs):
    """What the node publishes now (stiffness_controller_node._on_timer)."""
    streams = _StreamFields()
    TargetStreamInputs.fill_status(inputs, streams)
    return encoder(stamp_ns, snap, vars(streams))


def _plain(value):
    """A message as nested tuples, floats as their bytes (NaN equal to NaN)."""
    if hasattr(value, "get_fields_and_field_types"):
        return tuple((name, _plain(getattr(value, name))) for name in value.get_fields_and_field_types())
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        return tuple(_plain(v) for v in (value.tolist() if hasattr(value, "tolist") else value))
    if isinstance(value, float):
        return struct.pack("<d", value)
    return value


@settings(max_examples=150, deadline=None)
@given(stamps, snapshots, stream_states)
def test_status_bytes_are_the_message_the_node_built(stamp_ns, snap, state):
    inputs = _stream_inputs(state)
    data = _new_bytes(ControllerStatusEncoder("arm_base"), stamp_ns, snap, inputs)
    # what a subscriber read of the old message: rclpy's serialization of it (a string ends at a NUL)
    published = deserialize_message(serialize_message(_old_message(stamp_ns, snap, inputs)), ControllerStatus)
    assert _plain(deserialize_message(data, ControllerStatus)) == _plain(published)


def test_one_encoder_writes_each_report_afresh():
    encoder = ControllerStatusEncoder("arm_base")
    state = {"equilibrium_pose": [0.254, 0.508, 0.0], "target_pose": [0.254, 0.508, 0.0],
             "preload_wrench": [0.0] * 3, "target_wrench": [0.0] * 3,
             "streams": {t: (1, 2, "") for t in STREAMS}, "superseded": dict.fromkeys(STREAMS, 0)}
    long = SimpleNamespace(**{**state, "streams": {t: (1, 2, "a refusal " * 20) for t in STREAMS}})
    snap = ControllerSnapshot("force", [1.0] * 9, [2.0] * 9, [3.0] * 9, [0.01] * 3, [0.3] * 3, [1.0] * 3, 4.0,
                              [False] * 3, [True] * 3, False, 7, 0, "", 0)
    first = _new_bytes(encoder, 5, snap, _stream_inputs(state))
    _new_bytes(encoder, 6, ControllerSnapshot(**{**vars(snap), "fault": "x" * 99}), _stream_inputs(vars(long)))
    assert _new_bytes(encoder, 5, snap, _stream_inputs(state)) == first
    msg = deserialize_message(first, ControllerStatus)
    assert (msg.mode, msg.cycles, msg.fault, msg.target_wrench_refused) == ("force", 7, "", 2)


def test_status_fields_are_the_installed_definition():
    installed = parse_msg_text(CONTROLLER_STATUS, find_interface_file(CONTROLLER_STATUS).read_text())
    assert DEFS[CONTROLLER_STATUS].fields == installed.fields
    assert tuple(ControllerStatus.get_fields_and_field_types()) == tuple(f.name for f in installed.fields)


def test_the_stream_fields_are_the_ones_fill_status_sets():
    streams = _StreamFields()
    TargetStreamInputs.fill_status(_stream_inputs({
        "equilibrium_pose": [0.0] * 3, "target_pose": [0.0] * 3, "preload_wrench": [0.0] * 3,
        "target_wrench": [0.0] * 3, "streams": {t: (0, 0, "") for t in STREAMS},
        "superseded": dict.fromkeys(STREAMS, 0)}), streams)
    assert set(vars(streams)) == set(ControllerStatusEncoder("arm_base").stream_fields)


def _nested(flat):
    """Dotted paths -> the nested mappings encode_message takes."""
    out = {}
    for path, value in flat.items():
        *parents, leaf = path.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


SEQUENCES_SCHEMA = """string a
uint8 b
float64[] c
int16[2] d
string e
float32 f
bool[] g
int64 h
builtin_interfaces/Time t
uint32[] u
"""
SEQUENCES = "test_msgs/msg/Sequences"
SEQUENCE_DEFS = parse_schema(SEQUENCES, SEQUENCES_SCHEMA)


@settings(max_examples=150, deadline=None)
@given(texts, st.integers(0, 255), st.lists(floats, max_size=5), st.lists(st.integers(-2**15, 2**15 - 1), min_size=2,
       max_size=2), texts, st.floats(width=32), st.lists(st.booleans(), max_size=9), st.integers(-2**63, 2**63 - 1),
       st.integers(-2**31, 2**31 - 1), st.integers(0, 2**32 - 1), st.lists(st.integers(0, 2**32 - 1), max_size=4))
def test_compiled_encoder_writes_the_bytes_of_encode_message(a, b, c, d, e, f, g, h, sec, nanosec, u):
    """Every alignment after a variable-length field: strings and sequences of any length before
    fixed fields of sizes 1, 2, 4 and 8."""
    flat = {"a": a, "b": b, "c": c, "d": d, "e": e, "f": f, "g": g, "h": h, "t.sec": sec, "t.nanosec": nanosec, "u": u}
    expected = encode_message(SEQUENCE_DEFS, SEQUENCES, _nested(flat))
    assert MessageEncoder(SEQUENCE_DEFS, SEQUENCES)(flat) == expected


@settings(max_examples=100, deadline=None)
@given(stamps, snapshots, stream_states)
def test_status_bytes_are_encode_message_bytes(stamp_ns, snap, state):
    streams = _StreamFields()
    TargetStreamInputs.fill_status(_stream_inputs(state), streams)
    flat = {name: getattr(snap, name) for name in SNAPSHOT_FIELDS} | vars(streams)
    flat["header.stamp.sec"], flat["header.stamp.nanosec"] = divmod(stamp_ns, 1_000_000_000)
    flat["header.frame_id"] = "arm_base"
    expected = encode_message(DEFS, CONTROLLER_STATUS, _nested(flat))
    assert ControllerStatusEncoder("arm_base")(stamp_ns, snap, vars(streams)) == expected


def test_wrong_array_length_and_unsupported_fields_are_refused():
    encoder = MessageEncoder(SEQUENCE_DEFS, SEQUENCES)
    flat = {"a": "", "b": 0, "c": [], "d": [1], "e": "", "f": 0.0, "g": [], "h": 0, "t.sec": 0, "t.nanosec": 0, "u": []}
    with pytest.raises(CdrError, match="d needs 2 elements, got 1"):
        encoder(flat)
    names = "test_msgs/msg/Names"
    with pytest.raises(CdrError, match="arrays of string"):
        MessageEncoder(parse_schema(names, "string[] name\n"), names)
