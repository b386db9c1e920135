"""Callback-duration tracer for the executor thread (off unless COMPLIANT_ARM_CALLBACK_TRACE names a file).

It answers "what ran on the loop's thread just before a step was late": every timer, subscription
and service callback of the process's nodes is wrapped (rclpy's EventsExecutor looks `callback` up
on each call) to note its start and end (time.monotonic_ns) in a ring of the last RING calls. When a
callback lasts longer than the threshold, or a timer starts later than its period plus the threshold
after its previous start, the ring is copied out as one incident. At shutdown the incidents, the
per-callback counts and totals are written as JSON to the file named, suffixed `.<pid>.json`.
Cost: about 1 µs per callback.

    COMPLIANT_ARM_CALLBACK_TRACE=/tmp/trace COMPLIANT_ARM_CALLBACK_TRACE_MS=1.0 \
        COMPLIANT_ARM_CALLBACK_TRACE_NODE=limb_driver python benchmarks/soak.py --minutes 3
"""
from __future__ import annotations

import json
import os
import time
from array import array
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

ENV_FILE = "COMPLIANT_ARM_CALLBACK_TRACE"
ENV_THRESHOLD_MS = "COMPLIANT_ARM_CALLBACK_TRACE_MS"
ENV_NODE = "COMPLIANT_ARM_CALLBACK_TRACE_NODE"  # trace only the process that runs this node
RING = 48
MAX_INCIDENTS = 5000
LONG, LATE = 0, 1  # why an incident was noted


class CallbackTrace:
    """The ring of recent calls and the incidents (see the module docstring)."""

    def __init__(self, threshold_ns: int):
        self.threshold = threshold_ns
        self.names: list[str] = []
        self.ring: deque[tuple[int, int, int]] = deque(maxlen=RING)  # start, end, callback
        # incidents as flat int64 records (at, callback, why, value, n, then n x (start, end, callback)):
        # Python objects kept for the run would grow the cyclic GC's work, and its full collections
        # stall the loop (a list of dicts here cost a 100 ms step)
        self.incidents = array("q")
        self.incident_count = 0
        self.counts: list[int] = []
        self.total_ns: list[int] = []
        self.longest_ns: list[int] = []
        self.last_start: dict[int, int] = {}
        self.periods: dict[int, int] = {}

    def register(self, name: str, period_ns: int | None = None) -> int:
        self.names.append(name)
        self.counts.append(0)
        self.total_ns.append(0)
        self.longest_ns.append(0)
        index = len(self.names) - 1
        if period_ns:
            self.periods[index] = period_ns
        return index

    def wrap(self, index: int, callback: Callable[..., Any]) -> Callable[..., Any]:
        clock, note = time.monotonic_ns, self._note

        def traced(*args):
            start = clock()
            try:
                return callback(*args)
            finally:
                note(index, start, clock())
        return traced

    def _note(self, index: int, start: int, end: int) -> None:
        self.ring.append((start, end, index))
        duration = end - start
        self.counts[index] += 1
        self.total_ns[index] += duration
        if duration > self.longest_ns[index]:
            self.longest_ns[index] = duration
        why, value = -1, 0
        if duration > self.threshold:
            why, value = LONG, duration
        period = self.periods.get(index)
        if period is not None:
            last = self.last_start.get(index)
            self.last_start[index] = start
            if why < 0 and last is not None and start - last > period + self.threshold:
                why, value = LATE, start - last
        if why >= 0 and self.incident_count < MAX_INCIDENTS:
            self.incident_count += 1
            self.incidents.extend((start, index, why, value, len(self.ring)))
            for call in self.ring:
                self.incidents.extend(call)

    def report(self) -> dict:
        return {"threshold_ms": self.threshold / 1e6, "clock": "CLOCK_MONOTONIC ns",
                "wall_minus_monotonic_ns": time.time_ns() - time.monotonic_ns(),
                "callbacks": {n: {"calls": c, "mean_us": t / c / 1e3 if c else 0.0, "longest_ms": lg / 1e6}
                              for n, c, t, lg in zip(self.names, self.counts, self.total_ns, self.longest_ns,
                                                     strict=True)},
                "incidents": self._incidents()}

    def _incidents(self) -> list[dict]:
        out, data, k = [], self.incidents, 0
        while k < len(data):
            at, index, why, value, n = data[k:k + 5]
            calls = data[k + 5:k + 5 + 3 * n]
            k += 5 + 3 * n
            text = (f"{self.names[index]} ran {value / 1e6:.3f} ms" if why == LONG else
                    f"{self.names[index]} started {value / 1e6:.3f} ms after its previous start")
            out.append({"at_ns": at, "why": text, "calls": [
                {"start_ns": calls[j], "ms": (calls[j + 1] - calls[j]) / 1e6, "callback": self.names[calls[j + 2]]}
                for j in range(0, len(calls), 3)]})
        return out


def _label(node: Any, kind: str, entity: Any) -> str:
    target = getattr(entity, "topic_name", None) or getattr(entity, "srv_name", None)
    callback = getattr(entity, "callback", None)
    function = getattr(callback, "__qualname__", type(callback).__name__)
    return f"{node.get_name()} {kind} {target or function}"


def install(nodes: Sequence[Any]) -> CallbackTrace | None:
    """Wrap every callback of `nodes` when ENV_FILE is set; None (nothing changed) otherwise."""
    if not os.environ.get(ENV_FILE):
        return None
    only = os.environ.get(ENV_NODE)
    if only and only not in [node.get_name() for node in nodes]:
        return None
    trace = CallbackTrace(int(float(os.environ.get(ENV_THRESHOLD_MS, "1.0")) * 1e6))
    for node in nodes:
        for kind, entities in (("timer", node.timers), ("subscription", node.subscriptions),
                               ("service", node.services)):
            for entity in entities:
                period = getattr(entity, "timer_period_ns", None) if kind == "timer" else None
                index = trace.register(_label(node, kind, entity), period)
                entity.callback = trace.wrap(index, entity.callback)
    return trace


def write(trace: CallbackTrace | None) -> None:
    """The trace's report to ENV_FILE + '.<pid>.json' (nothing when tracing is off)."""
    if trace is not None:
        with open(f"{os.environ[ENV_FILE]}.{os.getpid()}.json", "w") as f:
            json.dump(trace.report(), f)
