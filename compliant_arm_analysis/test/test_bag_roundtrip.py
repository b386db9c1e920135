"""Write -> read round trips: rclpy-serialized messages of every recorded type through Ros2BagWriter and
read_bag, compared field by field with the messages that were serialized."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bag_fixtures as fx  # shared test data; this folder is on pytest's pythonpath
from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter

SUITE_TYPES = sorted(set(fx.SUITE_TOPICS.values()))


def _needs(type_name: str) -> None:
    # The round trip of the suite's own types needs their generated Python classes: a missing build is
    # a failure that says so, never a silent skip.
    assert not type_name.startswith("compliant_arm_msgs/") or fx.have_suite_msgs(), \
        "compliant_arm_msgs is not built (run `make setup`, then source install/setup.bash)"


def _write(path: Path, topic_types: dict[str, str], count: int, **kwargs) -> dict[str, list]:
    """Bag with `count` messages per topic interleaved; returns topic -> [(msg, log_ns, pub_ns)]."""
    sent = {t: fx.serialized(ty, count, seed=k) for k, (t, ty) in enumerate(topic_types.items())}
    out: dict[str, list] = {t: [] for t in topic_types}
    with Ros2BagWriter(path, **kwargs) as w:
        for t, ty in topic_types.items():
            w.add_topic(t, ty)
        for i in range(count):
            for k, t in enumerate(topic_types):
                log_ns = fx.BASE_NS + i * 1_000_000 + 1000 * (k + 1)
                pub_ns = fx.BASE_NS + i * 1_000_000 + k
                msg, data = sent[t][i]
                w.write(t, data, log_ns, pub_ns)
                out[t].append((msg, log_ns, pub_ns))
    return out


def assert_value_equal(got, value, where: str) -> None:
    """A decoded value equals an rclpy field value (nested messages, arrays, strings, bytes)."""
    if hasattr(value, "get_fields_and_field_types"):
        for name in value.get_fields_and_field_types():
            assert_value_equal(got[name], getattr(value, name), f"{where}.{name}")
    elif isinstance(value, (list, tuple)) and value and hasattr(value[0], "get_fields_and_field_types"):
        assert len(got) == len(value), where
        for k, (g, v) in enumerate(zip(got, value, strict=True)):
            assert_value_equal(g, v, f"{where}[{k}]")
    elif isinstance(value, bytes):
        assert got == value[0], where
    elif isinstance(value, str):
        assert got == value, where
    elif isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        assert tuple(got) == tuple(value), where
    elif isinstance(value, (bool, int, float)):
        assert got == value, f"{where}: {got!r} != {value!r}"
    else:  # numeric arrays (numpy, array.array, lists)
        got_arr, want = np.asarray(got), np.asarray(value)
        if got_arr.dtype.kind == "f" and got_arr.size > want.size:  # NaN-padded shorter sequence
            assert np.isnan(got_arr[want.size:]).all(), where
            got_arr = got_arr[:want.size]
        np.testing.assert_array_equal(got_arr, want, err_msg=where)


def assert_rows_equal(data, sent) -> None:
    """Every leaf of every message equals the decoded row, and times are as written."""
    assert len(data) == len(sent)
    assert data.log_time.tolist() == [lt for _, lt, _ in sent]
    assert data.publish_time.tolist() == [pt for _, _, pt in sent]
    joint_state = data.type_name == "sensor_msgs/msg/JointState"
    for i, (msg, _, _) in enumerate(sent):
        for path, value in fx.leaves(msg).items():
            if joint_state and path in ("position", "velocity", "effort"):
                by_name = dict(zip(msg.name, value, strict=False))  # arrays follow data.names
                value = [by_name.get(n, np.nan) for n in data.names]
            assert_value_equal(data[path][i], value, f"{data.topic} {path} row {i}")


@pytest.mark.parametrize("type_name", SUITE_TYPES)
def test_every_field_of_every_type_survives_a_round_trip(tmp_path, type_name):
    _needs(type_name)
    sent = _write(tmp_path / "one.mcap", {"/t": type_name}, 120, chunk_size=4096)
    data = read_bag(tmp_path / "one.mcap")
    assert list(data) == ["/t"]
    assert data["/t"].type_name == type_name
    assert_rows_equal(data["/t"], sent["/t"])


def test_interleaved_topics_are_separated_and_named_as_asked(tmp_path):
    types = {"/limb_states": "sensor_msgs/msg/JointState", "/ee_pose": "geometry_msgs/msg/PoseStamped",
             "/ee_wrench": "geometry_msgs/msg/WrenchStamped"}
    sent = _write(tmp_path / "mix.mcap", types, 300, chunk_size=8192)
    data = read_bag(tmp_path / "mix.mcap", ["limb_states", "/ee_wrench"])
    assert set(data) == {"limb_states", "/ee_wrench"}
    assert_rows_equal(data["limb_states"], sent["/limb_states"])
    assert_rows_equal(data["/ee_wrench"], sent["/ee_wrench"])
    assert data["/limb_states"] is data["limb_states"]  # relative names resolve


def test_joint_state_arrays_follow_the_names_order(tmp_path):
    sent = _write(tmp_path / "js.mcap", {"/limb_states": "sensor_msgs/msg/JointState"}, 100)
    js = read_bag(tmp_path / "js.mcap")["limb_states"]
    assert js.names == ("limb_1", "limb_2", "limb_3")
    for i, (msg, _, _) in enumerate(sent["/limb_states"]):
        for array in ("position", "velocity", "effort"):
            values = dict(zip(msg.name, getattr(msg, array), strict=False))
            want = [values.get(n, np.nan) for n in js.names]
            np.testing.assert_array_equal(getattr(js, array)[i], want, err_msg=f"{array} row {i}")
    assert js.stamp[0] == pytest.approx(fx.BASE_NS * 1e-9, abs=1e-6)
    assert js.frame_id[0] == "arm_base"


def test_pose_and_wrench_conveniences(tmp_path):
    types = {"/ee_pose": "geometry_msgs/msg/PoseStamped", "/ee_wrench": "geometry_msgs/msg/WrenchStamped"}
    sent = _write(tmp_path / "pw.mcap", types, 50)
    data = read_bag(tmp_path / "pw.mcap")
    pose, wrench = data["ee_pose"], data["ee_wrench"]
    for i, (msg, _, _) in enumerate(sent["/ee_pose"]):
        p, q = msg.pose.position, msg.pose.orientation
        np.testing.assert_array_equal(pose.position[i], [p.x, p.y, p.z])
        np.testing.assert_array_equal(pose.orientation[i], [q.x, q.y, q.z, q.w])
        assert pose.yaw[i] == pytest.approx(2 * np.arctan2(q.z, q.w))
    for i, (msg, _, _) in enumerate(sent["/ee_wrench"]):
        f, t = msg.wrench.force, msg.wrench.torque
        np.testing.assert_array_equal(wrench.force[i], [f.x, f.y, f.z])
        np.testing.assert_array_equal(wrench.torque[i], [t.x, t.y, t.z])


def test_suite_messages_keep_their_shapes_and_types(tmp_path):
    _needs("compliant_arm_msgs/msg/ControllerStatus")
    types = {"/controller_status": "compliant_arm_msgs/msg/ControllerStatus",
             "/stiffness_estimate": "compliant_arm_msgs/msg/StiffnessEstimate"}
    sent = _write(tmp_path / "suite.mcap", types, 40)
    data = read_bag(tmp_path / "suite.mcap")
    status, est = data["controller_status"], data["stiffness_estimate"]
    assert status.applied_stiffness.shape == (40, 9)
    assert status.stroke_saturated.dtype == bool and status.stroke_saturated.shape == (40, 3)
    assert status.cycles.dtype == np.uint64 and int(status.cycles[-1]) == 10**12 + 39
    assert list(status.mode[:4]) == ["cartesian_stiffness", "force", "hold", "passive"]
    msg0 = sent["/stiffness_estimate"][0][0]
    assert est.window_start[0] == pytest.approx(msg0.window_start.sec + msg0.window_start.nanosec * 1e-9)
    assert est.samples.dtype == np.uint32


def test_split_directory_reads_back_as_one_bag(tmp_path):
    bag = tmp_path / "run"
    sent = _write(bag, {"/limb_states": "sensor_msgs/msg/JointState"}, 2000, chunk_size=4096,
                  split_size_bytes=20_000)
    files = sorted(p.name for p in bag.glob("*.mcap"))
    assert len(files) > 2 and "run_0.mcap" in files and "run_1.mcap" in files
    assert (bag / "metadata.yaml").exists()
    assert_rows_equal(read_bag(bag)["limb_states"], sent["/limb_states"])


def test_split_by_duration(tmp_path):
    bag = tmp_path / "dur"
    _write(bag, {"/limb_states": "sensor_msgs/msg/JointState"}, 1000, split_duration_s=0.25)
    # 1000 messages 1 ms apart, files of 0.25 s -> 4 files of 250
    counts = [len(read_bag(bag / f"dur_{i}.mcap")["limb_states"]) for i in range(4)]
    assert counts == [250, 250, 250, 250]
    assert not (bag / "dur_4.mcap").exists()


def test_empty_topic_has_typed_empty_fields(tmp_path):
    with Ros2BagWriter(tmp_path / "empty.mcap") as w:
        w.add_topic("/ee_wrench", "geometry_msgs/msg/WrenchStamped")
        w.add_topic("/limb_states", "sensor_msgs/msg/JointState")
    data = read_bag(tmp_path / "empty.mcap")
    assert len(data["ee_wrench"]) == 0 and data["ee_wrench"].force.shape == (0, 3)
    assert data["limb_states"].position.shape == (0, 0) and data["limb_states"].names == ()


def test_uncompressed_and_lz4_chunks_read_the_same(tmp_path):
    for compression in ("none", "lz4"):
        sent = _write(tmp_path / f"{compression}.mcap", {"/ee_pose": "geometry_msgs/msg/PoseStamped"}, 200,
                      compression=compression, chunk_size=2048)
        assert_rows_equal(read_bag(tmp_path / f"{compression}.mcap")["ee_pose"], sent["/ee_pose"])


def test_writer_refuses_bad_use(tmp_path):
    with pytest.raises(ValueError, match="compression"):
        Ros2BagWriter(tmp_path / "a.mcap", compression="gzip")
    with pytest.raises(ValueError, match="bag directory"):
        Ros2BagWriter(tmp_path / "b.mcap", split_size_bytes=10_000)
    with Ros2BagWriter(tmp_path / "c.mcap") as w:
        with pytest.raises(ValueError, match="was not added"):
            w.write("/nope", b"\x00\x01\x00\x00", 1)
        w.add_topic("/x", "sensor_msgs/msg/JointState")
        with pytest.raises(ValueError, match="was added with type"):
            w.add_topic("/x", "geometry_msgs/msg/PoseStamped")
    with pytest.raises(FileExistsError):
        Ros2BagWriter(tmp_path / "c.mcap")


# ------------------------------------------------------------------ the one codec, in both directions

def _as_mapping(msg):
    """An rclpy message as the nested mappings cdr.encode_message takes."""
    out = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            out[name] = _as_mapping(value)
        elif isinstance(value, (list, tuple)) and value and hasattr(value[0], "get_fields_and_field_types"):
            out[name] = [_as_mapping(v) for v in value]
        elif isinstance(value, bytes):
            out[name] = value[0] if len(value) == 1 else list(value)
        else:
            out[name] = list(value) if hasattr(value, "__len__") and not isinstance(value, str) else value
    return out


@pytest.mark.parametrize("type_name", SUITE_TYPES)
def test_the_codec_encodes_what_rclpy_reads_back(type_name):
    """cdr.encode_message (the encoder the suite's nodes use for JointState) against rclpy."""
    from rclpy.serialization import deserialize_message

    from compliant_arm_analysis import ros2_schemas
    from compliant_arm_control.cdr import encode_message, parse_schema

    _needs(type_name)
    defs = parse_schema(type_name, ros2_schemas.message_definition(type_name))
    for msg, wire in fx.serialized(type_name, 30, seed=11):
        data = encode_message(defs, type_name, _as_mapping(msg))
        assert len(data) == len(wire)
        assert deserialize_message(data, fx.message_class(type_name)) == msg


def test_joint_states_the_nodes_publish_read_back_from_a_bag(tmp_path):
    """The nodes' JointStateEncoder bytes, recorded, come out of read_bag as the numbers encoded."""
    from compliant_arm_control.joint_state_cdr import JointStateDecoder, JointStateEncoder

    names = ("limb_1", "limb_2", "limb_3")
    encode, decode = JointStateEncoder(names, "arm_base", lengths=(3, 3, 3)), JointStateDecoder()
    rng = np.random.default_rng(5)
    values = rng.normal(size=(500, 3, 3))
    path = tmp_path / "states.mcap"
    with Ros2BagWriter(path) as w:
        w.add_topic("/limb_states", "sensor_msgs/msg/JointState")
        for i, v in enumerate(values):
            data = encode(fx.BASE_NS + i * 1_000_000, *v)
            assert decode(data).position == tuple(v[0])
            w.write("/limb_states", data, fx.BASE_NS + i * 1_000_000 + 50)
    states = read_bag(path)["limb_states"]
    assert states.names == names and set(states.frame_id) == {"arm_base"}
    np.testing.assert_array_equal(states.position, values[:, 0])
    np.testing.assert_array_equal(states.velocity, values[:, 1])
    np.testing.assert_array_equal(states.effort, values[:, 2])
    np.testing.assert_array_equal(states["header.stamp.nanosec"], (fx.BASE_NS + np.arange(500) * 1_000_000) % 10**9)
