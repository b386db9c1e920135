"""Topic names as users write them: the one resolver of the suite (exact, '/name', or a unique '…/name')."""
from __future__ import annotations

from collections.abc import Sequence

from .bag_errors import BagError, MissingTopicError


def resolve_topic(name: str, topics: Sequence[str]) -> str:
    """The bag topic a requested name means: exact, '/name', or a unique '…/name'."""
    if name in topics:
        return name
    if not name.startswith("/") and "/" + name in topics:
        return "/" + name
    suffix = name if name.startswith("/") else "/" + name
    matches = [t for t in topics if t.endswith(suffix)]
    if len(matches) == 1:
        return matches[0]
    if matches:
        raise BagError(f"topic {name!r} is ambiguous: {', '.join(sorted(matches))}; give the full name")
    raise MissingTopicError(name)


def topic_matches(name: str, topic: str) -> bool:
    return topic == name or topic.endswith(name if name.startswith("/") else "/" + name)
