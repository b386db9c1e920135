"""What read_bag returns: one TopicData (arrays) per topic, in a BagData keyed by topic name."""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bag_errors import MissingTopicError
from .bag_topics import resolve_topic


@dataclass
class TopicData:
    """All messages of one topic as arrays (fields described on read_bag)."""

    topic: str
    type_name: str
    log_time: np.ndarray
    publish_time: np.ndarray
    fields: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.log_time)

    def __getitem__(self, key: str) -> Any:
        try:
            return self.fields[key]
        except KeyError:
            raise KeyError(f"{self.topic} ({self.type_name}) has no field {key!r}; "
                           f"fields: {', '.join(sorted(self.fields))}") from None

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__") or name == "fields":
            raise AttributeError(name)
        try:
            return self.fields[name]
        except KeyError:
            raise AttributeError(f"{self.topic} ({self.type_name}) has no field {name!r}; "
                                 f"fields: {', '.join(sorted(self.fields))}") from None


class BagData(dict):
    """topic -> TopicData; relative names resolve to '/name'. `warnings` lists data lost on reading,
    `topics_seen` every topic the bag's channels name (read or not)."""

    def __init__(self, *args: Any, warnings_: Sequence[str] = (), files: Sequence[Path] = (),
                 topics_seen: Iterable[str] = ()):
        super().__init__(*args)
        self.warnings = list(warnings_)
        self.files = list(files)
        self.topics_seen = sorted(topics_seen)

    def __missing__(self, key: str) -> TopicData:
        by_topic = {v.topic: v for v in self.values()}
        try:
            return by_topic[resolve_topic(key, list(by_topic))]
        except MissingTopicError:
            raise MissingTopicError(f"topic {key!r} is not in this data; topics: "
                                    f"{', '.join(sorted(self)) or 'none'}") from None
