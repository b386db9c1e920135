"""The Foxglove layout only names topics the suite publishes and fields their messages have.

The suite's publications are read from its sources (every `create_publisher(Type, "topic", ...)` of the
packages, the type resolved through the file's imports), so renaming a topic or a field breaks this test
instead of silently emptying a panel. Message paths (`/topic.field.sub[i]`) are resolved against the
rosidl message classes, array indices against fixed array sizes."""
import ast
import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / "compliant_arm_analysis" / "foxglove" / "compliant_arm_layout.json"
PACKAGES = ("compliant_arm_control", "compliant_arm_sim", "compliant_arm_analysis")


def _imported_names(tree: ast.Module) -> dict[str, str]:
    """name -> module for every `from X.msg import Name` of a file."""
    names = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.endswith(".msg"):
            for alias in node.names:
                names[alias.asname or alias.name] = node.module
    return names


def published_topics() -> dict[str, type]:
    """'/topic' -> message class of every publisher the suite's node code creates (default namespace)."""
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package / package).rglob("*.py"):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            imports = _imported_names(tree)
            for call in ast.walk(tree):
                if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute)
                        and call.func.attr == "create_publisher" and len(call.args) >= 2):
                    continue
                kind, topic = call.args[0], call.args[1]
                if isinstance(kind, ast.Name) and kind.id in imports and isinstance(topic, ast.Constant):
                    module = importlib.import_module(imports[kind.id])
                    found["/" + topic.value.lstrip("/")] = getattr(module, kind.id)
    return found


def _field_type(msg_class: type, field: str) -> str:
    types = msg_class.get_fields_and_field_types()
    if field not in types:
        raise KeyError(f"{msg_class.__name__} has no field {field!r}; it has {', '.join(types)}")
    return types[field]


def _class_of(type_text: str) -> type:
    package, name = type_text.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def resolve(path: str, topics: dict[str, type]) -> str:
    """The ROS type of the value a message path names; KeyError/IndexError saying what does not exist."""
    match = re.fullmatch(r"(/[A-Za-z0-9_/]+?)((?:\.[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?)*)", path)
    if match is None:
        raise KeyError(f"{path!r} is not a topic or a message path this test understands")
    topic, rest = match.groups()
    if topic not in topics:
        raise KeyError(f"{path!r}: the suite publishes no topic {topic}; it publishes {', '.join(sorted(topics))}")
    current: type | None = topics[topic]
    type_text = f"{current.__module__.split('.')[0]}/{current.__name__}"
    for field, index in re.findall(r"\.([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?", rest):
        if current is None:
            raise KeyError(f"{path!r}: {type_text} has no fields (at {field!r})")
        type_text = _field_type(current, field)
        if index:
            array = re.fullmatch(r"(.+)\[(\d+)\]", type_text)
            sequence = re.fullmatch(r"sequence<(.+?)(?:, \d+)?>", type_text)
            if array:
                if int(index) >= int(array.group(2)):
                    raise IndexError(f"{path!r}: {field} has {array.group(2)} elements")
                type_text = array.group(1)
            elif sequence:
                type_text = sequence.group(1)
            else:
                raise KeyError(f"{path!r}: {field} is {type_text}, not an array")
        current = _class_of(type_text) if "/" in type_text else None
    return type_text


def layout_paths(layout: dict) -> list[tuple[str, str, str]]:
    """(panel, path, kind) of every topic ('topic') or message path ('value') the layout's panels read."""
    refs = []
    for panel, config in layout["configById"].items():
        kind = panel.split("!")[0]
        for topic in config.get("topics", {}):
            refs.append((panel, topic, "topic"))
        for series in config.get("paths", []):
            refs.append((panel, series["value"], "value"))
        for key in ("topicToRender", "topicPath"):
            if key in config:
                refs.append((panel, config[key], "topic"))
        assert kind in {"3D", "Plot", "StateTransitions", "DiagnosticSummary", "RawMessages"}, panel
    return refs


def _panels_in(tree) -> set[str]:
    if isinstance(tree, str):
        return {tree}
    return _panels_in(tree["first"]) | _panels_in(tree["second"])


@pytest.fixture(scope="module")
def layout():
    return json.loads(LAYOUT.read_text(encoding="utf-8"))


def test_the_suite_publishes_what_the_layout_needs():
    topics = published_topics()
    assert topics["/arm_markers"].__name__ == "MarkerArray"
    assert topics["/limb_states"].__name__ == "JointState"
    assert topics["/controller_status"].__name__ == "ControllerStatus"
    assert topics["/diagnostics"].__name__ == "DiagnosticArray"


def test_every_layout_path_resolves_to_a_published_field(layout):
    topics = published_topics()
    refs = layout_paths(layout)
    assert len(refs) > 20
    numeric = {"double", "float", "boolean", "int32", "uint32", "int64", "uint64", "float64"}
    for panel, path, kind in refs:
        type_text = resolve(path, topics)
        if kind == "value" and panel.startswith(("Plot", "StateTransitions")):
            assert type_text in numeric, f"{panel}: {path} is {type_text}, which cannot be plotted"
    assert resolve("/arm_markers", topics) == "visualization_msgs/MarkerArray"
    three_d = layout["configById"]["3D!arm"]
    assert three_d["followTf"] == "arm_base" and three_d["topics"]["/arm_markers"]["visible"]


def test_the_checker_refuses_what_does_not_exist():
    topics = published_topics()
    with pytest.raises(KeyError, match="no topic"):
        resolve("/arm_marker", topics)
    with pytest.raises(KeyError, match="no field 'force_x'"):
        resolve("/ee_wrench.wrench.force_x", topics)
    with pytest.raises(IndexError, match="9 elements"):
        resolve("/controller_status.applied_stiffness[9]", topics)
    assert resolve("/limb_states.effort[2]", topics) == "double"
    assert resolve("/controller_status.stroke_saturated[0]", topics) == "boolean"


def test_the_mosaic_shows_every_configured_panel_once(layout):
    assert _panels_in(layout["layout"]) == set(layout["configById"])
