"""StatusSchedule: where stiffness_controller's status report is made, the timer's tick or a cycle's slack.

Pure (no rclpy): a run is a sequence of events (a cycle publishing its setpoint, the timer's tick at
status_rate), and what is pinned is the decision: while cycles run, no report in the timer, each tick's
report made in a later cycle's slack before the next tick; while none runs, the timer reports at every
tick, as before; never more than one report per tick, and no tick's report put off past the next tick.
"""
from __future__ import annotations

import ast
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control.ros import slack_status
from compliant_arm_control.ros.slack_status import SLACK_WITHIN, StatusSchedule

PERIOD = 0.02  # status_rate 50 Hz
CYCLE = 0.001


def _run(cycles: list[float], ticks: list[float]):
    """Cycles and ticks at the given times [s]; each cycle's slack asks `take` right after it.
    Returns [(time, 'timer' | 'slack')] of the reports made, and the schedule."""
    schedule, last_cycle, reports = StatusSchedule(), -float("inf"), []
    for t, kind in sorted([(t, "cycle") for t in cycles] + [(t, "tick") for t in ticks]):
        if kind == "cycle":
            last_cycle = t
            if schedule.take():
                reports.append((t, "slack"))
        elif schedule.on_tick(t - last_cycle):
            reports.append((t, "timer"))
    return reports, schedule


def test_while_cycles_run_at_1_khz_every_report_is_made_in_the_next_cycles_slack():
    ticks = [0.0005 + PERIOD * k for k in range(50)]  # 1 s, ticks between cycles
    reports, schedule = _run([CYCLE * k for k in range(1001)], ticks)
    assert [kind for _t, kind in reports] == ["slack"] * 50
    assert all(0 < t - tick <= CYCLE for (t, _k), tick in zip(reports, ticks, strict=True))
    assert not schedule.owed


def test_while_no_cycle_runs_the_timer_reports_at_every_tick():
    ticks = [PERIOD * k for k in range(20)]
    reports, _ = _run([], ticks)
    assert reports == [(t, "timer") for t in ticks]


def test_a_nan_or_unknown_last_cycle_leaves_the_report_to_the_timer():
    schedule = StatusSchedule()
    assert schedule.on_tick(float("nan")) and schedule.on_tick(float("inf")) and not schedule.owed


def test_the_decision_imports_nothing():
    tree = ast.parse(Path(slack_status.__file__).read_text())
    imported = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [getattr(n, "module", None) for n in imported] == ["__future__"]


@settings(max_examples=500, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), max_size=300), st.floats(0.0, PERIOD), st.integers(1, 40))
def test_any_cycle_pattern_keeps_one_report_per_tick_and_none_in_front_of_a_running_loop(cycles, phase, n):
    ticks = [phase + PERIOD * k for k in range(n)]
    reports, schedule = _run(cycles, ticks)
    report_times = [t for t, _kind in reports]
    for i, tick in enumerate(ticks):
        since = min((tick - c for c in cycles if c <= tick), default=float("inf"))
        made_at_tick = (tick, "timer") in reports
        if since >= SLACK_WITHIN:  # no cycle within SLACK_WITHIN: the timer reports, as before the change
            assert made_at_tick
        # the report of this tick is made at it, or before the next tick (in a slack, or merged into the
        # next tick's report when no slack came: the cycles stopped)
        end = ticks[i + 1] if i + 1 < len(ticks) else float("inf")
        assert made_at_tick or any(tick < t <= end for t in report_times) or (i + 1 == len(ticks) and schedule.owed)
        # never more than one report between two ticks
        assert sum(tick <= t < end for t in report_times) <= 1
    for t, kind in reports:
        if kind == "slack":  # a slack report answers a tick that owed it, the last tick before it
            assert any(tick < t for tick in ticks)
    assert len(reports) <= len(ticks)
