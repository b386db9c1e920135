"""Schema text, type hash and QoS metadata of a topic, laid out exactly as rosbag2 (Jazzy) writes them.

- `message_definition(type_name)`: the `ros2msg` schema: the type's `.msg` text, then for each
  dependency not yet included (depth first, names sorted as in a std::set) a newline, a line of 80
  `=`, `MSG: <name as the field spells it>` and that definition — rosbag2_cpp's
  LocalMessageDefinitionSource::get_full_text.
- `type_hash(type_name)`: the RIHS01 hash rosidl generated next to the `.msg` (`<Name>.json`), or ''
  when there is none (rosbag2 then records an empty `topic_type_hash` too).
- `offered_qos_yaml(profiles)`: the channel metadata `offered_qos_profiles`: the publishers' QoS
  as a YAML list in rosbag2 metadata version 9 form (policy names, durations as sec/nsec), formatted
  as yaml-cpp's Dump prints it.

Definitions are found in `share/<pkg>/msg/` of the ament prefixes (AMENT_PREFIX_PATH), the running
interpreter's prefix (a venv with the ROS wheels) and the prefix the package's Python module is
installed in; extra directories can be given.
"""
from __future__ import annotations

import importlib.util
import json
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from compliant_arm_control.cdr import SEPARATOR, normalize_type_name

# Field type tokens at the start of a line, as rosbag2 matches them ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVE_TYPES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                              "int32", "uint32", "int64", "uint64", "string", "wstring"})
MAX_RECURSION_DEPTH = 50

# rmw enum values -> names as rmw_qos_*_policy_to_str prints them (rosbag2 metadata version 9).
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available"}
_DURABILITY = {0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available"}
_LIVELINESS = {0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available"}
INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE = {9223372036 s, 854775807 ns}


class SchemaError(ValueError):
    """A message definition that cannot be found or understood (names the type and where it looked)."""


def _split_type(type_name: str) -> tuple[str, str, str]:
    full = normalize_type_name(type_name)
    pkg, kind, name = full.split("/")
    return pkg, kind, name


def share_directories(package: str, extra: Sequence[str | Path] = ()) -> list[Path]:
    """Candidate `share/<package>` directories, in search order."""
    dirs = [Path(d) for d in extra]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / package)
    dirs.append(Path(sys.prefix) / "share" / package)
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.origin:
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py -> <prefix>/share/<package>
        site = Path(spec.origin).resolve().parent.parent
        dirs.append(site.parent.parent.parent / "share" / package)
    seen, out = set(), []
    for d in dirs:
        if d not in seen:
            seen.add(d)
            out.append(d)
    return out


def find_interface_file(type_name: str, suffix: str = ".msg", extra: Sequence[str | Path] = ()) -> Path:
    """Path of `share/<pkg>/msg/<Name><suffix>`; SchemaError listing the places searched."""
    pkg, kind, name = _split_type(type_name)
    tried = []
    for share in share_directories(pkg, extra):
        for candidate in (share / kind / f"{name}{suffix}", share / f"{name}{suffix}"):
            if candidate.is_file():
                return candidate
            tried.append(str(candidate))
    raise SchemaError(f"no {suffix} definition of {pkg}/{kind}/{name}; looked in: {', '.join(tried[:6])}"
                      + (" …" if len(tried) > 6 else ""))


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE_RE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVE_TYPES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


def message_definition(type_name: str, extra: Sequence[str | Path] = ()) -> str:
    """The `ros2msg` schema text of `type_name` ('pkg/msg/Name') with all dependencies, as rosbag2 writes it."""
    seen: set[str] = set()
    cache: dict[str, str] = {}

    def load(name: str) -> str:
        if name not in cache:
            cache[name] = find_interface_file(name, ".msg", extra).read_text(encoding="utf-8")
        return cache[name]

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"reached the maximum recursion depth resolving the definition of {type_name}")
        text = load(name)
        out = text
        for dep in _dependencies(text, name.split("/")[0]):
            if dep in seen:  # keyed by the spelling, as rosbag2 does
                continue
            seen.add(dep)
            out += "\n" + SEPARATOR + "\n" + f"MSG: {dep}\n" + append(dep, depth - 1)
        return out

    return append(type_name, MAX_RECURSION_DEPTH)


def type_hash(type_name: str, extra: Sequence[str | Path] = ()) -> str:
    """RIHS01 type hash from the rosidl type description next to the .msg, or '' when absent."""
    try:
        path = find_interface_file(type_name, ".json", extra)
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (SchemaError, OSError, ValueError):
        return ""
    full = normalize_type_name(type_name)
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


# ------------------------------------------------------------------------------------------ QoS

def _policy(value: Any, names: Mapping[int, str], what: str) -> str:
    if isinstance(value, str):
        v = value.lower()
        if v not in names.values():
            raise ValueError(f"unknown {what} policy {value!r}; expected one of {sorted(names.values())}")
        return v
    number = int(getattr(value, "value", value))
    if number not in names:
        raise ValueError(f"unknown {what} policy value {number}; expected one of {sorted(names)}")
    return names[number]


def _duration(value: Any) -> tuple[int, int]:
    """(sec, nsec) of an rclpy Duration, a nanosecond count, a (sec, nsec) pair or a {sec, nsec} map."""
    if value is None:
        return 0, 0
    if isinstance(value, Mapping):
        return int(value["sec"]), int(value["nsec"])
    if isinstance(value, (tuple, list)):
        return int(value[0]), int(value[1])
    ns = int(getattr(value, "nanoseconds", value))
    return divmod(ns, 1_000_000_000)


def qos_dict(profile: Any) -> dict[str, Any]:
    """One QoS profile (rclpy QoSProfile, or a mapping with the same keys) as rosbag2 v9 values."""
    get = (lambda k, d=None: profile.get(k, d)) if isinstance(profile, Mapping) else \
        (lambda k, d=None: getattr(profile, k, d))
    return {
        "history": _policy(get("history", 3), _HISTORY, "history"),
        "depth": int(get("depth", 0)),
        "reliability": _policy(get("reliability", 3), _RELIABILITY, "reliability"),
        "durability": _policy(get("durability", 3), _DURABILITY, "durability"),
        "deadline": _duration(get("deadline")),
        "lifespan": _duration(get("lifespan")),
        "liveliness": _policy(get("liveliness", 4), _LIVELINESS, "liveliness"),
        "liveliness_lease_duration": _duration(get("liveliness_lease_duration")),
        "avoid_ros_namespace_conventions": bool(get("avoid_ros_namespace_conventions", False)),
    }


def offered_qos_yaml(profiles: Iterable[Any]) -> str:
    """The `offered_qos_profiles` channel metadata: a YAML list of QoS maps as yaml-cpp dumps it."""
    items = []
    for p in profiles:
        q = qos_dict(p)
        lines = []
        for key, value in q.items():
            if isinstance(value, tuple):
                lines += [f"{key}:", f"  sec: {value[0]}", f"  nsec: {value[1]}"]
            elif isinstance(value, bool):
                lines.append(f"{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{key}: {value}")
        items.append("- " + "\n  ".join(lines))
    return "\n".join(items) if items else "[]"


def parse_offered_qos(text: str) -> list[dict[str, Any]]:
    """Inverse of offered_qos_yaml for the subset it writes (no YAML library needed)."""
    out: list[dict[str, Any]] = []
    key = None
    for line in text.splitlines():
        if not line.strip() or line.strip() == "[]":
            continue
        if line.startswith("- "):
            out.append({})
            line = "  " + line[2:]
        if not out:
            raise ValueError(f"offered_qos_profiles: line {line!r} outside a list item")
        indent = len(line) - len(line.lstrip())
        k, _, v = line.strip().partition(":")
        v = v.strip()
        if indent == 2:
            key = k
            if v == "":
                out[-1][k] = {}
            elif v in ("true", "false"):
                out[-1][k] = v == "true"
            else:
                out[-1][k] = int(v) if re.fullmatch(r"-?\d+", v) else v
        elif indent == 4 and key is not None:
            out[-1][key][k] = int(v)
    return out
