"""The soak's printed summary (its figures come from the summary dict benchmarks/soak.py builds)."""
from __future__ import annotations

import os

import numpy as np
from soak_verdict import MAX_GAP_MS, memory_judged


def print_memory(summary: dict, max_slope: float, warmup: float) -> None:
    print(f"\nMemory (VmRSS; slope = least-squares line over the samples after the {warmup:.0f} s warm-up, one "
          f"intercept per stretch between faults; flat = |slope| <= {max_slope:g} MB/min; a leak grows as fast in "
          f"the second half, a filling buffer slower; step = how far one 256 kB allocator step moves the fit, "
          f"judged only where <= {0.5 * max_slope:g}; processes a fault killed or restarted are not judged)")
    print(f"  {'process':30s} {'pid':>7s} {'start MB':>9s} {'warm MB':>8s} {'end MB':>8s} {'peak MB':>8s} "
          f"{'MB/min':>8s} {'2nd half':>8s} {'step':>6s} {'CPU %':>6s}  verdict")
    for name, m in summary["memory"].items():
        flat = abs(m["slope_mb_per_min"]) <= max_slope
        verdict = ("not judged" if not m["judged"] else "too short to judge" if not memory_judged(m, max_slope)
                   else "flat" if flat else "GROWING" if m["slope_mb_per_min"] > 0 else "SHRINKING")
        print(f"  {name:30s} {m['pid']:7d} {m['start_mb']:9.1f} {m['after_warmup_mb']:8.1f} {m['end_mb']:8.1f} "
              f"{m['peak_mb']:8.1f} {m['slope_mb_per_min']:+8.3f} {m['second_half_slope_mb_per_min']:+8.3f} "
              f"{m.get('step_effect_mb_per_min', 0.0):6.2f} {m['cpu_percent']:6.1f}  {verdict}")
    print(f"  layout: {summary['layout']}; scheduling: "
          + "; ".join(f"{name} {how}" for name, how in summary["scheduling"].items()))
    machine, loads = summary["machine_cpu"], summary["load_average"]
    print(f"  CPU: the suite {summary['suite_cpu_percent']:.0f} % of one core in all; "
          f"the machine's {os.cpu_count()} cores {machine['busy_percent']:.1f} % busy, "
          f"{machine['steal_percent']:.2f} % stolen by the hypervisor (/proc/stat over the window)")
    print(f"  this process (monitor, parameter client): {summary['soak_process_cpu_percent']:.1f} % CPU; "
          f"load average (1 min) during the soak: mean {np.mean(loads):.2f}, max {max(loads):.2f}")


def print_gaps(summary: dict) -> None:
    rec, mon = summary["recording"], summary["monitor_gaps"]
    print(f"\nGaps between consecutive messages (largest [ms] / intervals > {MAX_GAP_MS:g} ms / intervals"
          + ("; intervals of faults that stop the loop or the recording left out" if summary.get("faults") else "")
          + ")")
    print(f"  {'':20s} {'bag header stamps':>26s} {'recorder receive (log_time)':>30s} {'monitor receive':>26s}")
    for name in ("limb_states", "actuator_setpoints"):
        st, rr, mg = rec[name]["stamp_gaps"], rec[name]["recorder_receive_gaps"], mon[name]
        print(f"  {name:20s} {st['largest_ms']:9.3f} / {st['over_2ms']:6d} / {st['intervals']:7d}"
              f" {rr['largest_ms']:12.3f} / {rr['over_2ms']:6d} / {rr['intervals']:7d}"
              + (f" {mg['largest'] * 1e3:9.3f} / {mg['over']:6d} / {max(0, mg['count'] - 1):7d}"
                 if mg["count"] else f" {'not watched':>26s}"))
    for g in rec["largest_limb_states_gaps"]:
        print(f"    limb_states gap {g['t_s']:7.2f} s into the soak: {g['gap_ms']:8.3f} ms, {g['missing']} missing, "
              f"{g['received_elsewhere']} of them received by the controller or the monitor; the recorder "
              f"received the two messages {g['recorder_waited_ms']:.1f} ms apart")
    lat = rec["answer_latency"]
    dl = summary.get("driver_lateness", {})
    worst = ", ".join(f"{w['lateness_max_us'] / 1000:.2f} ms at {w['t_s']:.0f} s" for w in dl.get("worst", [])[:3])
    print(f"\nWall clock: limb_driver's publication lateness max {summary['driver_lateness_max_us'] / 1000:.3f} ms "
          f"(its timing monitor: {dl.get('judged', '?')} reports whose 2 s lie in the window outside the loop's "
          f"stops, {dl.get('over_2ms', '?')} over {MAX_GAP_MS:g} ms; largest {worst or '-'}); controller answer latency (setpoint minus limb "
          f"state, DDS receive times at the recorder) p50 {lat['p50_ms']:.3f} ms, p99 {lat['p99_ms']:.3f} ms, "
          f"max {lat['max_ms']:.3f} ms, {lat['over_2ms']} of {lat['answers']} over {MAX_GAP_MS:g} ms")


def print_counts(summary: dict) -> None:
    rec, ctrl, counts = summary["recording"], summary["controller"], summary["recorder_counts"]
    ls, sp = rec["limb_states"], rec["actuator_setpoints"]
    print(f"\nCounts (soak window: {rec['window_s']:.1f} s, from the first K update to the recorder's stop)")
    print(f"  limb_driver published {summary['published']} limb_states (its /diagnostics sim_time); skipped steps "
          f"{rec['driver_skipped_steps']} in {summary['overruns']} overrun(s); lowest 2 s rate "
          f"{summary['driver_rate_min']:.1f} Hz")
    print(f"  stiffness_controller cycles {ctrl.get('cycles', '?')}, dropped inputs {ctrl.get('dropped_inputs', '?')} "
          f"(since its last start)")
    print(f"  last recorder printed: limb_states {counts.get('/limb_states', '?')}, actuator_setpoints "
          f"{counts.get('/actuator_setpoints', '?')} (exit {summary['recorder_exit']}); its bag holds "
          f"{rec['last_bag_counts']['limb_states']}, {rec['last_bag_counts']['actuator_setpoints']}; "
          f"{summary['bags']} bag(s)")
    print(f"  bag limb_states in the window: {ls['in_window']} over {rec['bag_seconds']:.1f} s, first "
          f"{rec['head_ms']:.1f} ms after the window's start, last {rec['tail_ms']:.1f} ms before its end; "
          f"{ls['span_slots']} 1 ms slots judged, {ls['missing_slots']} without a message, {ls['duplicates']} "
          f"duplicates, {ls['off_grid']} off the grid")
    print(f"  controller answers in the window: {sp['answered_in_window']}, their limb state missing from "
          f"the bag: {sp['answered_missing_from_bag']}")
    for topic, seen in rec["monitor_seen"].items():
        print(f"  monitor received {seen['in_window']} {topic}; limb state missing from the bag: "
              f"{seen['missing_from_bag']}")
    print(f"  dropped by the recorder: {rec['proven_drops']} proven (another subscriber got them), "
          f"{rec['unexplained_missing']} missing slots not explained by limb_driver's skipped steps")
    refused = summary["k_updates"]["refused"]
    print(f"  K updates accepted: {summary['k_updates']['accepted']}, refused: {len(refused)}")


def _fault_line(v: dict) -> str:
    rec = "never" if v["recovery_s"] is None else f"{v['recovery_s'] * 1e3:.0f} ms"
    parts = [f"{v['fault']:28s} at {v['at_s']:6.1f} s: back after {rec} ({v['output']})"]
    if "loop_gap_ms" in v:
        parts.append(f"loop's largest stamp gap {v['loop_gap_ms']:.1f} ms during it")
    if "setpoint_step_mm" in v:
        parts.append(f"largest setpoint step {v['setpoint_step_mm']:.4f} mm")
    if "bag_loss" in v:
        b = v["bag_loss"]
        parts.append(f"bag: {b['lost_before_kill_s']:.2f} s lost before the kill, {b['unrecorded_s']:.2f} s "
                     f"unrecorded, new bag {'yes' if b['new_bag'] else 'NO'}")
    others = v["others"]
    bad = {n: why for n, why in others.items() if why}
    parts.append("others kept their loops" if not bad else "; ".join(f"{n}: {why}" for n, why in bad.items()))
    details = {k: val for k, val in v["details"].items() if k not in ("unexpected",)}
    return ", ".join(parts) + (f"\n      {details}" if details else "")


def print_faults(summary: dict) -> None:
    if not summary.get("faults"):
        return
    print("\nFaults (recovery from the fault's end; bumpless: setpoint step < 0.1 mm)")
    for v in summary["faults"]:
        print(f"  {'ok  ' if not v['failures'] else 'FAIL'} {_fault_line(v)}")
