"""qos_overrides: the YAML of `ros2 bag play --qos-profile-overrides-path`, checked with clear refusals."""
from __future__ import annotations

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_analysis.qos_overrides import read_qos_overrides

ROSBAG2_EXAMPLE = """\
/overrided_topic_qos:
  history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: system_default
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false
test_topic:
  history: keep_all
  reliability: best_effort
  durability: transient_local
"""


def test_rosbag2s_own_example_file_is_read(tmp_path):
    path = tmp_path / "qos.yaml"
    path.write_text(ROSBAG2_EXAMPLE)
    got = read_qos_overrides(path)
    assert set(got) == {"/overrided_topic_qos", "/test_topic"}  # a relative name is made absolute
    assert got["/overrided_topic_qos"]["depth"] == 10
    assert got["/overrided_topic_qos"]["deadline"] == {"sec": 0, "nsec": 0}
    assert got["/test_topic"] == {"history": "keep_all", "reliability": "best_effort",
                                  "durability": "transient_local"}


@pytest.mark.parametrize("text, says", [
    ("/a: {depth: 5, reliability: sure}", "reliability 'sure' is not one of reliable, best_effort"),
    ("/a: {reliability: reliable}", "give history or depth"),
    ("/a: {depth: -1}", "depth -1 is not an integer >= 0"),
    ("/a: {depth: 1, deadline: {sec: 1}}", "deadline {'sec': 1} must give both sec and nsec"),
    ("/a: {depth: 1, lifespan: {sec: 1, nsec: -5}}", "lifespan.nsec -5"),
    ("/a: {depth: 1, colour: red}", "unknown QoS key 'colour'"),
    ("/a: 3", "the profile is a mapping"),
    ("- /a", "expected a mapping topic -> QoS profile"),
    ("/a: {depth: 1", "not YAML"),
])
def test_a_bad_file_is_refused_naming_topic_key_and_value(tmp_path, text, says):
    path = tmp_path / "qos.yaml"
    path.write_text(text)
    with pytest.raises(ValueError, match="qos.yaml") as err:
        read_qos_overrides(path)
    assert says in str(err.value)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(ValueError, match="cannot read it"):
        read_qos_overrides(tmp_path / "none.yaml")


_values = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(allow_nan=True), st.text(max_size=6),
                    st.sampled_from(["keep_last", "reliable", "volatile", "automatic"]),
                    st.dictionaries(st.sampled_from(["sec", "nsec", "x"]), st.integers(-2, 2), max_size=3))
_keys = st.one_of(st.sampled_from(["history", "depth", "reliability", "durability", "deadline", "lifespan",
                                   "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions"]),
                  st.text(max_size=5))


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.one_of(st.text(max_size=6), st.integers()), st.one_of(
    st.dictionaries(_keys, _values, max_size=5), _values), max_size=3))
def test_hostile_files_give_a_checked_mapping_or_a_value_error(tmp_path_factory, doc):
    path = tmp_path_factory.mktemp("q") / "qos.yaml"
    path.write_text(yaml.safe_dump(doc))
    try:
        got = read_qos_overrides(path)
    except ValueError as exc:
        assert "qos.yaml" in str(exc) and "\n" not in str(exc)
        return
    for topic, profile in got.items():
        assert topic.startswith("/") and ("history" in profile or "depth" in profile)
