"""The soak's criteria (pure): what in a run's summary fails, one sentence each.

- memory: every process's |VmRSS slope| <= the limit after the warm-up, one intercept per stretch
  between faults (a restart's discovery steps every process's memory once); not judged for processes
  a fault killed or restarted, nor where one allocator step would move the fit by more than half the
  limit (a run too short: under about 4 minutes after the warm-up);
- the loop, in simulated time: no interval over 2 ms between consecutive header stamps of
  limb_states nor of actuator_setpoints in the bag;
- the loop, in wall-clock time: limb_driver's publication lateness (its timing monitor) at most 2 ms
  in every report whose 2 s lie in the window, and the controller's answer latency (setpoint receive
  time minus limb state receive time, at the recorder) at most 2 ms;
- the recording: nothing the controller or the monitor received is missing from the bag, no 1 ms
  slot is empty beyond limb_driver's skipped steps, no duplicate, the recorder's printed count equals
  the bag's, it exits 0 on SIGINT;
- every K update accepted; with --faults, every fault's own verdict (soak_faults.judge_fault).
Intervals of faults that stop the loop (soak_faults.excused_intervals) are left out of every
whole-window figure, a killed recorder's only out of the bag's (the driver's monitor and the answers
still see that time); the flood, the malformed input and the observers' kills are judged throughout.
"""
from __future__ import annotations

import math

MAX_GAP_MS = 2.0
MAX_LATENESS_MS = 2.0


def memory_judged(m: dict, max_slope: float) -> bool:
    """A process's memory is judged when no fault killed or restarted it and its fit can resolve the
    limit: one allocator step moves its slope by at most half the limit (soak_monitor.step_effect)."""
    return m["judged"] and m.get("step_effect_mb_per_min", 0.0) <= 0.5 * max_slope


def memory_failures(memory: dict, max_slope: float) -> list[str]:
    out = []
    for name, m in memory.items():
        if memory_judged(m, max_slope) and not abs(m["slope_mb_per_min"]) <= max_slope:
            out.append(f"memory of {name} not flat: {m['slope_mb_per_min']:+.3f} MB/min (limit {max_slope:g})")
    return out


def stamp_gap_failures(recording: dict) -> list[str]:
    out = []
    for topic in ("limb_states", "actuator_setpoints"):
        st = recording[topic]["stamp_gaps"]
        if st["largest_ms"] > MAX_GAP_MS:
            out.append(f"{topic}: {st['over_2ms']} stamp gap(s) > {MAX_GAP_MS:g} ms in the bag, "
                       f"largest {st['largest_ms']:.3f} ms")
    return out


def wall_clock_failures(driver_lateness_max_ms: float, latency: dict) -> list[str]:
    """Publication lateness and answer latency over 2 ms (a stall the stamps hide: the driver catches up)."""
    out = []
    if not driver_lateness_max_ms <= MAX_LATENESS_MS:
        out.append(f"limb_driver published up to {driver_lateness_max_ms:.3f} ms late "
                   f"(limit {MAX_LATENESS_MS:g} ms; its timing monitor)")
    if latency["answers"] == 0:
        out.append("no controller answer to a recorded limb state in the window")
    elif latency["max_ms"] > MAX_LATENESS_MS:
        out.append(f"controller answer latency up to {latency['max_ms']:.3f} ms, {latency['over_2ms']} answer(s) "
                   f"over {MAX_LATENESS_MS:g} ms (p99 {latency['p99_ms']:.3f} ms)")
    return out


def recording_failures(recording: dict, printed: dict, recorder_exit: int | None) -> list[str]:
    out = []
    ls = recording["limb_states"]
    if printed.get("/limb_states") != recording["last_bag_counts"]["limb_states"]:
        out.append(f"recorder printed {printed.get('/limb_states')} limb_states, "
                   f"its bag holds {recording['last_bag_counts']['limb_states']}")
    if recorder_exit != 0:
        out.append(f"recorder exited {recorder_exit} on SIGINT")
    if recording["proven_drops"] or recording["unexplained_missing"] or ls["duplicates"]:
        out.append(f"recording: {recording['proven_drops']} proven drops, {recording['unexplained_missing']} "
                   f"unexplained missing slots, {ls['duplicates']} duplicates")
    return out


def failures(summary: dict, max_slope: float) -> list[str]:
    """Every failed criterion of a soak's summary (module docstring)."""
    rec = summary["recording"]
    out = memory_failures(summary["memory"], max_slope)
    out += stamp_gap_failures(rec)
    lateness = summary["driver_lateness_max_us"]
    out += wall_clock_failures(lateness / 1000.0 if math.isfinite(lateness) else math.inf, rec["answer_latency"])
    out += recording_failures(rec, summary["recorder_counts"], summary["recorder_exit"])
    refused = summary["k_updates"]["refused"]
    if refused:
        out.append("K updates refused: " + "; ".join(refused))
    for verdict in summary.get("faults", []):
        out += verdict["failures"]
    return out


REPORT_COVERS_S = 2.5  # limb_driver's timing monitor: its last 2000 steps (2 s at 1 kHz), with room for skipped steps


def judged_reports(reports, window: tuple[int, int], excused, covers_s: float = REPORT_COVERS_S) -> list:
    """The (stamp [ns], lateness_max_us[, worst step's stamp]) reports of limb_driver judged as the
    answer latency is: a report that says when its worst step was (`lateness_max_stamp_ns`) by that
    step (in the window, in no excused interval); one that does not by its timing window, the
    `covers_s` before its header stamp, which must lie inside the window and overlap no excused
    interval (the window's last second is then judged by the answers only). As (stamp, value)."""
    lo, hi = window
    cover = int(covers_s * 1e9)
    out = []
    for t, v, *worst in reports:
        at = worst[0] if worst else None
        if at is not None:
            if lo <= at <= hi and all(at < a or at > b for a, b in excused):
                out.append((t, v))
        elif lo <= t - cover and t <= hi and all(t < a or t - cover > b for a, b in excused):
            out.append((t, v))
    return out


def lateness_outside(reports, window: tuple[int, int], excused, covers_s: float = REPORT_COVERS_S) -> float:
    """Largest lateness_max_us of the judged reports (judged_reports); nan if none."""
    values = [v for _t, v in judged_reports(reports, window, excused, covers_s)]
    return max(values) if values else math.nan
