"""`player --qos-profile-overrides-path FILE`: per-topic QoS profiles from YAML, checked (no ROS).

The file is what `ros2 bag play` reads (ros2bag's convert_yaml_to_qos_profile): a mapping topic ->
profile, each profile some of

    history: keep_last | keep_all | system_default      depth: 10  (an integer >= 0)
    reliability: reliable | best_effort | system_default
    durability: volatile | transient_local | system_default
    liveliness: automatic | manual_by_topic | system_default
    deadline / lifespan / liveliness_lease_duration: {sec: S, nsec: NS}   (both, not negative)
    avoid_ros_namespace_conventions: false

with history or depth given (rclpy's QoSProfile asks for one). An override replaces the profile the
player would adapt from the recorded offers, for that topic (named as in the bag, before --remap).
A problem is one ValueError naming the file, the topic, the key, the value and what is accepted.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

POLICIES = {
    "history": ("keep_last", "keep_all", "system_default"),
    "reliability": ("reliable", "best_effort", "system_default"),
    "durability": ("volatile", "transient_local", "system_default"),
    "liveliness": ("automatic", "manual_by_topic", "system_default"),
}
DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def read_qos_overrides(path: str | Path) -> dict[str, dict[str, Any]]:
    """{'/topic': {key: checked value}} from the YAML file; durations as {'sec': int, 'nsec': int}."""
    import yaml

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"--qos-profile-overrides-path {path}: cannot read it ({exc.strerror or exc})") from None
    except (yaml.YAMLError, UnicodeError) as exc:
        raise ValueError(f"--qos-profile-overrides-path {path}: not YAML ({str(exc).splitlines()[0]})") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ValueError(f"--qos-profile-overrides-path {path}: expected a mapping topic -> QoS profile, "
                         f"got {type(doc).__name__}")
    out = {}
    for topic, profile in doc.items():
        where = f"--qos-profile-overrides-path {path}: topic {topic!r}"
        if not isinstance(topic, str) or not topic.strip("/"):
            raise ValueError(f"{where}: a topic name is a non-empty string")
        out[topic if topic.startswith("/") else "/" + topic] = check_profile(profile, where)
    return out


def check_profile(profile: Any, where: str) -> dict[str, Any]:
    if not isinstance(profile, dict):
        raise ValueError(f"{where}: the profile is a mapping of QoS policies, got {profile!r}")
    checked: dict[str, Any] = {}
    for key, value in profile.items():
        checked[key] = _check_policy(key, value, where)
    if "history" not in checked and "depth" not in checked:
        raise ValueError(f"{where}: give history or depth (or both)")
    return checked


def _check_policy(key: Any, value: Any, where: str) -> Any:
    if key in POLICIES:
        if value not in POLICIES[key]:
            raise ValueError(f"{where}: {key} {value!r} is not one of {', '.join(POLICIES[key])}")
        return value
    if key in DURATIONS:
        return _duration(key, value, where)
    if key == "depth":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{where}: depth {value!r} is not an integer >= 0")
        return value
    if key == "avoid_ros_namespace_conventions":
        if not isinstance(value, bool):
            raise ValueError(f"{where}: avoid_ros_namespace_conventions {value!r} is not true or false")
        return value
    known = [*POLICIES, *DURATIONS, "depth", "avoid_ros_namespace_conventions"]
    raise ValueError(f"{where}: unknown QoS key {key!r} (known: {', '.join(known)})")


def _duration(key: str, value: Any, where: str) -> dict[str, int]:
    if not isinstance(value, dict) or set(value) != {"sec", "nsec"}:
        raise ValueError(f"{where}: {key} {value!r} must give both sec and nsec")
    for part in ("sec", "nsec"):
        v = value[part]
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{where}: {key}.{part} {v!r} is not an integer >= 0")
    return {"sec": value["sec"], "nsec": value["nsec"]}
