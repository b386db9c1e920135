"""The Cartesian stiffness ramp of the stiffness controller: K blended linearly into a new target.

Time here is the controller's sample clock (seconds of limb states worked off), not the wall clock.
"""

from __future__ import annotations

import math

import numpy as np

Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _rows(matrix: np.ndarray) -> Rows:
    """3x3 array -> rows of plain floats (for the scalar hot path)."""
    return tuple(tuple(float(v) for v in row) for row in np.asarray(matrix, dtype=float))  # type: ignore[return-value]


class StiffnessRamp:
    """K interpolated linearly from the value applied when a target arrives to that target over a ramp time."""

    def __init__(self, K: np.ndarray) -> None:
        self._start = np.array(K, dtype=float)
        self._target = np.array(K, dtype=float)
        self._start_rows = self._target_rows = _rows(self._target)
        self._t0 = 0.0
        self._duration = 0.0
        self._t_end = -math.inf

    @property
    def target(self) -> np.ndarray:
        return self._target.copy()

    def retarget(self, K: np.ndarray, now: float, duration: float) -> None:
        """Start ramping from the K applied at `now` to `K` over `duration` seconds."""
        start_rows = self.rows(now)
        target = np.array(K, dtype=float)
        start, target_rows = np.array(start_rows), _rows(target)
        self._start_rows, self._start, self._target, self._target_rows = start_rows, start, target, target_rows
        self._t0 = now
        self._duration = duration
        self._t_end = now + duration if duration > 0.0 else -math.inf

    def fraction(self, now: float) -> float:
        """Progress of the ramp in [0, 1]."""
        if now >= self._t_end:
            return 1.0
        return max((now - self._t0) / self._duration, 0.0)

    def value(self, now: float) -> np.ndarray:
        """K applied at `now`."""
        s = self.fraction(now)
        return self._target.copy() if s >= 1.0 else self._start + s * (self._target - self._start)

    def rows(self, now: float) -> Rows:
        """K applied at `now` as rows of plain floats (no allocation once the ramp is over).

        Interpolated in floats, not through value(): the loop asks every cycle, a flood of updates
        keeps it ramping, and the arrays cost as much as the rest of the control law."""
        s = self.fraction(now)
        if s >= 1.0:
            return self._target_rows
        return tuple(
            tuple(a + s * (b - a) for a, b in zip(start, target, strict=True))
            for start, target in zip(self._start_rows, self._target_rows, strict=True)
        )  # type: ignore[return-value]
