"""ROS-free logic of limb_driver: input validation, real-time pacing and timing statistics.

Kept out of the node so it can be tested without ROS and the node only moves data.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from compliant_arm_control.safety import LIMB_NAMES  # the joint names of limb_states

WRENCH_FRAMES = ("", "arm_base")


@dataclass(frozen=True)
class SetpointDecision:
    """Outcome of one actuator_setpoints message: values to apply (limb order) or why it was refused."""

    setpoints: tuple[float, float, float] | None
    clamped: tuple[bool, bool, bool] = (False, False, False)
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.setpoints is not None


def in_stroke_setpoints(names: Sequence[str], positions: Sequence[float], stroke_min: float,
                        stroke_max: float) -> tuple[float, float, float] | None:
    """parse_setpoints' every-cycle case: r_des in the controller's limb order, all within the stroke (so
    finite, none clamped) -> the three floats; anything else -> None (parse_setpoints decides it)."""
    if len(positions) == 3 and tuple(names) == LIMB_NAMES:
        r1, r2, r3 = float(positions[0]), float(positions[1]), float(positions[2])
        if stroke_min <= r1 <= stroke_max and stroke_min <= r2 <= stroke_max and stroke_min <= r3 <= stroke_max:
            return r1, r2, r3
    return None


def parse_setpoints(names: Sequence[str], positions: Sequence[float], stroke_min: float,
                    stroke_max: float) -> SetpointDecision:
    """Check a JointState of r_des: exactly limb_1..3 (any order), finite; clamp to the stroke."""
    fast = in_stroke_setpoints(names, positions, stroke_min, stroke_max)
    if fast is not None:
        return SetpointDecision(fast)
    names = list(names)
    positions = list(positions)
    if sorted(names) != sorted(LIMB_NAMES):
        return SetpointDecision(None, reason=f"names must be {', '.join(LIMB_NAMES)} (any order), got {names}")
    if len(positions) != len(names):
        return SetpointDecision(None, reason=f"{len(names)} names but {len(positions)} positions")
    values = [0.0, 0.0, 0.0]
    clamped = [False, False, False]
    for name, value in zip(names, positions, strict=True):
        i = LIMB_NAMES.index(name)
        value = float(value)
        if not math.isfinite(value):
            return SetpointDecision(None, reason=f"{name} setpoint is {value}; it must be a finite number of metres")
        if value < stroke_min or value > stroke_max:
            clamped[i] = True
            value = min(max(value, stroke_min), stroke_max)
        values[i] = value
    reason = ""
    if any(clamped):
        out = [LIMB_NAMES[i] for i in range(3) if clamped[i]]
        reason = f"{', '.join(out)} outside the stroke [{stroke_min}, {stroke_max}] m, clamped"
    return SetpointDecision((values[0], values[1], values[2]), (clamped[0], clamped[1], clamped[2]), reason)


def parse_wrench(frame_id: str, fx: float, fy: float, mz: float) -> tuple[tuple[float, float, float] | None, str]:
    """Check an external wrench (arm_base, at the reference point): returns (wrench, '') or (None, reason)."""
    if frame_id not in WRENCH_FRAMES:
        return None, f"frame_id {frame_id!r} is not arm_base; give the wrench in arm_base at the reference point"
    values = (float(fx), float(fy), float(mz))
    if not all(math.isfinite(v) for v in values):
        return None, f"wrench (force.x, force.y, torque.z) = {values} is not finite"
    return values, ""


class Pacer:
    """Maps a monotonic clock to simulator steps so the simulation keeps real time on average.

    `due(now)` says how many steps to run now; after a stall longer than max_catch_up steps the missed
    time is skipped (counted in `overruns`, added to `slip`) instead of running a burst of steps.
    """

    def __init__(self, period: float, start: float, max_catch_up: int = 5):
        if not period > 0.0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self.period = period
        self.start = start
        self.max_catch_up = max(1, int(max_catch_up))
        self.steps = 0
        self.skipped_steps = 0
        self.overruns = 0

    @property
    def slip(self) -> float:
        """Wall time skipped so far [s]: simulated time + slip = elapsed wall time."""
        return self.skipped_steps * self.period

    def due(self, now: float) -> int:
        """Number of steps to run now (0 when early)."""
        target = int((now - self.start) / self.period) - self.skipped_steps
        count = target - self.steps
        if count > self.max_catch_up:
            self.skipped_steps += count - self.max_catch_up
            self.overruns += 1
            count = self.max_catch_up
        return max(count, 0)

    def ideal_time(self, step_index: int) -> float:
        """Wall time at which step `step_index` (1-based count of steps done) was due."""
        return self.start + (step_index + self.skipped_steps) * self.period

    def done(self, count: int = 1) -> None:
        self.steps += count


class TimingMonitor:
    """Publication times over a window: achieved rate and lateness / interval statistics."""

    def __init__(self, period: float, window: int = 2000):
        self.period = period
        self._times: deque[float] = deque(maxlen=window)
        self._lateness: deque[float] = deque(maxlen=window)

    def record(self, now: float, ideal: float) -> None:
        self._times.append(now)
        self._lateness.append(now - ideal)

    def summary(self) -> dict[str, float]:
        """rate [Hz], interval_p99_dev [s] (|interval - period|), lateness_p50/p99/max [s], and
        lateness_max_ideal: the monotonic time the worst step was due (NaN with fewer than 3 steps).

        In numpy: once a second on the loop's thread, sorting 2 x 2000 Python floats took 0.4-0.5 ms."""
        n = len(self._times)
        if n < 3:
            return {"rate": 0.0, "interval_p99_dev": 0.0, "lateness_p50": 0.0, "lateness_p99": 0.0,
                    "lateness_max": 0.0, "lateness_max_ideal": math.nan}
        times = np.fromiter(self._times, float, n)
        late = np.fromiter(self._lateness, float, n)
        worst = int(np.argmax(late))
        intervals = np.sort(np.abs(np.diff(times) - self.period))
        ordered = np.sort(late)
        return {
            "rate": (n - 1) / (times[-1] - times[0]) if times[-1] > times[0] else 0.0,
            "interval_p99_dev": _percentile(intervals, 0.99),
            "lateness_p50": _percentile(ordered, 0.5),
            "lateness_p99": _percentile(ordered, 0.99),
            "lateness_max": float(ordered[-1]),
            "lateness_max_ideal": float(times[worst] - late[worst]),
        }


def _percentile(sorted_values: Sequence[float], q: float) -> float:
    if len(sorted_values) == 0:
        return 0.0
    index = min(len(sorted_values) - 1, max(0, int(math.ceil(q * len(sorted_values))) - 1))
    return float(sorted_values[index])
