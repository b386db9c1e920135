"""The soak's reading of its bags: gaps, completeness and the controller's answer latency.

A run's recording is one bag, or several when the recorder was killed and restarted (soak --faults):
their files are read together. limb_driver's stamps lie on a 1 ms grid from its start (a restarted
driver starts a grid of its own: `driver_starts` splits the analysis there). Intervals listed as
`excused` (faults that stop the loop or the recording, judged per fault in soak_faults) are left
out of the gaps and the missing slots; the answer latency leaves out its own list (the faults that
stop the loop: what the bag holds around a recorder's restart is judged).
"""
from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from soak_faults import Streams, intervals_outside, outside

from compliant_arm_analysis.bag_folder import bag_files
from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_control.cdr import header_stamp_ns

PERIOD_NS = 1_000_000  # limb_driver's step at rate 1000 Hz (config/limb_driver.yaml)
MAX_GAP_MS = 2.0
TOP_GAPS = 5
RAW_TOPICS = ("/ee_pose", "/stiffness_estimate", "/arm_markers")  # only their times are needed


def stamps_ns(topic_data) -> np.ndarray:
    return (topic_data["header.stamp.sec"].astype(np.int64) * 1_000_000_000
            + topic_data["header.stamp.nanosec"].astype(np.int64))


def interval_stats(times_ns: np.ndarray, excused: Sequence[tuple[int, int]] = ()) -> dict:
    """Largest interval [ms] between consecutive times and how many exceed MAX_GAP_MS, leaving out
    the intervals that overlap `excused`."""
    if len(times_ns) < 2:
        return {"largest_ms": float("nan"), "over_2ms": 0, "intervals": 0}
    d = intervals_outside(times_ns, excused) * 1e-6
    if d.size == 0:
        return {"largest_ms": float("nan"), "over_2ms": 0, "intervals": 0}
    return {"largest_ms": float(d.max()), "over_2ms": int((d > MAX_GAP_MS).sum()), "intervals": int(d.size)}


def on_grid(stamps: np.ndarray, origin: int) -> tuple[np.ndarray, np.ndarray]:
    """(slot index of each stamp on limb_driver's 1 ms grid from `origin`, whether it lies on it).

    Stamps are origin + round((t + slip) * 1e9) with t a float sum of steps, so a few ns of rounding
    are allowed; the controller's hold messages (stale input) carry wall-clock stamps off the grid.
    """
    offset = stamps - origin
    slot = np.rint(offset / PERIOD_NS).astype(np.int64)
    return slot, np.abs(offset - slot * PERIOD_NS) < 1000


def largest_gaps(stamps: np.ndarray, log_time: np.ndarray, origin: int, seen: np.ndarray) -> list[dict]:
    """The TOP_GAPS largest stamp gaps of limb_states: where, how long, how long the recorder waited
    between the two messages, and how many of the missing stamps another subscriber received."""
    order = np.argsort(stamps, kind="stable")
    stamps, log_time = stamps[order], log_time[order]
    d = np.diff(stamps)
    out = []
    for j in np.argsort(d)[::-1][:TOP_GAPS]:
        if d[j] <= 1.5 * PERIOD_NS:
            break
        inside = int(np.searchsorted(seen, stamps[j + 1] - 1000) - np.searchsorted(seen, stamps[j] + 1000))
        out.append({"t_s": (stamps[j] - origin) * 1e-9, "gap_ms": d[j] * 1e-6,
                    "missing": int(round(d[j] / PERIOD_NS)) - 1, "received_elsewhere": inside,
                    "recorder_waited_ms": (log_time[j + 1] - log_time[j]) * 1e-6})
    return out


def recorder_counts(log_text: str) -> dict[str, int]:
    """Per-topic counts the recorder printed at exit."""
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^\s+(\S+): (\d+) \(", log_text, re.M)}


def skipped_steps(diagnostics: dict[str, str]) -> int:
    """Steps limb_driver skipped so far after stalls (its /diagnostics skipped_time_s, in ms)."""
    value = float(diagnostics.get("skipped_time_s", "nan"))
    return round(value * 1000.0) if np.isfinite(value) else 0


def answer_latency(limb_stamps, limb_log, set_stamps, set_log, excused=()) -> dict:
    """The controller's answer latency as the recorder saw it: receive time of the setpoint that
    echoes a limb state's stamp minus the receive time of that limb state [ms] (both stamped by DDS
    on arrival in the recorder, so its own scheduling does not enter), outside `excused`."""
    common, i, j = np.intersect1d(limb_stamps, set_stamps, assume_unique=False, return_indices=True)
    lat = (set_log[j] - limb_log[i]) * 1e-6
    lat = lat[outside(limb_log[i], excused)]
    if lat.size == 0:
        return {"answers": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan"), "over_2ms": 0}
    return {"answers": int(lat.size), "p50_ms": float(np.percentile(lat, 50)), "p99_ms": float(np.percentile(lat, 99)),
            "max_ms": float(lat.max()), "over_2ms": int((lat > MAX_GAP_MS).sum())}


def _slot_times(first: int, lo: int, hi: int) -> np.ndarray:
    """Times of the 1 ms grid slots from `first` that lie within [lo, hi]."""
    return first + np.arange(-((first - lo) // PERIOD_NS), (hi - first) // PERIOD_NS + 1) * PERIOD_NS


def _segment(limb_stamps, set_stamps, seen_stamps, lo: int, hi: int, excused) -> dict:
    """Completeness of one driver run's limb_states within [lo, hi] (its own grid)."""
    s = limb_stamps[(limb_stamps >= lo) & (limb_stamps <= hi)]
    if s.size == 0:
        return {"in_window": 0, "duplicates": 0, "off_grid": 0, "span_slots": 0, "missing_slots": 0,
                "answered": 0, "answered_missing": 0, "proven_drops": 0, "seen": {}}
    first = int(s.min())
    slots, on = on_grid(s, first)
    present = np.unique(slots[on])
    grid = _slot_times(first, lo, hi)
    judged = np.rint((grid[outside(grid, excused)] - first) / PERIOD_NS).astype(np.int64)
    sp = set_stamps[(set_stamps >= lo) & (set_stamps <= hi)]
    set_slots, set_on = on_grid(sp, first)
    answered = np.unique(set_slots[set_on])
    seen_slots, seen = [answered], {}
    for topic, stamps in seen_stamps.items():
        t = stamps[(stamps >= lo) & (stamps <= hi)]
        sl, son = on_grid(t, first)
        sl = np.unique(sl[son])
        seen_slots.append(sl)
        seen[topic] = {"in_window": int(sl.size), "missing_from_bag": int(np.setdiff1d(sl, present).size)}
    seen_all = np.intersect1d(np.unique(np.concatenate(seen_slots)), judged)
    return {"in_window": int(s.size), "duplicates": int(on.sum() - present.size), "off_grid": int((~on).sum()),
            "span_slots": int(judged.size), "missing_slots": int(np.setdiff1d(judged, present).size),
            "answered": int(answered.size), "answered_missing": int(np.setdiff1d(answered, present).size),
            "proven_drops": int(np.setdiff1d(seen_all, present).size), "seen": seen}


def _sum_segments(parts: list[dict]) -> dict:
    total = {k: sum(p[k] for p in parts) for k in parts[0] if k != "seen"}
    seen: dict[str, dict] = {}
    for p in parts:
        for topic, v in p["seen"].items():
            acc = seen.setdefault(topic, {"in_window": 0, "missing_from_bag": 0})
            for k in acc:
                acc[k] += v[k]
    total["seen"] = seen
    return total


def analyse_recording(data, window: tuple[int, int], skipped_in_window: int, seen_stamps: dict[str, np.ndarray],
                      driver_starts: Sequence[int] = (), excused: Sequence[tuple[int, int]] = (),
                      latency_excused: Sequence[tuple[int, int]] | None = None) -> dict:
    """Gaps, completeness and answer latency of limb_states / actuator_setpoints stamped within
    `window` (ns); `data` from read_bag; `seen_stamps`: limb state stamps other subscribers got;
    `excused` left out of the gaps and slots, `latency_excused` (default: the same) of the latency."""
    limb_all, set_all = data["limb_states"], data["actuator_setpoints"]
    ls, ss = stamps_ns(limb_all), stamps_ns(set_all)
    keep_l, keep_s = (ls >= window[0]) & (ls <= window[1]), (ss >= window[0]) & (ss <= window[1])
    limb_stamps, limb_log, set_stamps, set_log = ls[keep_l], limb_all.log_time[keep_l], ss[keep_s], set_all.log_time[keep_s]
    bounds = [window[0], *sorted(b for b in driver_starts if window[0] < b < window[1]), window[1]]
    segs = [_segment(limb_stamps, set_stamps, seen_stamps, lo, hi - 1 if k < len(bounds) - 2 else hi, excused)
            for k, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:], strict=True))]
    seg = _sum_segments(segs)
    origin = int(limb_stamps.min()) if limb_stamps.size else window[0]
    set_on = np.isin(set_stamps, limb_stamps)  # answers to a recorded limb state (holds are off the grid)
    seen_all = np.sort(np.concatenate([set_stamps, *seen_stamps.values()])) if seen_stamps else np.sort(set_stamps)
    unexplained = max(0, seg["missing_slots"] - seg["proven_drops"] - skipped_in_window)
    return {
        "largest_limb_states_gaps": largest_gaps(limb_stamps, limb_log, origin, seen_all),
        "window_s": (window[1] - window[0]) * 1e-9,
        "bag_counts": {"limb_states": len(limb_all), "actuator_setpoints": len(set_all)},
        "limb_states": {
            "in_window": seg["in_window"], "duplicates": seg["duplicates"], "off_grid": seg["off_grid"],
            "span_slots": seg["span_slots"], "missing_slots": seg["missing_slots"],
            "stamp_gaps": interval_stats(limb_stamps, excused), "recorder_receive_gaps": interval_stats(limb_log, excused),
        },
        "actuator_setpoints": {
            "in_window": int(set_stamps.size), "on_grid": int(set_on.sum()), "answered_in_window": seg["answered"],
            "answered_missing_from_bag": seg["answered_missing"],
            "stamp_gaps": interval_stats(set_stamps[set_on], excused),
            "recorder_receive_gaps": interval_stats(set_log, excused),
        },
        "answer_latency": answer_latency(limb_stamps, limb_log, set_stamps, set_log,
                                         excused if latency_excused is None else latency_excused),
        "monitor_seen": seg["seen"], "driver_skipped_steps": skipped_in_window,
        "proven_drops": seg["proven_drops"], "unexplained_missing": unexplained,
        "bag_seconds": (int(limb_stamps.max()) - origin) * 1e-9 if limb_stamps.size else 0.0,
        "head_ms": (origin - window[0]) * 1e-6,
        "tail_ms": (window[1] - int(limb_stamps.max())) * 1e-6 if limb_stamps.size else float("nan"),
    }


def raw_times(files: Sequence[Path], topics: Sequence[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(log times, header stamps) [ns] per topic, without decoding (a cut-off file: every complete chunk)."""
    from mcap.reader import NonSeekingReader

    found: dict[str, tuple[list[int], list[int]]] = {t: ([], []) for t in topics}
    for path in files:
        with open(path, "rb") as f:
            try:
                for _schema, channel, message in NonSeekingReader(f).iter_messages(topics=list(topics),
                                                                                  log_time_order=False):
                    log, stamps = found[channel.topic]
                    log.append(message.log_time)
                    stamps.append(header_stamp_ns(message.data))
            except Exception:  # noqa: BLE001 - the cut-off end of a killed recorder's file
                pass
    return {t: (np.array(v[0], np.int64), np.array(v[1], np.int64)) for t, v in found.items()}


def read_streams(bags: Sequence[Path]) -> tuple[object, Streams]:
    """Every part of a run's recording: read_bag's limb_states / actuator_setpoints and the Streams
    the fault judging needs (per topic times, setpoints, limb lengths and forces, the parts' spans)."""
    files = [f for b in bags for f in bag_files(b)]
    data = read_bag(files, topics=["limb_states", "actuator_setpoints"])
    raw = raw_times(files, RAW_TOPICS)
    parts = []
    for b in bags:
        t = raw_times(bag_files(b), ("/limb_states",))["/limb_states"][0]
        if t.size:
            parts.append((int(t.min()), int(t.max())))
    limb, setp = data["limb_states"], data["actuator_setpoints"]
    log = {"limb_states": limb.log_time, "actuator_setpoints": setp.log_time,
           **{t.lstrip("/"): v[0] for t, v in raw.items()}}
    stamps = {"limb_states": stamps_ns(limb), "actuator_setpoints": stamps_ns(setp),
              **{t.lstrip("/"): v[1] for t, v in raw.items()}}
    return data, Streams(log, stamps, _limb_columns(setp, "position"), _limb_columns(limb, "position"),
                         _limb_columns(limb, "effort"), parts)


def _limb_columns(data, field: str) -> np.ndarray:
    """Columns limb_1..3 of a JointState field (a malformed message's names add columns)."""
    columns = [list(data.names).index(f"limb_{i}") for i in (1, 2, 3)]
    return np.asarray(getattr(data, field), float)[:, columns]
