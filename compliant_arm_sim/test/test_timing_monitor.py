"""limb_driver's TimingMonitor: its statistics over the window, and when its worst step was due."""
from __future__ import annotations

import math

import pytest

from compliant_arm_sim.driver_core import TimingMonitor


def test_statistics_and_the_worst_steps_due_time_over_the_window():
    m = TimingMonitor(0.001, window=1000)
    late = [1e-4 * (i % 7) for i in range(1500)]
    late[1234] = 2.6e-3  # the worst step, due at 10 + 1.234 s
    for i, d in enumerate(late):
        m.record(10.0 + i * 0.001 + d, 10.0 + i * 0.001)
    s = m.summary()
    kept = sorted(late[500:])
    assert s["lateness_max"] == pytest.approx(2.6e-3)
    assert s["lateness_max_ideal"] == pytest.approx(11.234)
    assert s["lateness_p50"] == pytest.approx(kept[499]) and s["lateness_p99"] == pytest.approx(kept[989])
    assert s["rate"] == pytest.approx(999 / (late[-1] + 1.499 - 0.5 - late[500]))


def test_fewer_than_three_steps_report_nothing():
    m = TimingMonitor(0.001)
    m.record(1.0, 1.0)
    s = m.summary()
    assert s["lateness_max"] == 0.0 and math.isnan(s["lateness_max_ideal"])
