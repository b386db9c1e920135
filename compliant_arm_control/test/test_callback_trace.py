"""The executor-thread tracer (ros/callback_trace.py): what it notes as an incident, with the calls before it."""
from __future__ import annotations

import json
from types import SimpleNamespace

from compliant_arm_control.ros import callback_trace
from compliant_arm_control.ros.callback_trace import CallbackTrace

MS = 1_000_000


def test_a_long_callback_and_a_late_timer_are_incidents_with_the_calls_before_them():
    trace = CallbackTrace(threshold_ns=MS)
    step = trace.register("limb_driver timer step", period_ns=MS)
    batch = trace.register("wrench_estimator timer batch")
    trace._note(step, 0, 100_000)
    trace._note(batch, 200_000, 1_900_000)  # 1.7 ms: longer than the threshold
    trace._note(step, 2_500_000, 2_600_000)  # 2.5 ms after the previous start: later than period + threshold
    trace._note(step, 3_500_000, 3_600_000)  # on time
    report = trace.report()
    assert [i["why"] for i in report["incidents"]] == [
        "wrench_estimator timer batch ran 1.700 ms",
        "limb_driver timer step started 2.500 ms after its previous start"]
    assert [c["callback"] for c in report["incidents"][1]["calls"]] == [
        "limb_driver timer step", "wrench_estimator timer batch", "limb_driver timer step"]
    assert report["callbacks"]["limb_driver timer step"] == {"calls": 3, "mean_us": 100.0, "longest_ms": 0.1}


def test_tracing_is_off_without_the_variable_and_wraps_every_callback_with_it(monkeypatch, tmp_path):
    calls = []
    timer = SimpleNamespace(callback=lambda: calls.append("tick"), timer_period_ns=MS)
    node = SimpleNamespace(get_name=lambda: "limb_driver", timers=[timer], subscriptions=[], services=[])
    monkeypatch.delenv(callback_trace.ENV_FILE, raising=False)
    assert callback_trace.install([node]) is None
    monkeypatch.setenv(callback_trace.ENV_FILE, str(tmp_path / "trace"))
    monkeypatch.setenv(callback_trace.ENV_NODE, "stiffness_controller")
    assert callback_trace.install([node]) is None  # another process's node named
    monkeypatch.setenv(callback_trace.ENV_NODE, "limb_driver")
    trace = callback_trace.install([node])
    timer.callback()
    assert calls == ["tick"]
    callback_trace.write(trace)
    (written,) = tmp_path.glob("trace.*.json")
    (label, counts), = json.loads(written.read_text())["callbacks"].items()
    assert label.startswith("limb_driver timer ") and counts["calls"] == 1
