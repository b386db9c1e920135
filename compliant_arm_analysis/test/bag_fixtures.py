"""Messages of every type the suite records, serialized by rclpy, and their expected leaf values."""
from __future__ import annotations

import importlib
from typing import Any

import numpy as np
from rclpy.serialization import serialize_message

from compliant_arm_analysis import ros2_schemas
from compliant_arm_control.cdr import message_size, parse_schema

BASE_NS = 1_700_000_000_123_456_789

# topic -> type recorded by the suite (the README's table of topics)
SUITE_TOPICS = {
    "/limb_states": "sensor_msgs/msg/JointState",
    "/actuator_setpoints": "sensor_msgs/msg/JointState",
    "/ee_pose": "geometry_msgs/msg/PoseStamped",
    "/ee_wrench": "geometry_msgs/msg/WrenchStamped",
    "/cartesian_stiffness": "compliant_arm_msgs/msg/CartesianStiffness",
    "/controller_status": "compliant_arm_msgs/msg/ControllerStatus",
    "/stiffness_estimate": "compliant_arm_msgs/msg/StiffnessEstimate",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def message_class(type_name: str) -> Any:
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def have_suite_msgs() -> bool:
    """True when compliant_arm_msgs is built (not just its source directory on the path)."""
    try:
        module = importlib.import_module("compliant_arm_msgs.msg")
    except ImportError:
        return False
    return hasattr(module, "CartesianStiffness")


def _stamp(msg: Any, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id = "arm_base"


def make_message(type_name: str, i: int, rng: np.random.Generator) -> Any:
    """Message number i of a type, with random values (and some variation of strings and sizes)."""
    msg = message_class(type_name)()
    ns = BASE_NS + i * 1_000_000
    if hasattr(msg, "header"):
        _stamp(msg, ns)
    short = type_name.split("/")[-1]
    if short == "JointState":
        msg.name = ["limb_1", "limb_2", "limb_3"]
        msg.position, msg.velocity, msg.effort = (rng.normal(size=3).tolist() for _ in range(3))
        if i % 50 == 7:  # an empty effort array now and then
            msg.effort = []
        if i % 50 == 13:  # joints in another order
            msg.name = ["limb_3", "limb_1", "limb_2"]
    elif short == "PoseStamped":
        p, q = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = rng.normal(size=3).tolist()
        yaw = float(rng.uniform(-3, 3))
        q.z, q.w = float(np.sin(yaw / 2)), float(np.cos(yaw / 2))
    elif short == "WrenchStamped":
        f, t = msg.wrench.force, msg.wrench.torque
        f.x, f.y, f.z = rng.normal(size=3).tolist()
        t.x, t.y, t.z = rng.normal(size=3).tolist()
    elif short == "CartesianStiffness":
        msg.stiffness = rng.normal(size=9).tolist()
        msg.preload_wrench = rng.normal(size=3).tolist()
        msg.home_pose = rng.normal(size=3).tolist()
    elif short == "ControllerStatus":
        msg.mode = ["cartesian_stiffness", "force", "hold", "passive"][i % 4]
        for name in ("target_stiffness", "applied_stiffness", "joint_stiffness"):
            setattr(msg, name, rng.normal(size=9).tolist())
        for name in ("actuator_setpoints", "limb_lengths", "limb_forces"):
            setattr(msg, name, rng.normal(size=3).tolist())
        msg.condition_number = float(rng.uniform(1, 10))
        msg.stroke_saturated = [bool(b) for b in rng.integers(0, 2, 3)]
        msg.speed_saturated = [bool(b) for b in rng.integers(0, 2, 3)]
        msg.input_stale = bool(i % 3 == 0)
        msg.cycles = 10**12 + i
        msg.dropped_inputs = i // 7
        msg.fault = "" if i % 5 else f"limb {i % 3 + 1} stroke limit reached"
    elif short == "StiffnessEstimate":
        msg.stiffness = rng.normal(size=9).tolist()
        msg.stderr = rng.uniform(size=9).tolist()
        msg.residual_rms = float(rng.uniform())
        msg.samples = 1000 + i
        msg.window_start.sec, msg.window_start.nanosec = divmod(ns - 10**9, 10**9)
        msg.window_end.sec, msg.window_end.nanosec = divmod(ns, 10**9)
        msg.excitation = rng.uniform(size=3).tolist()
        msg.valid = bool(i % 2)
        msg.message = "" if i % 2 else "window too short"
    elif short == "DiagnosticArray":
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        status = DiagnosticStatus(level=bytes([i % 3]), name="limb_driver", message=f"ok {i}",
                                  hardware_id="sim")
        status.values = [KeyValue(key="rate", value=str(1000 + i))] * (i % 3)
        msg.status = [status]
    return msg


def leaves(msg: Any, prefix: str = "") -> dict[str, Any]:
    """Expected leaf values of a message by dotted path (nested messages flattened)."""
    out: dict[str, Any] = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            out.update(leaves(value, prefix + name + "."))
        else:
            out[prefix + name] = value
    return out


def wire_bytes(type_name: str, msg: Any) -> bytes:
    """CDR bytes as a publisher sends them: rclpy's serialize_message pads its buffer to an estimate."""
    data = serialize_message(msg)
    defs = parse_schema(type_name, ros2_schemas.message_definition(type_name))
    return data[:message_size(defs, type_name, data)]


def serialized(type_name: str, count: int, seed: int = 0) -> list[tuple[Any, bytes]]:
    """(message, wire bytes) of `count` messages of a type."""
    rng = np.random.default_rng(seed)
    defs = parse_schema(type_name, ros2_schemas.message_definition(type_name))
    out = []
    for i in range(count):
        msg = make_message(type_name, i, rng)
        data = serialize_message(msg)
        out.append((msg, data[:message_size(defs, type_name, data)]))
    return out
