"""Our bags open in other tools (rosbags, mcap / mcap_ros2) and agree with read_bag message for message;
schema text, QoS metadata and type hashes are laid out as rosbag2 (Jazzy) writes them."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2.metadata import parse_qos

import bag_fixtures as fx  # shared test data; this folder is on pytest's pythonpath
from compliant_arm_analysis import ros2_schemas
from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.bag_writer import Ros2BagWriter

COUNT = 60
SEP = "=" * 80
PUBLISHER_QOS = {"history": 3, "depth": 0, "reliability": 1, "durability": 2, "deadline": 2**63 - 1,
                 "lifespan": 2**63 - 1, "liveliness": 1, "liveliness_lease_duration": 2**63 - 1}


def _topics() -> dict[str, str]:
    return {t: ty for t, ty in fx.SUITE_TOPICS.items()
            if fx.have_suite_msgs() or not ty.startswith("compliant_arm_msgs/")}


def _write(path: Path) -> dict[str, list]:
    sent = {t: fx.serialized(ty, COUNT, seed=k) for k, (t, ty) in enumerate(_topics().items())}
    qos = ros2_schemas.offered_qos_yaml([PUBLISHER_QOS])
    with Ros2BagWriter(path, chunk_size=8192) as w:
        for t, ty in _topics().items():
            w.add_topic(t, ty, qos_yaml=qos)
        for i in range(COUNT):
            for k, t in enumerate(sent):
                w.write(t, sent[t][i][1], fx.BASE_NS + i * 1_000_000 + k, fx.BASE_NS + i * 1_000_000)
    return sent


@pytest.fixture(scope="module", params=["file", "directory"])
def bag(request, tmp_path_factory) -> tuple[Path, dict]:
    root = tmp_path_factory.mktemp("interop")
    path = root / "suite.mcap" if request.param == "file" else root / "suite"
    return path, _write(path)


def _field(decoded, path: str):
    for part in path.split("."):
        decoded = getattr(decoded, part)
    return decoded


def _compare(ours, theirs, where: str) -> None:
    if isinstance(ours, dict):  # a nested message decoded one by one: every field it has
        for name, value in ours.items():
            _compare(value, getattr(theirs, name), f"{where}.{name}")
        return
    if isinstance(theirs, list) and theirs and not isinstance(theirs[0], (str, int, float, bool)):
        assert len(ours) == len(theirs), where
        for k, (o, t) in enumerate(zip(ours, theirs, strict=True)):
            _compare(o, t, f"{where}[{k}]")
        return
    if isinstance(theirs, (list, tuple)) and all(isinstance(v, str) for v in theirs):
        assert tuple(ours) == tuple(theirs), where
        return
    if isinstance(theirs, (bytes, bytearray)) and len(theirs) == 1:
        theirs = theirs[0]
    got, want = np.asarray(ours), np.asarray(theirs)
    if got.dtype.kind == "f" and got.size > want.size:
        got = got[:want.size]
    np.testing.assert_array_equal(got, want, err_msg=where)


def _our_leaves(type_name: str, data, i: int) -> dict:
    """Row i of our arrays by leaf path, JointState arrays in the message's own name order."""
    out = {path: value[i] for path, value in data.fields.items() if isinstance(value, np.ndarray)}
    if type_name == "sensor_msgs/msg/JointState":
        names = list(data.name[i])
        for array in ("position", "velocity", "effort"):
            row = dict(zip(data.names, data.fields[array][i], strict=True))
            out[array] = np.array([row[n] for n in names if not np.isnan(row[n])])
    return out


def _check_against(data, decoded_messages, type_name: str) -> None:
    assert len(data) == len(decoded_messages)
    schema_fields = fx.leaves(fx.message_class(type_name)())
    for i, msg in enumerate(decoded_messages):
        ours = _our_leaves(type_name, data, i)
        for path in schema_fields:
            _compare(ours[path], _field(msg, path), f"{data.topic} row {i} {path}")


def test_rosbags_reads_every_message_like_we_do(bag):
    path, sent = bag
    ours = read_bag(path)
    with AnyReader([path]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == _topics()
        for conn in reader.connections:
            assert conn.msgcount == COUNT
            assert [q.reliability.name for q in conn.ext.offered_qos_profiles] == ["RELIABLE"]
            decoded, stamps = [], []
            for c, t, raw in reader.messages(connections=[conn]):
                decoded.append(reader.deserialize(raw, c.msgtype))
                stamps.append(t)
            data = ours[conn.topic]
            assert stamps == data.log_time.tolist()
            _check_against(data, decoded, conn.msgtype)


def test_mcap_ros2_decodes_every_message_like_we_do(bag):
    path, _ = bag
    files = [path] if path.is_file() else sorted(path.glob("*.mcap"))
    ours = read_bag(path)
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            by_topic: dict[str, list] = {}
            pub: dict[str, list] = {}
            for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                by_topic.setdefault(channel.topic, []).append(decoded)
                pub.setdefault(channel.topic, []).append(message.publish_time)
        for topic, decoded in by_topic.items():
            assert pub[topic] == ours[topic].publish_time.tolist()
            _check_against(ours[topic], decoded, _topics()[topic])


def test_mcap_summary_has_statistics_and_indexes(bag):
    path, _ = bag
    f = path if path.is_file() else path / "suite_0.mcap"
    with open(f, "rb") as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == "ros2"
    assert summary.statistics.message_count == COUNT * len(_topics())
    assert sorted(summary.statistics.channel_message_counts.values()) == [COUNT] * len(_topics())
    assert summary.chunk_indexes and all(c.message_index_offsets for c in summary.chunk_indexes)
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
    for c in summary.channels.values():
        assert set(c.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        assert c.metadata["topic_type_hash"].startswith("RIHS01_")
    info = yaml.safe_load(metadata["rosbag2"]["serialized_metadata"])
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["message_count"] == COUNT * len(_topics())
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == dict.fromkeys(_topics(), COUNT)


def test_directory_metadata_yaml_is_rosbag2_v9(tmp_path):
    path = tmp_path / "suite"
    _write(path)
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["suite_0.mcap"]
    assert info["files"][0]["message_count"] == COUNT * len(_topics())
    assert info["duration"]["nanoseconds"] == (COUNT - 1) * 1_000_000 + len(_topics()) - 1
    topic = next(t["topic_metadata"] for t in info["topics_with_message_count"])
    assert topic["serialization_format"] == "cdr"
    assert topic["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert topic["offered_qos_profiles"][0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}


def test_bags_written_by_rosbags_read_back_exactly(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    joint_state, header, stamp = (store.types[t] for t in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                                          "builtin_interfaces/msg/Time"))
    rng = np.random.default_rng(5)
    positions = rng.normal(size=(400, 3))
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/limb_states", joint_state.__msgtype__, typestore=store)
        for i, p in enumerate(positions):
            msg = joint_state(header=header(stamp=stamp(sec=i, nanosec=7), frame_id="arm_base"),
                              name=["limb_1", "limb_2", "limb_3"], position=p, velocity=-p,
                              effort=np.zeros(0))
            writer.write(conn, 10**9 * i + 5, store.serialize_cdr(msg, joint_state.__msgtype__))
    ls = read_bag(tmp_path / "bag")["limb_states"]
    np.testing.assert_array_equal(ls.position, positions)
    np.testing.assert_array_equal(ls.velocity, -positions)
    assert np.isnan(ls.effort).all() and ls.effort.shape == (400, 3)
    np.testing.assert_array_equal(ls.log_time, 10**9 * np.arange(400) + 5)
    np.testing.assert_allclose(ls.stamp, np.arange(400) + 7e-9)


def test_bags_written_by_mcap_ros2_read_back_exactly(tmp_path):
    from mcap_ros2.writer import Writer

    path = tmp_path / "m.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        schema = writer.register_msgdef("geometry_msgs/msg/WrenchStamped",
                                        ros2_schemas.message_definition("geometry_msgs/msg/WrenchStamped"))
        for i in range(300):
            writer.write_message("/ee_wrench", schema, {
                "header": {"stamp": {"sec": i, "nanosec": 1}, "frame_id": "arm_base"},
                "wrench": {"force": {"x": float(i), "y": 0.5, "z": 0.0}, "torque": {"x": 0.0, "y": 0.0, "z": -i}}},
                log_time=i, publish_time=2 * i)
        writer.finish()
    wrench = read_bag(path)["ee_wrench"]
    np.testing.assert_array_equal(wrench.force, np.c_[np.arange(300), np.full(300, 0.5), np.zeros(300)])
    np.testing.assert_array_equal(wrench.torque[:, 2], -np.arange(300))
    np.testing.assert_array_equal(wrench.publish_time, 2 * np.arange(300))


def _msg_text(type_name: str) -> str:
    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    return ros2_schemas.find_interface_file(f"{pkg}/msg/{name}").read_text()


def test_schema_text_has_the_rosbag2_layout():
    text = ros2_schemas.message_definition("sensor_msgs/msg/JointState")
    expected = (_msg_text("sensor_msgs/msg/JointState")
                + f"\n{SEP}\nMSG: std_msgs/Header\n" + _msg_text("std_msgs/msg/Header")
                + f"\n{SEP}\nMSG: builtin_interfaces/Time\n" + _msg_text("builtin_interfaces/msg/Time"))
    assert text == expected
    # dependencies depth first, siblings in sorted order, each once, spelled as the field spells them
    text = ros2_schemas.message_definition("diagnostic_msgs/msg/DiagnosticArray")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue",
                       "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    text = ros2_schemas.message_definition("geometry_msgs/msg/PoseStamped")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    assert headers == ["MSG: geometry_msgs/Pose", "MSG: geometry_msgs/Point", "MSG: geometry_msgs/Quaternion",
                       "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]


def test_schema_lookup_failure_names_the_type():
    with pytest.raises(ros2_schemas.SchemaError, match="no .msg definition of nonexistent_msgs/msg/Thing"):
        ros2_schemas.message_definition("nonexistent_msgs/msg/Thing")


def test_offered_qos_yaml_is_rosbag2_v9_and_parses_in_rosbags():
    text = ros2_schemas.offered_qos_yaml([PUBLISHER_QOS, {**PUBLISHER_QOS, "reliability": "best_effort",
                                                          "history": 1, "depth": 10, "deadline": (1, 5)}])
    assert text.splitlines()[:6] == ["- history: unknown", "  depth: 0", "  reliability: reliable",
                                     "  durability: volatile", "  deadline:", "    sec: 9223372036"]
    assert yaml.safe_load(text) == ros2_schemas.parse_offered_qos(text)
    parsed = parse_qos(text)
    assert [q.reliability.name for q in parsed] == ["RELIABLE", "BEST_EFFORT"]
    assert parsed[1].history.name == "KEEP_LAST" and parsed[1].depth == 10
    assert (parsed[1].deadline.sec, parsed[1].deadline.nsec) == (1, 5)
    assert ros2_schemas.offered_qos_yaml([]) == "[]"
    with pytest.raises(ValueError, match="reliability"):
        ros2_schemas.offered_qos_yaml([{**PUBLISHER_QOS, "reliability": "sometimes"}])


def test_type_hash_matches_what_the_ros_graph_reports():
    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=64)
    try:
        node = rclpy.create_node("type_hash_probe", context=context)
        for msg_type, type_name in ((JointState, "sensor_msgs/msg/JointState"),
                                    (WrenchStamped, "geometry_msgs/msg/WrenchStamped")):
            node.create_publisher(msg_type, "probe_" + type_name.split("/")[-1], 1)
            info = node.get_publishers_info_by_topic("/probe_" + type_name.split("/")[-1])
            assert ros2_schemas.type_hash(type_name) == str(info[0].topic_type_hash)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
