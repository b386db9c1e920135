"""Standard errors of the online stiffness estimate from the spread of its recent estimates (pure numpy).

Under operator motion the error of a window's K-hat is systematic: it depends on where in the operator's
cycle the window falls (the window's mean pose and the shape of its motion), and it changes only from one
window to the next. Inside one window that error is invisible: the least-squares residual is orthogonal
to the regressor, and the part of the score that varies slower than the window is absorbed into K-hat
itself. So no within-window error (white, Newey-West at any bandwidth, batch means over sub-windows)
sees it; measured on the simulated suite they claim 0.06-0.5 of the true spread (docs/estimate_errors.md).
What does see it is the thing it is: the scatter of the estimates of recent disjoint windows of the same
length. The published error is the larger of that scatter and the within-window Newey-West error, so it
is never below what the noise alone explains and it needs no model of the operator.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

SPREAD_WINDOWS = 4  # disjoint windows whose scatter is the error: 3 degrees of freedom, 4 window lengths of history
MIN_SPREAD_WINDOWS = 2  # fewer: only the within-window error is known
HISTORY = 8192  # estimates kept: 13 min at 10 Hz, so SPREAD_WINDOWS disjoint windows up to window_s = 200 s


class EstimateHistory:
    """Recent valid estimates (window start, end, length, K-hat), newest last."""

    def __init__(self, windows: int = SPREAD_WINDOWS, capacity: int = HISTORY) -> None:
        if windows < MIN_SPREAD_WINDOWS:
            raise ValueError(f"windows must be at least {MIN_SPREAD_WINDOWS}, got {windows}")
        self.windows = windows
        self._entries: deque[tuple[float, float, float, np.ndarray]] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self._entries)

    def add(self, t_start: float, t_end: float, length: float, stiffness: np.ndarray) -> None:
        """Record one valid estimate; older ones that end after this one's end (a clock reset) are dropped."""
        while self._entries and self._entries[-1][1] >= t_end:
            self._entries.pop()
        self._entries.append((float(t_start), float(t_end), float(length), np.array(stiffness, dtype=float)))

    def disjoint_estimates(self, t_end: float, length: float) -> list[np.ndarray]:
        """K-hat of up to `windows` disjoint windows of `length`, newest first, walking back from t_end;
        estimates older than (windows + 1) window lengths are not used (the arm may have changed since)."""
        oldest = t_end - (self.windows + 1) * length
        picked: list[np.ndarray] = []
        before = math.inf  # the next pick must end before the last pick started
        for start, end, entry_length, stiffness in reversed(self._entries):
            if end < oldest or len(picked) == self.windows:
                break
            if end > t_end or end >= before or not math.isclose(entry_length, length, rel_tol=1e-9):
                continue
            picked.append(stiffness)
            before = start
        return picked

    def spread(self, t_end: float, length: float) -> np.ndarray | None:
        """Sample standard deviation (3, 3) of the disjoint estimates, None with fewer than two."""
        picked = self.disjoint_estimates(t_end, length)
        if len(picked) < MIN_SPREAD_WINDOWS:
            return None
        return np.std(picked, axis=0, ddof=1)

    def clear(self) -> None:
        self._entries.clear()


def published_stderr(within_window: np.ndarray, spread: np.ndarray | None) -> np.ndarray:
    """The error claimed for one window's K-hat: the larger of the within-window (Newey-West) error and
    the scatter of recent disjoint windows, entry by entry; the within-window one alone until there is
    a scatter."""
    if spread is None:
        return np.array(within_window, dtype=float)
    return np.maximum(within_window, spread)
