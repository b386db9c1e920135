"""The player's publishers: one per played topic, of the bag's type, with the QoS rosbag2 would use
(adapted from the recorded offers, or the user's override)."""
from __future__ import annotations

import importlib
import sys
from collections.abc import Mapping
from typing import Any

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ..playback_schedule import select_topics
from ..ros2_schemas import type_hash

PUBLISHER_DEPTH = 1000  # rosbag2 keeps 10; 1 s of a 1 kHz topic lets a reliable reader lag without loss
_POLICY_TYPES = {"history": HistoryPolicy, "reliability": ReliabilityPolicy, "durability": DurabilityPolicy,
                 "liveliness": LivelinessPolicy}


def message_class(type_name: str) -> Any:
    """The generated Python class of 'pkg/msg/Name' (ImportError/AttributeError when not built)."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def publisher_qos(offered: list[dict[str, Any]]) -> QoSProfile:
    """The recorded offers adapted as rosbag2 does: reliable / transient-local only if all offers were."""
    reliable = all(o.get("reliability") != "best_effort" for o in offered)
    latched = bool(offered) and all(o.get("durability") == "transient_local" for o in offered)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=PUBLISHER_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def override_qos(settings: Mapping[str, Any]) -> QoSProfile:
    """A profile from checked override settings (qos_overrides.read_qos_overrides), as ros2bag builds it."""
    kwargs: dict[str, Any] = {}
    for key, value in settings.items():
        if key in _POLICY_TYPES:
            kwargs[key] = _POLICY_TYPES[key].get_from_short_key(value)
        elif isinstance(value, dict):
            kwargs[key] = Duration(seconds=value["sec"], nanoseconds=value["nsec"])
        else:
            kwargs[key] = value
    return QoSProfile(**kwargs)


def make_publishers(node: Any, source: Any, args: Any, overrides: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """topic -> publisher for the topics the options select and whose type is installed (the others are
    named on stderr, with why)."""
    excluded = list(args.exclude_topics) + (["/clock"] if args.clock else [])
    names = select_topics(source.topics, args.topics, args.regex, args.exclude_regex, excluded)
    publishers = {}
    for name in names:
        topic = source.topics[name]
        try:
            msg_type = message_class(topic.type_name)
        except (ImportError, AttributeError, ValueError) as exc:
            print(f"player: ignoring topic {name}: type {topic.type_name} is not available ({exc})", file=sys.stderr)
            continue
        installed = type_hash(topic.type_name)
        if topic.type_hash and installed and topic.type_hash != installed:
            print(f"player: warning: {name}: the bag's {topic.type_name} is not the installed one "
                  f"(type hash {topic.type_hash[:15]}… recorded, {installed[:15]}… installed); "
                  "subscribers may fail to decode it", file=sys.stderr)
        qos = override_qos(overrides[name]) if name in overrides else publisher_qos(topic.offered_qos)
        publishers[name] = node.create_publisher(msg_type, name, qos)
    for name, why in source.skipped.items():
        print(f"player: ignoring topic {name}: {why}", file=sys.stderr)
    for name in sorted(set(overrides) - set(publishers)):
        print(f"player: warning: the QoS override for {name} matches no played topic", file=sys.stderr)
    return publishers
