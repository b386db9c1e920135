"""The per-type conveniences read_bag adds to the columns it decodes: Time fields in float seconds, geometry
vectors stacked, pose yaw, wrench / twist parts, JointState columns by joint name."""
from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from compliant_arm_control.cdr import MsgDef

VECTOR_TYPES = {
    "geometry_msgs/msg/Vector3": ("x", "y", "z"),
    "geometry_msgs/msg/Point": ("x", "y", "z"),
    "geometry_msgs/msg/Point32": ("x", "y", "z"),
    "geometry_msgs/msg/Quaternion": ("x", "y", "z", "w"),
}
JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_ARRAYS = ("position", "velocity", "effort")


def add_conveniences(defs: dict[str, MsgDef], type_name: str, n: int, fields: dict[str, Any],
                     joint_names: Sequence[str], joint_array: Callable[[str, int], np.ndarray]) -> None:
    """Add the per-type fields read_bag documents (float stamps, stacked vectors, yaw, joint columns)."""
    for path, ftype in nested_fields(defs, type_name, ""):
        if ftype in ("builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration"):
            sec, nsec = fields.get(path + ".sec"), fields.get(path + ".nanosec")
            if isinstance(sec, np.ndarray) and isinstance(nsec, np.ndarray) and sec.dtype != object \
                    and nsec.dtype != object:
                fields[path] = sec.astype(np.float64) + nsec.astype(np.float64) * 1e-9
        elif ftype in VECTOR_TYPES:
            parts = [fields.get(f"{path}.{c}") for c in VECTOR_TYPES[ftype]]
            if all(isinstance(p, np.ndarray) and p.dtype != object for p in parts):
                fields[path] = np.stack(parts, axis=1) if n else np.zeros((0, len(parts)))
    for alias, path in (("stamp", "header.stamp"), ("frame_id", "header.frame_id")):
        if path in fields and alias not in fields:
            fields[alias] = fields[path]
    short = type_name.split("/")[-1]
    if short in ("Pose", "PoseStamped"):
        prefix = "pose." if short == "PoseStamped" else ""
        if prefix + "position" in fields and prefix + "orientation" in fields:
            fields["position"] = fields[prefix + "position"]
            q = fields["orientation"] = fields[prefix + "orientation"]
            fields["yaw"] = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]),
                                       1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    if short in ("Wrench", "WrenchStamped", "Twist", "TwistStamped"):
        prefix = {"WrenchStamped": "wrench.", "TwistStamped": "twist."}.get(short, "")
        names = ("force", "torque") if "Wrench" in short else ("linear", "angular")
        for name in names:
            if prefix + name in fields:
                fields[name] = fields[prefix + name]
    if type_name == JOINT_STATE:
        fields["names"] = tuple(joint_names)
        for p in JOINT_ARRAYS:
            fields[p] = joint_array(p, n)


def nested_fields(defs: dict[str, MsgDef], type_name: str, prefix: str) -> Iterable[tuple[str, str]]:
    """(path, type) of every nested non-array message field, depth first."""
    for f in defs[type_name].fields:
        if f.type in defs and f.array_size is None and not f.is_sequence:
            yield prefix + f.name, f.type
            yield from nested_fields(defs, f.type, prefix + f.name + ".")
