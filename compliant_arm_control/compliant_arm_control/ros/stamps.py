"""Header stamps from nanosecond and second counts."""
from __future__ import annotations

import math
from typing import Any

from builtin_interfaces.msg import Time


def set_stamp(header: Any, stamp_ns: int) -> None:
    """Write a stamp in ns into `header` in place (no new Time per 1 kHz message); floor division keeps
    nanosec in [0, 1e9) below zero too."""
    header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)


def time_from_ns(stamp_ns: int) -> Time:
    """A builtin_interfaces/Time of a nanosecond count."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def time_from_seconds(seconds: float) -> Time:
    """A builtin_interfaces/Time of a time in seconds; zero when it is not finite (no time yet)."""
    if not math.isfinite(seconds):
        return Time()
    return time_from_ns(int(round(seconds * 1e9)))
