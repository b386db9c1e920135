"""The soak's fault schedule and per-fault judging (tools/soak_faults.py), and its whole-window verdict
(tools/soak_verdict.py), on synthetic 1 kHz streams whose answers are known."""
from __future__ import annotations

import math

import numpy as np
import pytest
from soak_faults import (
    RECORDER_LOSS_LIMIT_S,
    Fault,
    FaultEvent,
    Streams,
    environment_restore_ns,
    excused_intervals,
    fault_schedule,
    implied_actuator_positions,
    intervals_outside,
    judge_fault,
    largest_gap,
    recorder_loss,
    recovered_at,
    restart_reference,
    setpoint_step_at_recovery,
)
from soak_monitor import MemorySeries, pooled_slope
from soak_verdict import failures, judged_reports, lateness_outside, wall_clock_failures

S = 1_000_000_000
COMPOSED = [("arm_container", ("limb_driver", "stiffness_controller", "wrench_estimator")),
            ("stiffness_estimator", ("stiffness_estimator",)), ("arm_markers", ("arm_markers",)), ("recorder", ())]
SEPARATE = [("limb_driver", ("limb_driver",)), ("wrench_estimator", ("wrench_estimator",)),
            ("stiffness_controller", ("stiffness_controller",)), ("stiffness_estimator", ("stiffness_estimator",)),
            ("arm_markers", ("arm_markers",)), ("recorder", ())]


def test_schedule_hits_each_process_once_in_order_and_evenly():
    faults = fault_schedule(120.0, COMPOSED)
    assert [(f.kind, f.target) for f in faults] == [
        ("pause", "arm_container"), ("malformed", "arm_container"), ("flood", "arm_container"),
        ("kill", "stiffness_estimator"), ("kill", "arm_container"), ("kill", "recorder")]
    gaps = np.diff([f.at_s for f in faults])
    assert gaps == pytest.approx([100.0 / 6] * 5)
    assert faults[0].at_s == 10.0 and faults[-1].at_s + gaps[0] == pytest.approx(110.0)


def test_separate_layout_kills_both_estimators_and_the_controller_alone():
    kills = [f.target for f in fault_schedule(600.0, SEPARATE) if f.kind == "kill"]
    assert kills == ["wrench_estimator", "stiffness_estimator", "stiffness_controller", "recorder"]
    assert fault_schedule(600.0, SEPARATE)[0].target == "limb_driver"


def test_a_window_too_short_for_the_faults_says_how_long_it_must_be():
    with pytest.raises(ValueError, match=r"6 faults need a soak window of at least 92 s \(1.5 min\), got 60 s"):
        fault_schedule(60.0, COMPOSED)
    with pytest.raises(ValueError, match="stiffness_controller"):
        fault_schedule(600.0, [("limb_driver", ("limb_driver",))])


def test_largest_gap_counts_the_edges_of_the_window():
    t = np.array([2, 3, 7, 8]) * S
    assert largest_gap(t, 0, 10 * S) == 4.0
    assert largest_gap(t, 2 * S, 3 * S) == 1.0
    assert largest_gap(np.array([], np.int64), 0, 5 * S) == 5.0


def test_recovered_at_is_the_first_message_after_the_last_gap():
    t = np.concatenate([np.arange(0, 1000), np.arange(1200, 1250), np.arange(1400, 3000)]) * 1_000_000
    assert recovered_at(t, 500 * 1_000_000, 0.002, 3 * S) == 1400 * 1_000_000
    assert recovered_at(t, 1500 * 1_000_000, 0.002, 3 * S) == 1501 * 1_000_000
    assert recovered_at(t, 3 * S, 0.002, 4 * S) is None


def test_setpoint_step_from_the_held_setpoint_and_along_the_first_100_ms():
    log = np.concatenate([np.arange(0, 100), np.arange(300, 500)]) * 1_000_000
    pos = np.zeros((log.size, 3))
    pos[100:, 1] = 5e-5 + 1e-6 * np.arange(200)  # jump of 0.05 mm, then 1 um/ms
    assert setpoint_step_at_recovery(log, pos, 100 * 1_000_000, 300 * 1_000_000, None) == pytest.approx(5e-5)
    pos[150, 1] += 2e-4  # within the first 100 ms after recovery: a 0.2 mm kink
    assert setpoint_step_at_recovery(log, pos, 100 * 1_000_000, 300 * 1_000_000, None) == pytest.approx(2.01e-4)
    assert setpoint_step_at_recovery(log, pos, 0, 300 * 1_000_000, np.array([0.0, 5e-5, 0.0])) == pytest.approx(2.01e-4)


def test_the_soaks_own_environment_restore_ends_the_step_window():
    """The restarted driver's operator mode, asked back 20 ms after the loop is, pushes the arm: the
    setpoints' kink after that is the environment's, not the restart's step."""
    log = np.arange(0, 500) * 1_000_000
    pos = np.zeros((log.size, 3))
    pos[330:, 0] = 4.6e-3  # the operator's push, 30 ms after the first setpoint at 300 ms
    back, restore = 300 * 1_000_000, 320 * 1_000_000
    assert setpoint_step_at_recovery(log, pos, 100 * 1_000_000, back, None) == pytest.approx(4.6e-3)
    assert setpoint_step_at_recovery(log, pos, 100 * 1_000_000, back, None, until_ns=restore) == 0.0
    # asked before the loop was back: the whole window is judged
    assert setpoint_step_at_recovery(log, pos, 100 * 1_000_000, back, None, until_ns=200 * 1_000_000) == \
        pytest.approx(4.6e-3)
    event = FaultEvent(Fault("kill", "arm_container", 10.0), 0, 1_000_000_000, ("limb_driver", "stiffness_controller"),
                       {"restored": {"limb_driver": (True, "", 3.51, 1.5), "stiffness_controller": (True, "", 3.52, 3.5)}})
    assert environment_restore_ns(event) == 1_000_000_000 + 1_500_000_000
    old_form = FaultEvent(Fault("kill", "arm_container", 10.0), 0, 0, ("limb_driver",),
                          {"restored": {"limb_driver": (True, "", 2.0)}})
    assert environment_restore_ns(old_form) == 2_000_000_000
    assert environment_restore_ns(FaultEvent(Fault("kill", "recorder", 1.0), 0, 0, (), {})) is None


def test_implied_actuator_positions_invert_eq_23():
    lengths, forces = np.array([0.51, 0.72, 0.50]), np.array([17.51, -3.502, 0.0])
    r = implied_actuator_positions(lengths, forces, [1751.0] * 3, [0.508, 0.7184204896855323, 0.508])
    assert r == pytest.approx([0.002 + 0.01, 0.72 - 0.7184204896855323 - 0.002, -0.008])


def test_a_restarts_reference_is_the_first_answered_limb_state_the_bag_holds():
    """The recorder had not matched a restarted driver for its first state (soak of 2026-12-25 09:00: the
    fallback to the setpoint held before the kill judged a bumpless restart a 4.6 mm step)."""
    ms = 1_000_000
    lengths = np.array([[0.508, 0.7184, 0.508], [0.509, 0.7184, 0.508], [0.51, 0.72, 0.5]])
    forces = np.array([[0.0, 0.0, 0.0], [1.751, 0.0, 0.0], [17.51, -3.502, 0.0]])
    kact, free = [1751.0] * 3, [0.508, 0.7184, 0.508]
    limb_stamps = np.array([6, 7, 8]) * ms
    for answered, row in ((np.array([6, 7, 8]), 0), (np.array([5, 6, 7, 8]), 0), (np.array([4, 5, 7, 8]), 1)):
        assert restart_reference(answered * ms, limb_stamps, lengths, forces, kact, free) == pytest.approx(
            implied_actuator_positions(lengths[row], forces[row], kact, free))
    # none held within RECOVERY_STEPS_S (0.1 s) of the first answer: no reference (the held setpoint is used)
    assert restart_reference(np.array([-200, 7]) * ms, limb_stamps, lengths, forces, kact, free) is None
    assert restart_reference(np.array([1, 2]) * ms, limb_stamps, lengths, forces, kact, free) is None
    assert restart_reference(np.array([], dtype=np.int64), limb_stamps, lengths, forces, kact, free) is None


def test_a_killed_recorder_may_lose_its_open_chunk_and_must_start_a_new_bag():
    parts = [(0, 9 * S), (12 * S, 30 * S)]
    assert recorder_loss(parts, 10 * S) == {"lost_before_kill_s": 1.0, "unrecorded_s": 2.0, "new_bag": True,
                                               "ok": True}
    assert not recorder_loss([(0, 8 * S), (12 * S, 30 * S)], 10 * S)["ok"]  # 2 s > the open chunk
    assert not recorder_loss([(0, 9.9 * S)], 10 * S)["ok"]  # never restarted
    assert RECORDER_LOSS_LIMIT_S < 2.0


def _streams(set_step=5e-5, driver_gap=False):
    """20 s at 1 kHz; the controller killed at 10 s and answering again from 13 s, its first answer
    `set_step` off the held setpoint; the estimate at 10 Hz, markers at 30 Hz all along."""
    limb = np.arange(0, 20_000) * 1_000_000
    if driver_gap:
        limb = limb[(limb < 11 * S) | (limb > 11.005 * S)]
    setp = limb[(limb < 10 * S) | (limb >= 13 * S)]
    pos = np.full((setp.size, 3), 1e-3)
    pos[setp >= 13 * S] += set_step
    log = {"limb_states": limb, "actuator_setpoints": setp, "ee_pose": limb,
           "stiffness_estimate": np.arange(0, 200) * 100_000_000, "arm_markers": np.arange(0, 600) * 33_333_333}
    stamps = dict(log)
    return Streams(log, stamps, pos, np.full((limb.size, 3), 0.5), np.zeros((limb.size, 3)), [(0, 20 * S)])


KILL_CONTROLLER = FaultEvent(Fault("kill", "stiffness_controller", 10.0), 10 * S, 10 * S + 1000,
                             ("stiffness_controller",))


def test_a_bumpless_controller_restart_passes_with_its_recovery_time():
    v = judge_fault(KILL_CONTROLLER, _streams(), SEPARATE, 19 * S)
    assert v["failures"] == []
    assert v["recovery_s"] == pytest.approx(3.0, abs=1e-5)
    assert v["setpoint_step_mm"] == pytest.approx(0.05)
    assert set(v["others"]) == {"limb_driver", "wrench_estimator", "stiffness_estimator", "arm_markers", "recorder"}


def test_a_setpoint_jump_at_restart_and_a_stalled_driver_fail():
    v = judge_fault(KILL_CONTROLLER, _streams(set_step=3e-4, driver_gap=True), SEPARATE, 19 * S)
    assert any("setpoint step 0.300 mm" in f for f in v["failures"]), v["failures"]
    assert any(f.startswith("kill stiffness_controller: limb_driver did not keep its loop: limb_states gap 7.0 ms")
               for f in v["failures"]), v["failures"]
    assert any("wrench_estimator did not keep its loop: ee_pose gap" in f for f in v["failures"])


def test_a_fault_whose_output_never_returns_fails():
    s = _streams()
    s.log["actuator_setpoints"] = s.log["actuator_setpoints"][s.log["actuator_setpoints"] < 10 * S]
    v = judge_fault(KILL_CONTROLLER, s, SEPARATE, 19 * S)
    assert v["recovery_s"] is None and "kill stiffness_controller: actuator_setpoints never came back" in v["failures"]


def test_only_faults_that_stop_the_loop_or_recording_are_excused():
    kill = judge_fault(KILL_CONTROLLER, _streams(), SEPARATE, 19 * S)
    flood = FaultEvent(Fault("flood", "stiffness_controller", 5.0), 5 * S, 6 * S, ("stiffness_controller",))
    (lo, hi), = excused_intervals([KILL_CONTROLLER, flood], [kill, {"recovery_s": 0.0}])
    assert (lo, hi) == (pytest.approx(9.9 * S), pytest.approx(14 * S, abs=10))
    t = np.array([0, 1, 2, 9, 15, 16]) * S
    assert list(intervals_outside(t, [(int(9.9 * S), 14 * S)])) == [S, S, 7 * S, S]


def test_wall_clock_verdict_judges_lateness_and_answer_latency_at_2_ms():
    ok = {"answers": 100, "max_ms": 1.9, "over_2ms": 0, "p99_ms": 1.0}
    assert wall_clock_failures(1.99, ok) == []
    assert wall_clock_failures(2.01, ok) == ["limb_driver published up to 2.010 ms late (limit 2 ms; its timing monitor)"]
    late = {"answers": 100, "max_ms": 2.5, "over_2ms": 3, "p99_ms": 2.1}
    assert wall_clock_failures(1.0, late) == [
        "controller answer latency up to 2.500 ms, 3 answer(s) over 2 ms (p99 2.100 ms)"]
    assert wall_clock_failures(math.nan, ok)  # no report is no evidence: it fails


def test_lateness_reports_that_cover_an_excused_interval_are_left_out():
    reports = [(t * S, us) for t, us in ((4, 900), (5, 1500), (12, 9000), (20, 1100))]
    assert lateness_outside(reports, (0, 30 * S), [(10 * S, 11 * S)]) == 1500
    assert lateness_outside(reports, (0, 30 * S), []) == 9000
    assert math.isnan(lateness_outside(reports, (40 * S, 50 * S), []))


def _summary(**over):
    ok_gaps = {"largest_ms": 1.0, "over_2ms": 0, "intervals": 10}
    rec = {"limb_states": {"stamp_gaps": ok_gaps, "duplicates": 0}, "actuator_setpoints": {"stamp_gaps": ok_gaps},
           "answer_latency": {"answers": 10, "max_ms": 0.5, "over_2ms": 0, "p99_ms": 0.4},
           "last_bag_counts": {"limb_states": 10}, "proven_drops": 0, "unexplained_missing": 0}
    summary = {"memory": {"limb_driver": {"judged": True, "slope_mb_per_min": 0.1},
                          "recorder (restarted)": {"judged": False, "slope_mb_per_min": float("nan")}},
               "recording": rec, "driver_lateness_max_us": 800.0, "recorder_counts": {"/limb_states": 10},
               "recorder_exit": 0, "k_updates": {"refused": []}, "faults": []}
    summary.update(over)
    return summary


def test_whole_soak_verdict_passes_a_clean_run_and_names_each_failure():
    assert failures(_summary(), 0.3) == []
    bad = _summary(driver_lateness_max_us=5000.0, recorder_exit=1,
                   faults=[{"failures": ["pause arm_container: setpoint step 0.300 mm at recovery"]}])
    bad["memory"]["limb_driver"]["slope_mb_per_min"] = 0.5
    assert failures(bad, 0.3) == [
        "memory of limb_driver not flat: +0.500 MB/min (limit 0.3)",
        "limb_driver published up to 5.000 ms late (limit 2 ms; its timing monitor)",
        "recorder exited 1 on SIGINT",
        "pause arm_container: setpoint step 0.300 mm at recovery"]


def test_flooded_updates_answered_wrongly_and_uncounted_malformed_input_fail():
    flood = FaultEvent(Fault("flood", "stiffness_controller", 10.0), 10 * S, 10 * S + 1000, ("stiffness_controller",),
                       {"unexpected": ["request 3 (invalid): accepted"]})
    assert "flood stiffness_controller: request 3 (invalid): accepted" in judge_fault(
        flood, _streams(), SEPARATE, 19 * S)["failures"]
    malformed = FaultEvent(Fault("malformed", "stiffness_controller", 10.0), 10 * S, 10 * S + 1000,
                           ("stiffness_controller",), {"sent": 1000, "controller_dropped": 990})
    assert not [f for f in judge_fault(malformed, _streams(), SEPARATE, 19 * S)["failures"] if "counted" in f]
    for counted in (0, 1001, None):
        malformed.details["controller_dropped"] = counted
        assert (f"malformed stiffness_controller: the controller counted {counted} dropped inputs for 1000 "
                "malformed limb states" in " ".join(judge_fault(malformed, _streams(), SEPARATE, 19 * S)["failures"]))


def test_a_stall_of_the_loop_during_a_flood_fails_the_flood():
    s = _streams(driver_gap=True)
    s.stamps["actuator_setpoints"] = s.stamps["limb_states"]  # every state answered
    flood = FaultEvent(Fault("flood", "limb_driver", 10.0), int(10.5 * S), int(11.5 * S), ("limb_driver",), {})
    v = judge_fault(flood, s, SEPARATE, 19 * S)
    assert v["loop_gap_ms"] == pytest.approx(7.0)
    assert "flood limb_driver: limb_states stamp gap 7.0 ms during the fault (limit 2 ms)" in v["failures"]


KILL_RECORDER = FaultEvent(Fault("kill", "recorder", 30.0), 30 * S, 30 * S + 1000, ())
KILL_ESTIMATOR = FaultEvent(Fault("kill", "stiffness_estimator", 40.0), 40 * S, 40 * S + 1000, ("stiffness_estimator",))
PAUSE_DRIVER = FaultEvent(Fault("pause", "arm_container", 50.0), 50 * S, int(50.2 * S),
                          ("limb_driver", "stiffness_controller", "wrench_estimator"))
KILL_CONTAINER = FaultEvent(Fault("kill", "arm_container", 60.0), 60 * S, 60 * S + 1000,
                            ("limb_driver", "stiffness_controller", "wrench_estimator"),
                            {"restored": {"limb_driver": (True, "", 2.0), "stiffness_controller": (True, "", 2.9)}})


def test_the_wall_clock_criteria_excuse_only_the_faults_that_stop_the_loop():
    events = [KILL_RECORDER, KILL_ESTIMATOR, PAUSE_DRIVER, KILL_CONTAINER]
    judged = [{"recovery_s": 2.5}, {"recovery_s": 3.0}, {"recovery_s": 0.001}, {"recovery_s": 0.7}]
    loop = excused_intervals(events, judged, recording=False)
    # the pause: 0.1 s before it until a second after the loop was back; the restart: until its
    # state was restored (2.9 s after the kill) and the readers had JOIN_SETTLE_S to match it
    assert loop == [(int(49.9 * S), pytest.approx(51.201 * S, abs=1e4)), (int(59.9 * S), pytest.approx(64.9 * S, abs=1e4))]
    bag = excused_intervals(events, judged)
    assert bag[0] == (30 * S - int(RECORDER_LOSS_LIMIT_S * S), pytest.approx(33.5 * S, abs=1e4))
    assert bag[1:] == loop  # an observer's kill (the estimator) is excused from nothing


def test_lateness_reports_are_judged_on_the_seconds_they_cover():
    # header stamps of reports each covering the 2.5 s before it; window 0-30 s, the loop stopped 10-11 s
    reports = [(t * S, us) for t, us in ((2, 7000), (3, 900), (12.4, 8000), (13.6, 1200), (30.0, 1300), (30.5, 6000))]
    assert judged_reports(reports, (0, 30 * S), [(10 * S, 11 * S)]) == [(3 * S, 900), (int(13.6 * S), 1200),
                                                                        (30 * S, 1300)]
    # before the window (the start-up) and after its end (the recorder's stop) nothing is judged
    assert lateness_outside(reports, (0, 30 * S), [(10 * S, 11 * S)]) == 1300
    assert lateness_outside(reports, (0, 30 * S), []) == 8000


def test_a_memory_step_at_a_fault_is_no_slope_and_a_leak_is_one_in_every_stretch():
    s = MemorySeries("x", 1)
    s.t = [5.0 * i for i in range(121)]  # 10 minutes, a sample every 5 s
    s.rss_kb = [80_000 + (192 if t > 302 else 0) for t in s.t]  # one 192 kB step just after a fault at 300 s
    assert s.slope_mb_per_min(60.0) == pytest.approx(1.5 * 0.1875 / 9, abs=1e-3)  # 1.5 step / span
    assert s.slope_mb_per_min(60.0, breaks=[(300.0, 325.0)]) == 0.0
    s.rss_kb = [80_000 + round(t / 60.0 * 0.46 * 1024) + (192 if t > 302 else 0) for t in s.t]  # 8 B per 1 kHz message
    assert s.slope_mb_per_min(60.0, breaks=[(300.0, 325.0)]) == pytest.approx(0.46, abs=2e-3)
    assert pooled_slope([np.array([0.0, 60.0, 120.0])], [np.array([0.0, 1024.0, 2048.0])]) == pytest.approx(1.0)


def test_memory_is_judged_only_where_one_allocator_step_cannot_fake_the_limit():
    s = MemorySeries("x", 1)
    s.t = [5.0 * i for i in range(121)]
    s.rss_kb = [80_000] * 121
    # a 256 kB step moves a 9-minute fit by 1.5 * 0.25 / 9 MB/min, a 1.5-minute fit by six times that
    assert s.step_effect_mb_per_min(60.0) == pytest.approx(0.041, abs=2e-3)
    assert s.step_effect_mb_per_min(30.0, until=120.0) == pytest.approx(0.24, abs=0.02)
    summary = _summary()
    summary["memory"]["limb_driver"].update(slope_mb_per_min=0.378, step_effect_mb_per_min=0.24)
    assert failures(summary, 0.3) == []  # a 2-minute run: 0.378 MB/min is within two allocator steps
    summary["memory"]["limb_driver"]["step_effect_mb_per_min"] = 0.041
    assert failures(summary, 0.3) == ["memory of limb_driver not flat: +0.378 MB/min (limit 0.3)"]


def test_a_report_that_says_when_its_worst_step_was_is_judged_by_that_step():
    # (header stamp, lateness_max_us, the worst step's stamp): the pause's own lateness at 10.5 s is
    # excused, a 2.6 ms step at 11.5 s (covered by the same reports) and one at 29.9 s are judged
    reports = [(12 * S, 5200, int(10.5 * S)), (13 * S, 2600, int(11.5 * S)), (30 * S, 2100, int(29.9 * S)),
               (31 * S, 2100, int(29.9 * S) + 1 * S), (1 * S, 9000, int(0.5 * S) - 1 * S)]
    assert judged_reports(reports, (0, 30 * S), [(10 * S, 11 * S)]) == [(13 * S, 2600), (30 * S, 2100)]
