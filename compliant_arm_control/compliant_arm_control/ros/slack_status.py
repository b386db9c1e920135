"""When stiffness_controller makes its status report: in a cycle's slack while cycles run, else in its timer.

The report (the stale-input check, controller_status, /diagnostics every DIAGNOSTICS_PERIOD) takes
0.1-0.5 ms of the loop's thread. Made in the status timer, a limb state arriving while it ran waited for
it. Now the timer still fires at status_rate, but while a cycle ran within SLACK_WITHIN it only marks the
report owed (`on_tick` False); the next cycle takes it (`take`) right after its setpoint is published and
makes it as that slack's one piece of work. So the reports keep the timer's rate, each a cycle late or so.
The timer makes the report itself (`on_tick` True) when no cycle ran within SLACK_WITHIN (input stale,
stopped or not started: no slack is coming, and the hold setpoints are the timer's), or when the report
it marked at its previous tick is still owed (the cycles stopped right after it, or every slack since was
taken): one report per tick at most, and none put off by more than one tick.
Pure (no rclpy): the node asks, and does the work where the answer says.
"""
from __future__ import annotations

# [s] a cycle this recent means the next one (1 ms apart at 1 kHz) will come: the report waits for its slack
SLACK_WITHIN = 0.003


class StatusSchedule:
    """The status report's place: the timer's tick or a cycle's slack (see the module docstring)."""

    __slots__ = ("owed", "_within")

    def __init__(self, slack_within: float = SLACK_WITHIN) -> None:
        self.owed = False  # a tick marked the report for the next cycle's slack
        self._within = float(slack_within)

    def on_tick(self, since_last_cycle: float) -> bool:
        """At the timer's tick, `since_last_cycle` [s] after the last cycle's setpoint: True if the timer
        makes the report now, False if it is owed to the next cycle's slack."""
        if self.owed or not since_last_cycle < self._within:  # (NaN: no cycle known, the timer's)
            self.owed = False
            return True
        self.owed = True
        return False

    def take(self) -> bool:
        """In a cycle's slack: True, once, if a tick owes the report to it."""
        if self.owed:
            self.owed = False
            return True
        return False
