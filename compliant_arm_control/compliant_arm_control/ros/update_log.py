"""Parameter-update log lines of a node, rate-limited (the logger is rclpy's, or anything with
info() and warning())."""
from __future__ import annotations


class UpdateLog:
    """Log lines about parameter updates, at most one per `period`; the ones in between are summed up.

    An rclpy log call inspects the caller's source (about 1 ms), and updates run in the control thread:
    a flood of them (a GUI slider) must not stall the 1 kHz loop.
    """

    def __init__(self, logger, period: float = 1.0) -> None:
        self._logger = logger
        self._period = period
        self._last = -float("inf")
        self._accepted: set[str] = set()
        self._accepted_count = 0
        self._caveat = ""
        self._refused_count = 0
        self._last_refusal = ""

    def accepted(self, names, now: float, caveat: str = "") -> None:
        """`caveat`: the reason of an accepted update (rclpy drops it on success, so the log keeps it)."""
        self._accepted.update(names)
        self._accepted_count += 1
        self._caveat = caveat or self._caveat
        self.flush(now)

    def refused(self, names, reason: str, now: float) -> None:
        self._refused_count += 1
        self._last_refusal = f"{sorted(names)}: {reason}"
        self.flush(now)

    def flush(self, now: float) -> None:
        """Write what is pending if the last line is `period` old (call from a timer too)."""
        if now - self._last < self._period or not (self._accepted_count or self._refused_count):
            return
        self._last = now
        if self._accepted_count:
            self._logger.info(f"accepted {self._accepted_count} parameter update(s) of {sorted(self._accepted)}")
        if self._caveat:
            self._logger.warning(f"accepted with a caveat: {self._caveat}")
        if self._refused_count:
            self._logger.warning(f"refused {self._refused_count} parameter update(s); last {self._last_refusal}")
        self._accepted, self._accepted_count, self._refused_count, self._caveat = set(), 0, 0, ""
