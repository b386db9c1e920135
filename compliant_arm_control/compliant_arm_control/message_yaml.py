"""A ROS message as the YAML `ros2 topic echo` prints (rosidl_runtime_py.message_to_yaml's rules),
for installs without rosidl_runtime_py; and the rate statistics of `ros2 topic hz`. No rclpy.

`message_to_yaml(msg, truncate_length=128, no_arr=False, no_str=False, flow_style=False)`: fields in
declaration order; arrays, strings and bytes longer than truncate_length cut with '...'; no_arr /
no_str replace arrays / strings by a `<sequence type: ..., length: n>` / `<string length: <n>>` note.
`RateMeter`: the intervals between messages over a window, reported once per second of message
time as average rate, min, max, std dev and window (ros2topic's ROSTopicHz).
"""
from __future__ import annotations

import math
import sys
from collections import OrderedDict, deque
from typing import Any

import yaml

DEFAULT_TRUNCATE_LENGTH = 128  # ros2topic echo's default


class _Dumper(yaml.SafeDumper):
    """Keeps field order (rosidl_runtime_py registers the same representer for OrderedDict)."""


_Dumper.add_representer(
    OrderedDict, lambda dumper, data: yaml.nodes.MappingNode(
        "tag:yaml.org,2002:map", [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]))


def is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types") and hasattr(value, "__slots__")


def _array_note(value: Any, type_text: str) -> str:
    """rosidl_runtime_py's abbreviation of an array field (type text as get_fields_and_field_types)."""
    if type_text.startswith("sequence<"):
        inner = type_text[len("sequence<"):-1]
        element, _, bound = inner.partition(", ")
        if bound:
            return f"<sequence type: {element}[{bound}], length: {len(value)}>"
        return f"<sequence type: {element}, length: {len(value)}>"
    element, _, size = type_text.rstrip("]").rpartition("[")
    return f"<array type: {element}[{size}]>"


def _convert(value: Any, type_text: str | None, truncate: int | None, no_arr: bool, no_str: bool) -> Any:
    if isinstance(value, (bytes, bytearray)):
        cut = truncate is not None and len(value) > truncate
        text = "".join(chr(c) for c in (value[:truncate] if cut else value))
        return text + "..." if cut else text
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        return value[:truncate] + "..." if truncate is not None and len(value) > truncate else value
    if isinstance(value, (bool, int, float)):
        return value
    if hasattr(value, "tolist") and not hasattr(value, "__len__"):  # a numpy scalar
        return value.tolist()
    if is_message(value):
        return message_to_ordereddict(value, truncate, no_arr, no_str)
    items = list(value.tolist() if hasattr(value, "tolist") else value)  # list, tuple, array, ndarray
    if no_arr and type_text is not None:
        return _array_note(items, type_text)
    cut = truncate is not None and len(items) > truncate
    out = [_convert(v, None, truncate, no_arr, no_str) for v in (items[:truncate] if cut else items)]
    return out + ["..."] if cut else out


def message_to_ordereddict(msg: Any, truncate_length: int | None = None, no_arr: bool = False,
                           no_str: bool = False) -> OrderedDict:
    out = OrderedDict()
    for name, type_text in msg.get_fields_and_field_types().items():
        out[name] = _convert(getattr(msg, name), type_text, truncate_length, no_arr, no_str)
    return out


def message_to_yaml(msg: Any, truncate_length: int | None = DEFAULT_TRUNCATE_LENGTH, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    return yaml.dump(message_to_ordereddict(msg, truncate_length, no_arr, no_str), Dumper=_Dumper,
                     allow_unicode=True, width=sys.maxsize, default_flow_style=flow_style)


def field_of(msg: Any, path: str) -> Any:
    """msg.a.b for path 'a.b'; AttributeError names the missing part."""
    value = msg
    for part in filter(None, path.split(".")):
        if not is_message(value) or part not in value.get_fields_and_field_types():
            raise AttributeError(f"no field {part!r} in {path!r}")
        value = getattr(value, part)
    return value


class RateMeter:
    """Message intervals over a window of `window` intervals (ros2topic hz's ROSTopicHz)."""

    def __init__(self, window: int = 10000):
        self.intervals: deque[int] = deque(maxlen=window)
        self.last_ns: int | None = None
        self.last_report_ns = 0

    def add(self, t_ns: int) -> None:
        if self.last_ns is None or t_ns < self.last_ns:  # first message, or time ran backwards
            self.intervals.clear()
        else:
            self.intervals.append(t_ns - self.last_ns)
        self.last_ns = t_ns

    def report(self) -> tuple[float, float, float, float, int] | None:
        """(rate Hz, min s, max s, std dev s, window) once a second of message time, else None."""
        if not self.intervals:
            return None
        if self.last_report_ns == 0:
            self.last_report_ns = self.last_ns
            return None
        if self.last_ns < self.last_report_ns + 1_000_000_000:
            return None
        self.last_report_ns = self.last_ns
        n = len(self.intervals)
        mean = sum(self.intervals) / n
        std = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        rate = 1e9 / mean if mean > 0 else 0.0
        return rate, min(self.intervals) * 1e-9, max(self.intervals) * 1e-9, std * 1e-9, n


def format_rate(report: tuple[float, float, float, float, int]) -> str:
    rate, lo, hi, std, n = report
    return f"average rate: {rate:.3f}\n\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s window: {n}"
