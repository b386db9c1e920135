"""The soak's faults (`make soak SOAK_ARGS=--faults`): when each happens and how each is judged (pure).

The schedule spreads over the soak window, in this order, one fault at a time:
- pause: SIGSTOP the process that runs limb_driver for 200 ms, then SIGCONT;
- malformed: 1000 malformed limb_states (wrong names, NaN, inf, short arrays, impossible lengths);
- flood: parameter updates on stiffness_controller for 5 s, as fast as it answers (some refused);
- kill: SIGKILL and restart, once each, of the estimators' processes, the controller's process (its
  container in the composed layout) and the recorder (which restarts into a new bag).
Judged per fault from the bag's receive times (log_time) and header stamps, in wall-clock ns:
- recovery: from the fault's end (the kill, the SIGCONT, the last flooded update or malformed
  message) until the target's output is back: its first message after the end; a fault whose
  target never stopped has recovered when its output has no stamp gap over the limit;
- bumpless: the largest step of actuator_setpoints at recovery: from what the actuators had (the
  setpoint the driver held, or, when the driver restarted too, the actuator position implied by the
  first limb state answered: Sugar & Kumar 2002, eq 23 solved for r) to the first new setpoint, and
  between consecutive setpoints over the next RECOVERY_STEPS_S; < 0.1 mm;
- the target's counts: every flooded update answered as its validity demands (valid accepted,
  invalid refused), the malformed limb states counted as the controller's dropped inputs;
- the bags: a killed recorder loses at most its open chunk (what it received in the last flush
  interval before the kill) and the restarted one writes a new bag;
- the others: every process not hit kept its loop: its output has no gap over its limit in the
  fault's window (those fed by a stopped limb_driver only have to resume).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

PAUSE_S = 0.2
MALFORMED_COUNT = 1000
FLOOD_S = 5.0
WARM_UP_S = 10.0  # before the first fault: the loop, the estimators' windows and the recorder settle
TAIL_S = 10.0  # after the last fault's slot: its recovery lies inside the window
MIN_SPACING_S = 12.0  # a restart of a Python ROS process takes 3-8 s on a loaded 2-core machine
BUMPLESS_M = 1e-4
RECOVERY_STEPS_S = 0.1
LOOP_GAP_S = 0.002  # the 1 kHz topics, on their header stamps
# how long each node's output may pause and still count as its loop running (its own period, with
# room for a loaded machine: stiffness_estimate at 10 Hz, arm_markers at 30 Hz, on receive times)
OUTPUT_OF = {"limb_driver": "limb_states", "stiffness_controller": "actuator_setpoints",
             "wrench_estimator": "ee_pose", "stiffness_estimator": "stiffness_estimate",
             "arm_markers": "arm_markers"}
GAP_LIMIT_S = {"limb_states": LOOP_GAP_S, "actuator_setpoints": LOOP_GAP_S, "ee_pose": LOOP_GAP_S,
               "stiffness_estimate": 0.5, "arm_markers": 0.5}
STAMPED = {"limb_states", "actuator_setpoints", "ee_pose"}  # judged on header stamps, others on log_time
# a killed recorder loses what it holds unwritten: the open chunk, written at least every flush
# interval (1 s, checked every 0.25 s), plus one take period of queue
RECORDER_FLUSH_S = 1.0
RECORDER_LOSS_LIMIT_S = RECORDER_FLUSH_S + 0.25 + 0.05


@dataclass(frozen=True)
class Fault:
    """One fault: `kind` pause | malformed | flood | kill, on the process named `target`, `at_s`
    seconds into the soak window."""

    kind: str
    target: str
    at_s: float

    @property
    def label(self) -> str:
        return f"{self.kind} {self.target}"


@dataclass
class FaultEvent:
    """What the runner did: the fault, when it began and ended (wall-clock ns), the nodes its target
    runs, and what it counted (updates accepted, messages sent, counters read, restart pid, ...)."""

    fault: Fault
    start_ns: int
    end_ns: int
    nodes: tuple[str, ...]
    details: dict = field(default_factory=dict)


def fault_schedule(window_s: float, processes: Sequence[tuple[str, Sequence[str]]]) -> list[Fault]:
    """Every fault once, evenly spaced over a soak window of `window_s` seconds, for a suite of
    `processes` = (process name, nodes it runs; none for the recorder); ValueError if the window is too short for them."""
    host = {node: name for name, nodes in processes for node in nodes}
    for node in ("limb_driver", "stiffness_controller"):
        if node not in host:
            raise ValueError(f"no process runs {node}: the faults need the control loop")
    plan = [("pause", host["limb_driver"]), ("malformed", host["stiffness_controller"]),
            ("flood", host["stiffness_controller"])]
    for node in ("wrench_estimator", "stiffness_estimator"):
        if node in host and host[node] != host["stiffness_controller"]:
            plan.append(("kill", host[node]))
    plan.append(("kill", host["stiffness_controller"]))
    plan += [("kill", name) for name, nodes in processes if not nodes]  # the recorder: a process, no node
    spacing = (window_s - WARM_UP_S - TAIL_S) / len(plan)
    if spacing < MIN_SPACING_S:
        needed = WARM_UP_S + TAIL_S + MIN_SPACING_S * len(plan)
        raise ValueError(f"{len(plan)} faults need a soak window of at least {needed:.0f} s "
                         f"({needed / 60:.1f} min), got {window_s:.0f} s")
    return [Fault(kind, target, WARM_UP_S + i * spacing) for i, (kind, target) in enumerate(plan)]


# ----------------------------------------------------------------------------- measurements

def largest_gap(times_ns: np.ndarray, start_ns: int, end_ns: int) -> float:
    """Largest interval [s] between consecutive times within [start, end], counting the window's
    edges as times (a stream that is silent over the whole window has a gap of its length)."""
    t = np.sort(times_ns[(times_ns >= start_ns) & (times_ns <= end_ns)])
    edges = np.concatenate(([start_ns], t, [end_ns]))
    return float(np.diff(edges).max()) * 1e-9


def first_after(times_ns: np.ndarray, after_ns: int) -> int | None:
    """The first of `times_ns` after `after_ns`, None if none."""
    later = times_ns[times_ns > after_ns]
    return int(later.min()) if later.size else None


def recovered_at(times_ns: np.ndarray, end_ns: int, limit_s: float, until_ns: int) -> int | None:
    """When a stream is back after a fault that ended at `end_ns`: the first message after the end
    from which on no interval exceeds `limit_s` until `until_ns` (None: never back)."""
    t = np.sort(times_ns[(times_ns > end_ns) & (times_ns <= until_ns)])
    if t.size == 0:
        return None
    over = np.flatnonzero(np.diff(t) > limit_s * 1e9)
    return int(t[over[-1] + 1]) if over.size else int(t[0])


def setpoint_step_at_recovery(set_log: np.ndarray, set_pos: np.ndarray, start_ns: int, back_ns: int,
                              reference: np.ndarray | None, until_ns: int | None = None) -> float:
    """Largest setpoint change [m] at recovery: from `reference` (the actuators' position or held
    setpoint, None: the last setpoint before `start_ns`) to the first setpoint received at or after
    `back_ns`, and between consecutive setpoints over the RECOVERY_STEPS_S after it, or until `until_ns`
    if that comes first (when the soak changed the arm's environment itself: not the restart's step)."""
    order = np.argsort(set_log, kind="stable")
    log, pos = set_log[order], set_pos[order]
    i = int(np.searchsorted(log, back_ns))
    if i >= len(log):
        return float("nan")
    if reference is None:
        before = np.flatnonzero(log < start_ns)
        reference = pos[before[-1]] if before.size else pos[i]
    end_ns = log[i] + RECOVERY_STEPS_S * 1e9
    if until_ns is not None and until_ns > log[i]:
        end_ns = min(end_ns, until_ns)
    j = int(np.searchsorted(log, end_ns))
    steps = [np.abs(pos[i] - reference).max()]
    if j > i + 1:
        steps.append(np.abs(np.diff(pos[i:j], axis=0)).max())
    return float(max(steps))


def implied_actuator_positions(lengths: np.ndarray, forces: np.ndarray, spring_stiffness: Sequence[float],
                               free_length: Sequence[float]) -> np.ndarray:
    """Actuator positions r = l - d + F / K_act of limb states (rows)."""
    # Sugar & Kumar 2002, eq 23 solved for r
    return lengths - np.asarray(free_length) + forces / np.asarray(spring_stiffness)


def restart_reference(answered_stamps: np.ndarray, limb_stamps: np.ndarray, lengths: np.ndarray, forces: np.ndarray,
                      spring_stiffness: Sequence[float], free_length: Sequence[float]) -> np.ndarray | None:
    """The actuators' position when a restarted limb_driver's states were first answered (`answered_stamps`:
    the stamps of the setpoints after the restart, in order): implied by the first answered limb state the bag
    holds. The recorder may not have matched the new driver's publisher for its first states yet (discovery),
    and a driver just started holds its actuators at rest, so a state up to RECOVERY_STEPS_S after the first
    answer stands for it; None when the bag holds none that early."""
    held = np.flatnonzero(np.isin(answered_stamps, limb_stamps))
    if not held.size or answered_stamps[held[0]] - answered_stamps[0] > RECOVERY_STEPS_S * 1e9:
        return None
    row = int(np.flatnonzero(limb_stamps == answered_stamps[held[0]])[0])
    return implied_actuator_positions(lengths[row], forces[row], spring_stiffness, free_length)


def recorder_loss(parts: Sequence[tuple[int, int]], kill_ns: int) -> dict:
    """What the bags lost to a recorder killed at `kill_ns`, from each bag part's (first, last)
    receive time: the killed part's unwritten tail and the restarted part's start."""
    before = [p for p in parts if p[0] <= kill_ns]
    after = [p for p in parts if p[0] > kill_ns]
    lost = (kill_ns - before[-1][1]) * 1e-9 if before else float("inf")
    restart = (after[0][0] - kill_ns) * 1e-9 if after else float("inf")
    return {"lost_before_kill_s": lost, "unrecorded_s": restart, "new_bag": bool(after),
            "ok": lost <= RECORDER_LOSS_LIMIT_S and bool(after)}


# ----------------------------------------------------------------------------- judging one fault

@dataclass
class Streams:
    """The bag's view of the run: per topic, receive times (log) and header stamps [ns]; the
    setpoints' positions and limb states' lengths and forces (rows in log order); the bag parts'
    (first, last) receive times."""

    log: dict[str, np.ndarray]
    stamps: dict[str, np.ndarray]
    setpoints: np.ndarray
    lengths: np.ndarray
    forces: np.ndarray
    parts: list[tuple[int, int]]


def _times(streams: Streams, topic: str) -> np.ndarray:
    return streams.stamps[topic] if topic in STAMPED else streams.log[topic]


def _target_back(event: FaultEvent, streams: Streams, until_ns: int) -> tuple[int | None, str]:
    """When the fault's target was back, and on which output."""
    nodes = [n for n in event.nodes if n in OUTPUT_OF]
    if not nodes:  # the recorder: its first message in the new bag
        return first_after(streams.log["limb_states"], event.end_ns), "recording"
    node = "stiffness_controller" if "stiffness_controller" in nodes else nodes[0]
    topic = OUTPUT_OF[node]
    times = _times(streams, topic)
    if event.fault.kind in ("kill", "pause"):
        return first_after(streams.log[topic], event.end_ns), topic
    # a gap that begins later than a second after the fault is not the fault's
    back = recovered_at(times, event.start_ns, GAP_LIMIT_S[topic], min(until_ns, event.end_ns + int(1e9)))
    return (back if back is not None and back > event.end_ns else event.end_ns), topic


def _others_kept_loop(event: FaultEvent, streams: Streams, processes, window: tuple[int, int],
                      back_ns: int | None) -> dict[str, str]:
    """'' per process not hit whose outputs kept their cadence in `window`, else why not."""
    driver_stopped = "limb_driver" in event.nodes
    verdicts = {}
    for name, nodes in processes:
        if name == event.fault.target:
            continue
        problems = []
        for node in nodes:
            topic = OUTPUT_OF.get(node)
            if topic is None or topic not in streams.log:
                continue
            times = _times(streams, topic)
            if driver_stopped:  # fed by the stopped driver: it only has to come back
                if back_ns is None or first_after(streams.log[topic], back_ns) is None:
                    problems.append(f"{topic} did not resume")
                continue
            gap = largest_gap(times, *window)
            if gap > GAP_LIMIT_S[topic]:
                problems.append(f"{topic} gap {gap * 1e3:.1f} ms > {GAP_LIMIT_S[topic] * 1e3:g} ms")
        verdicts[name] = "; ".join(problems)
    return verdicts


def _count_failures(event: FaultEvent) -> list[str]:
    """What the target's own counts say: every flooded update answered as its validity demands,
    every malformed limb state counted as dropped by the controller."""
    d, label = event.details, event.fault.label
    out = [f"{label}: {u}" for u in d.get("unexpected", [])[:3]]
    # its subscription keeps the 10 newest (fresh states, not a backlog): on a loaded machine some
    # malformed ones are overwritten unread, so fewer than sent may be counted, never more
    dropped, sent = d.get("controller_dropped"), d.get("sent")
    if event.fault.kind == "malformed" and not (dropped is not None and 0 < dropped <= sent):
        out.append(f"{label}: the controller counted {dropped} dropped inputs for {sent} malformed limb states "
                   "(expected 1 to all of them, no valid state dropped)")
    return out


def _is_recorder(event: FaultEvent) -> bool:
    return not any(n in OUTPUT_OF for n in event.nodes)


def judge_fault(event: FaultEvent, streams: Streams, processes: Sequence[tuple[str, Sequence[str]]],
                next_start_ns: int, reference: np.ndarray | None = None) -> dict:
    """Recovery time, setpoint step, bag loss and the others' loops for one fault (module docstring);
    `reference`: the actuators' position at recovery when the driver restarted (else the held
    setpoint is used); `next_start_ns` bounds the fault's window. 'failures' lists what fails."""
    failures: list[str] = []
    back, output = _target_back(event, streams, next_start_ns)
    result = {"fault": event.fault.label, "at_s": event.fault.at_s, "output": output,
              "recovery_s": None if back is None else max(0.0, (back - event.end_ns) * 1e-9),
              "details": event.details}
    if back is None:
        failures.append(f"{event.fault.label}: {output} never came back")
    elif "stiffness_controller" in event.nodes:
        interrupted = event.fault.kind in ("kill", "pause")
        step = setpoint_step_at_recovery(streams.log["actuator_setpoints"], streams.setpoints, event.start_ns,
                                         back if interrupted else event.start_ns, reference if interrupted else None,
                                         environment_restore_ns(event))
        result["setpoint_step_mm"] = step * 1e3
        if not step < BUMPLESS_M:
            failures.append(f"{event.fault.label}: setpoint step {step * 1e3:.3f} mm at recovery "
                            f"(bumpless: < {BUMPLESS_M * 1e3:g} mm)")
    failures += _count_failures(event)
    if event.fault.kind in ("flood", "malformed"):  # the loop itself must keep time through these
        during = {t: largest_gap(streams.stamps[t], event.start_ns, event.end_ns + int(1e9))
                  for t in ("limb_states", "actuator_setpoints")}
        result["loop_gap_ms"] = max(during.values()) * 1e3
        failures += [f"{event.fault.label}: {t} stamp gap {g * 1e3:.1f} ms during the fault (limit "
                     f"{LOOP_GAP_S * 1e3:g} ms)" for t, g in during.items() if g > LOOP_GAP_S]
    window = (event.start_ns, min(next_start_ns, (back or event.end_ns) + int(1e9)))
    if _is_recorder(event):
        loss = recorder_loss(streams.parts, event.end_ns)
        result["bag_loss"] = loss
        if not loss["ok"]:
            failures.append(f"{event.fault.label}: {loss['lost_before_kill_s']:.2f} s lost before the kill (at "
                            f"most the open chunk: {RECORDER_LOSS_LIMIT_S:g} s), new bag: {loss['new_bag']}")
        # the bag cannot show the others while no recorder ran (limb_driver's timing monitor does)
        window = (back or event.end_ns, window[1])
    others = _others_kept_loop(event, streams, processes, window, back)
    result["others"] = others
    failures += [f"{event.fault.label}: {name} did not keep its loop: {why}" for name, why in others.items() if why]
    result["failures"] = failures
    return result


# after a reader process joins (or a restarted one has its state back) until the writers have matched
# it and sent to it: the soak's window starts that long after the last reader joined
JOIN_SETTLE_S = 2.0


def stops_loop(event: FaultEvent) -> bool:
    """A pause or kill of the process that runs limb_driver or stiffness_controller."""
    return event.fault.kind in ("kill", "pause") and (
        "limb_driver" in event.nodes or "stiffness_controller" in event.nodes)


def environment_restore_ns(event: FaultEvent) -> int | None:
    """When the soak last asked a restarted limb_driver for its operator mode back (the environment
    then pushes the arm: its setpoints follow, which is no step of the restart), else None."""
    restore = (event.details.get("restored") or {}).get("limb_driver")
    if not restore:
        return None
    asked = restore[3] if len(restore) > 3 else restore[2]
    return event.end_ns + int(1e9 * asked)


def _restored_ns(event: FaultEvent) -> int:
    """When a restarted process had its runtime state back (its last restore answered), else its end."""
    restored = event.details.get("restored") or {}
    return event.end_ns + int(1e9 * max((r[2] for r in restored.values()), default=0.0))


def excused_intervals(events: Sequence[FaultEvent], judged: Sequence[dict], recording: bool = True
                      ) -> list[tuple[int, int]]:
    """Where the whole-window criteria do not apply (ns), each such fault being judged on its own:
    - faults that stop the loop (stops_loop): from 0.1 s before the fault until a second after the
      loop was back, and for a restart until JOIN_SETTLE_S after its state was restored (the start-up
      that the soak's window leaves out at the first start too): a pause makes the driver late by
      design (it catches up 5 steps), a restarted process starts late;
    - with `recording`, a killed recorder too: from its open chunk's length before the kill until a
      second after the new one recorded (the bag's criteria cannot see that time; the driver's
      timing monitor and the answers can, so the wall-clock criteria take recording=False)."""
    out = []
    for event, verdict in zip(events, judged, strict=True):
        if not (stops_loop(event) or (recording and _is_recorder(event))):
            continue
        back = event.end_ns + int(1e9 * (verdict["recovery_s"] if verdict["recovery_s"] is not None else 60.0))
        end = back + int(1e9)
        if event.fault.kind == "kill" and not _is_recorder(event):
            end = max(end, _restored_ns(event) + int(JOIN_SETTLE_S * 1e9))
        lead = RECORDER_LOSS_LIMIT_S if _is_recorder(event) else 0.1  # a killed recorder's lost tail
        out.append((event.start_ns - int(lead * 1e9), end))
    return out


def outside(times_ns: np.ndarray, intervals: Sequence[tuple[int, int]]) -> np.ndarray:
    """Mask of the times that lie in none of `intervals`."""
    keep = np.ones(times_ns.shape, bool)
    for a, b in intervals:
        keep &= (times_ns < a) | (times_ns > b)
    return keep


def intervals_outside(times_ns: np.ndarray, intervals: Sequence[tuple[int, int]]) -> np.ndarray:
    """Intervals [ns] between consecutive times, leaving out those that overlap one of `intervals`."""
    t = np.sort(times_ns)
    a, b = t[:-1], t[1:]
    keep = np.ones(a.shape, bool)
    for lo, hi in intervals:
        keep &= (b < lo) | (a > hi)
    return (b - a)[keep]
