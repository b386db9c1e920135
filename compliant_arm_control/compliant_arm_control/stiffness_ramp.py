"""The Cartesian stiffness ramp of the stiffness controller: K blended linearly into a new target.

Time here is the controller's sample clock (seconds of limb states worked off), not the wall clock.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _rows(matrix: Any) -> Rows:
    """3x3 (array, rows or 9 values row-major) -> rows of plain floats (for the scalar hot path)."""
    if type(matrix) is list and len(matrix) == 9 and all(type(v) is float for v in matrix):
        flat = matrix  # the controller's parameter value: what numpy would give back, without it
    else:
        flat = np.asarray(matrix, dtype=float).ravel().tolist()
    return (tuple(flat[0:3]), tuple(flat[3:6]), tuple(flat[6:9]))  # type: ignore[return-value]


class StiffnessRamp:
    """K interpolated linearly from the value applied when a target arrives to that target over a ramp time.

    Kept as rows of plain floats (a retarget runs per update, up to a 100 Hz stream); arrays on request."""

    def __init__(self, K: Any) -> None:
        self._start_rows = self._target_rows = _rows(K)
        self._t0 = 0.0
        self._duration = 0.0
        self._t_end = -math.inf

    @property
    def target(self) -> np.ndarray:
        return np.array(self._target_rows)

    @property
    def target_rows(self) -> Rows:
        return self._target_rows

    def retarget(self, K: Any, now: float, duration: float) -> None:
        """Start ramping from the K applied at `now` to `K` over `duration` seconds."""
        self._start_rows, self._target_rows = self.rows(now), _rows(K)
        self._t0 = now
        self._duration = duration
        self._t_end = now + duration if duration > 0.0 else -math.inf

    def fraction(self, now: float) -> float:
        """Progress of the ramp in [0, 1]."""
        if now >= self._t_end:
            return 1.0
        return max((now - self._t0) / self._duration, 0.0)

    def value(self, now: float) -> np.ndarray:
        """K applied at `now` (start + s (target - start), as rows() computes it)."""
        return np.array(self.rows(now))

    def rows(self, now: float) -> Rows:
        """K applied at `now` as rows of plain floats (no allocation once the ramp is over).

        Interpolated in floats: the loop asks every cycle, a flood of updates keeps it ramping, and
        arrays cost as much as the rest of the control law."""
        s = self.fraction(now)
        if s >= 1.0:
            return self._target_rows
        return tuple(
            tuple(a + s * (b - a) for a, b in zip(start, target, strict=True))
            for start, target in zip(self._start_rows, self._target_rows, strict=True)
        )  # type: ignore[return-value]
