"""Soak run (not in CI): the simulated suite at 1 kHz for 10 minutes, memory flat, no control gap, no drops.

    make soak                                  # 10 minutes
    make soak SOAK_ARGS="--minutes 2"          # a shorter check
Starts limb_driver (operator mode), wrench_estimator, stiffness_controller, stiffness_estimator and
recorder as separate processes with the project's process runner, switches K among the Table 1
matrices every --k-period seconds, and measures:
- memory: VmRSS of every process every --sample-period seconds (/proc/<pid>/status), with the slope
  of a least-squares line after the warm-up;
- control gaps: intervals between consecutive limb_states and actuator_setpoints, from the bag's
  header stamps (limb_driver's simulated time; the controller echoes its input's stamp), from the
  recorder's receive times (the bag's log_time) and, with --watch-topics, from a monitoring node in
  this process (off by default: two more 1 kHz readers load the suite it measures);
- recording: after the recorder is stopped with SIGINT, whether the bag holds every limb state that
  another subscriber (the controller, the monitor if watching) received, and every 1 ms slot that
  limb_driver did not skip itself.
Criteria, over the soak window (first K update to the recorder's stop), exit 1 if one fails:
- every process's |VmRSS slope| <= --max-rss-slope MB/min;
- no interval over 2 ms between consecutive header stamps of limb_states, nor of actuator_setpoints,
  in the bag (a driver stall beyond its 5-step catch-up, a state the controller did not answer, or a
  message the recorder lost all show here);
- no dropped recording: no limb state that the controller answered or the monitor received is
  missing from the bag, no 1 ms slot is empty beyond the steps limb_driver reports it skipped, and
  the recorder's printed count equals what the bag holds;
- every K update accepted.
Receive-time gaps (recorder, monitor) are reported, not judged: a Python observer on 2 cores misses
its own deadlines. Prints a summary table, writes rss.csv and summary.json next to the bag.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import suite_processes
from compliant_arm_analysis.bag_reader import read_bag
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.cdr import header_stamp_ns
from compliant_arm_control.ros.polled_subscription import PolledSubscription
from compliant_arm_control.suite_layout import simulated_arm_nodes
from suite_client import SuiteClient

ROOT = Path(__file__).resolve().parent.parent

PERIOD_NS = 1_000_000  # limb_driver's step at rate 1000 Hz (config/limb_driver.yaml)
# A leak of one pointer (8 B) per 1 kHz message grows 0.46 MB/min, of one Python object (>= 24 B)
# >= 1.4 MB/min; 0.3 MB/min catches both. Below it stays the growth that is by design: the recorder
# keeps an index entry per MCAP chunk for the summary written at close (about 1 kB per chunk, some
# 100 chunks/min here: ~0.1 MB/min). One allocator step (256 kB arena) moves a 9-minute fit by
# < 0.05 MB/min; runs much shorter than 10 minutes cannot judge memory this finely.
DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN = 0.3
TOP_GAPS = 5
MAX_GAP_MS = 2.0
_T0 = time.monotonic()


def say(text: str) -> None:
    print(f"[{time.monotonic() - _T0:6.1f} s] {text}", flush=True)


# ----------------------------------------------------------------------------- processes and memory

def proc_status_kb(pid: int) -> dict[str, int]:
    """VmRSS, RssAnon, VmHWM of `pid` in kB (from /proc/<pid>/status)."""
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            key, _, value = line.partition(":")
            if key in ("VmRSS", "RssAnon", "VmHWM"):
                out[key] = int(value.split()[0])
    return out


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of `pid` so far [s] (/proc/<pid>/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def load_average() -> float:
    """The machine's 1-minute load average (other work perturbs the gap figures)."""
    return float(Path("/proc/loadavg").read_text().split()[0])


def children_of(pid: int) -> list[int]:
    """Processes whose parent is `pid`."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        if int(stat.rpartition(")")[2].split()[1]) == pid:
            found.append(int(entry))
    return found


def bootstrapped_in_place(proc: suite_processes.SuiteProcess) -> str:
    """'' when proc.popen.pid is the node itself, else what is wrong.

    The ROS wheels' bootstrapper re-executes the interpreter once (os.execve, same pid) with a guard
    variable set; once that variable is in the pid's environment, the pid runs the node, and a node
    with child processes would mean its memory is elsewhere.
    """
    pid = proc.popen.pid
    try:
        environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError as exc:
        return f"cannot read /proc/{pid}: {exc}"
    if b"_ROS_WHEELS_BOOTSTRAP_COMPLETE=1" not in environ:
        return "not re-executed by the bootstrapper yet"
    if proc.command[0].encode() not in cmdline:
        return f"runs {cmdline[:2]}, not {proc.command[0]}"
    kids = children_of(pid)
    return f"has child processes {kids}" if kids else ""


@dataclass
class MemorySeries:
    name: str
    pid: int
    t: list[float] = field(default_factory=list)
    rss_kb: list[int] = field(default_factory=list)
    anon_kb: list[int] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)

    def sample(self, now: float) -> None:
        status = proc_status_kb(self.pid)
        self.cpu_s.append(cpu_seconds(self.pid))
        self.t.append(now)
        self.rss_kb.append(status["VmRSS"])
        self.anon_kb.append(status.get("RssAnon", 0))

    def slope_mb_per_min(self, after: float, until: float = float("inf")) -> float:
        """Least-squares slope of VmRSS over the samples taken from `after` to `until` seconds [MB/min]."""
        t = np.array(self.t)
        keep = (t >= after) & (t <= until)
        if keep.sum() < 3:
            return float("nan")
        return float(np.polyfit(t[keep] / 60.0, np.array(self.rss_kb)[keep] / 1024.0, 1)[0])

    def cpu_percent(self) -> float:
        """Mean CPU use between the first and the last sample [% of one core]."""
        return 100.0 * (self.cpu_s[-1] - self.cpu_s[0]) / max(1e-9, self.t[-1] - self.t[0])

    def rss_at(self, after: float) -> float:
        """VmRSS [MB] of the first sample at or after `after` seconds."""
        i = next(i for i, t in enumerate(self.t) if t >= after)
        return self.rss_kb[i] / 1024.0


# ----------------------------------------------------------------------------- the monitoring node

class GapTracker:
    """Largest interval between consecutive arrivals and how many exceed the limit (online)."""

    def __init__(self, limit_s: float):
        self.limit = limit_s
        self.reset()

    def reset(self) -> None:
        self.last = None
        self.count = 0
        self.largest = 0.0
        self.over = 0

    def add(self, now: float) -> None:
        if self.last is not None:
            gap = now - self.last
            if gap > self.largest:
                self.largest = gap
            if gap > self.limit:
                self.over += 1
        self.last = now
        self.count += 1


class Monitor:
    """A node of this process: limb_driver's / the controller's /diagnostics and, with `watch_topics`,
    header stamps and receive gaps of limb_states / actuator_setpoints (raw, taken every 20 ms);
    spun on its own thread.

    Watching the 1 kHz topics is off by default: two more readers cost limb_driver and the controller
    about 10 % of a core each, and this process as much again (make soak SOAK_ARGS=--watch-topics
    shows it), which is the load whose effect the soak measures. The controller's answers (the
    stamps it echoes into actuator_setpoints) prove a recorder drop without them."""

    TOPICS = ("limb_states", "actuator_setpoints")

    def __init__(self, domain_id: int, watch_topics: bool = False):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("soak_monitor", context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stamps = {t: array("q") for t in self.TOPICS}
        self.gaps = {t: GapTracker(MAX_GAP_MS * 1e-3) for t in self.TOPICS}
        self.driver: dict[str, str] = {}
        self.controller: dict[str, str] = {}
        self.driver_lateness_max_us = 0
        self.driver_rate_min = float("inf")
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.queues = {}
        if watch_topics:  # taken every 20 ms, not a callback each: two 1 kHz callbacks cost half a core
            self.queues = {t: PolledSubscription(self.node, JointState, t, qos, raw=True) for t in self.TOPICS}
            self.node.create_timer(0.02, self._take)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _take(self) -> None:
        for topic, queue in self.queues.items():
            stamps, gaps = self.stamps[topic].append, self.gaps[topic].add
            for data, info in queue.take_all():
                gaps(info["received_timestamp"] * 1e-9)  # when DDS received it, however late it is taken
                stamps(header_stamp_ns(data))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name.startswith("limb_driver"):
                self.driver = values
                self.driver_lateness_max_us = max(self.driver_lateness_max_us, int(values.get("lateness_max_us", 0)))
                rate = float(values.get("rate_hz", 0.0))
                if rate > 0.0:
                    self.driver_rate_min = min(self.driver_rate_min, rate)
            elif status.name.startswith("stiffness_controller"):
                self.controller = values

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception:  # shutdown races end the spin
                if self._stop.is_set():
                    return
                raise

    def close(self) -> None:
        """Stop receiving (the stamp arrays are then safe to view with numpy) and leave the graph."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.executor.shutdown()
        for queue in self.queues.values():
            queue.destroy()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


# ----------------------------------------------------------------------------- analysis of the bag

def stamps_ns(topic_data) -> np.ndarray:
    return (topic_data["header.stamp.sec"].astype(np.int64) * 1_000_000_000
            + topic_data["header.stamp.nanosec"].astype(np.int64))


class _Rows:
    """The rows of a TopicData whose header stamp lies within a window."""

    def __init__(self, data, keep: np.ndarray):
        self.fields = {k: v[keep] for k, v in data.fields.items() if k.startswith("header.stamp.")}
        self.log_time = data.log_time[keep]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.fields[key]

    def __len__(self) -> int:
        return len(self.log_time)


def _within(data, window: tuple[int, int]) -> _Rows:
    s = stamps_ns(data)
    return _Rows(data, (s >= window[0]) & (s <= window[1]))


def interval_stats(times_ns: np.ndarray) -> dict:
    """Largest interval [ms] between consecutive times and how many exceed MAX_GAP_MS."""
    if len(times_ns) < 2:
        return {"largest_ms": float("nan"), "over_2ms": 0, "intervals": 0}
    d = np.diff(np.sort(times_ns)) * 1e-6
    return {"largest_ms": float(d.max()), "over_2ms": int((d > MAX_GAP_MS).sum()), "intervals": int(d.size)}


def on_grid(stamps: np.ndarray, origin: int) -> tuple[np.ndarray, np.ndarray]:
    """(slot index of each stamp on limb_driver's 1 ms grid from `origin`, whether it lies on it).

    Stamps are origin + round((t + slip) * 1e9) with t a float sum of steps, so a few ns of rounding
    are allowed; the controller's hold messages (stale input) carry wall-clock stamps off the grid.
    """
    offset = stamps - origin
    slot = np.rint(offset / PERIOD_NS).astype(np.int64)
    return slot, np.abs(offset - slot * PERIOD_NS) < 1000


def largest_gaps(stamps: np.ndarray, log_time: np.ndarray, origin: int, seen_slots: np.ndarray) -> list[dict]:
    """The TOP_GAPS largest stamp gaps of the bag's limb_states: where, how long, how long the recorder
    waited between the two messages, and how many of the missing slots another subscriber received
    (those the recorder lost; the rest limb_driver skipped, or every subscriber lost)."""
    order = np.argsort(stamps, kind="stable")
    stamps, log_time = stamps[order], log_time[order]
    d = np.diff(stamps)
    out = []
    for j in np.argsort(d)[::-1][:TOP_GAPS]:
        if d[j] <= 1.5 * PERIOD_NS:
            break
        a, b = (int(round((stamps[k] - origin) / PERIOD_NS)) for k in (j, j + 1))
        seen = int(np.searchsorted(seen_slots, b) - np.searchsorted(seen_slots, a + 1))
        out.append({"t_s": (stamps[j] - origin) * 1e-9, "gap_ms": d[j] * 1e-6, "missing": b - a - 1,
                    "received_elsewhere": seen, "recorder_waited_ms": (log_time[j + 1] - log_time[j]) * 1e-6})
    return out


def recorder_counts(log_text: str) -> dict[str, int]:
    """Per-topic counts the recorder printed at exit."""
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"^\s+(\S+): (\d+) \(", log_text, re.M)}


def skipped_steps(diagnostics: dict[str, str]) -> int:
    """Steps limb_driver skipped so far after stalls (its /diagnostics skipped_time_s, in ms)."""
    value = float(diagnostics.get("skipped_time_s", "nan"))
    return round(value * 1000.0) if np.isfinite(value) else 0


def analyse_recording(bag: Path, monitor: Monitor, window: tuple[int, int], skipped_in_window: int) -> dict:
    """Gaps and completeness of the bag's limb_states / actuator_setpoints stamped within `window` (ns)."""
    data = read_bag(bag, topics=["limb_states", "actuator_setpoints"])
    bag_counts = {"limb_states": len(data["limb_states"]), "actuator_setpoints": len(data["actuator_setpoints"])}
    limb, setp = (_within(data[t], window) for t in ("limb_states", "actuator_setpoints"))
    limb_stamps = stamps_ns(limb)
    first, last = int(limb_stamps.min()), int(limb_stamps.max())
    slots, on = on_grid(limb_stamps, first)
    unique_slots = np.unique(slots[on])
    # every grid slot in the window (the recorder ran from before its start to 1 s after its end, so
    # an empty head or tail is lost recording too)
    span_slots = (window[1] - first) // PERIOD_NS + 1 + (first - window[0]) // PERIOD_NS
    missing = span_slots - unique_slots.size

    set_stamps = stamps_ns(setp)
    set_slots, set_on = on_grid(set_stamps, first)
    answered = np.unique(set_slots[set_on])
    answered_missing = np.setdiff1d(answered, unique_slots).size

    seen, seen_slots = {}, [answered]
    for topic in Monitor.TOPICS:
        s = np.frombuffer(monitor.stamps[topic], np.int64)
        s = s[(s >= window[0]) & (s <= window[1])]
        sl, son = on_grid(s, first)
        sl = np.unique(sl[son])
        seen_slots.append(sl)
        seen[topic] = {"in_window": int(sl.size), "missing_from_bag": int(np.setdiff1d(sl, unique_slots).size)}
    # a slot some other subscriber received (controller, monitor) but the bag lacks: the recorder lost it
    seen_slots = np.unique(np.concatenate(seen_slots))
    proven_drops = int(np.setdiff1d(seen_slots, unique_slots).size)
    unexplained = max(0, missing - proven_drops - skipped_in_window)
    return {
        "largest_limb_states_gaps": largest_gaps(limb_stamps, limb.log_time, first, seen_slots),
        "window_s": (window[1] - window[0]) * 1e-9,
        "bag_counts": bag_counts,
        "limb_states": {
            "in_window": len(limb), "duplicates": int(on.sum() - unique_slots.size),
            "off_grid": int((~on).sum()), "span_slots": span_slots, "missing_slots": missing,
            "stamp_gaps": interval_stats(limb_stamps), "recorder_receive_gaps": interval_stats(limb.log_time),
        },
        "actuator_setpoints": {
            "in_window": len(setp), "on_grid": int(set_on.sum()),
            "answered_in_window": int(answered.size), "answered_missing_from_bag": int(answered_missing),
            "stamp_gaps": interval_stats(set_stamps[set_on]), "recorder_receive_gaps": interval_stats(setp.log_time),
        },
        "monitor_seen": seen,
        "driver_skipped_steps": skipped_in_window,
        "proven_drops": proven_drops,
        "unexplained_missing": unexplained,
        "bag_seconds": (last - first) * 1e-9,
        "head_ms": (first - window[0]) * 1e-6,
        "tail_ms": (window[1] - last) * 1e-6,
    }


# ----------------------------------------------------------------------------- the run

def config_files(spec) -> list[Path]:
    return [ROOT / package / "config" / name for package, name in spec.config_files]


def start_suite(group: suite_processes.ProcessGroup, bag: Path) -> list[suite_processes.SuiteProcess]:
    procs = [group.start(spec.executable, param_files=config_files(spec)[1:])
             for spec in simulated_arm_nodes()]
    procs.append(group.start("recorder", "-o", str(bag), ros_args=False))
    return procs


def verify_pids(procs) -> None:
    deadline = time.monotonic() + 20.0
    for proc in procs:
        while (problem := bootstrapped_in_place(proc)) and time.monotonic() < deadline:
            time.sleep(0.2)
        if problem:
            raise RuntimeError(f"{proc.name} (pid {proc.popen.pid}): {problem}")
    say("pids verified: each is the node itself after the bootstrapper's in-place re-exec, no children")


def run_soak(args, out: Path, bag: Path) -> dict:
    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    group = suite_processes.ProcessGroup(domain, out / "logs")
    monitor = params = None
    result: dict = {"k_updates": {"accepted": 0, "refused": []}}
    try:
        say(f"starting the suite (ROS_DOMAIN_ID={domain}, loopback only; logs in {out / 'logs'})")
        procs = start_suite(group, bag)
        recorder = procs[-1]
        monitor = Monitor(domain, args.watch_topics)
        params = SuiteClient(domain, "soak_parameters", watch_topics=False, signal_handlers=False)
        if not suite_processes.wait_until(lambda: float(monitor.driver.get("sim_time", 0.0)) > 0.1, 40.0, 0.1):
            raise RuntimeError("limb_driver reports no simulation steps on /diagnostics within 40 s:\n"
                               + group.report())
        verify_pids(procs)
        result["scheduling"] = {p.name: suite_processes.scheduling_of(p.popen.pid) for p in procs}
        ok, reason = params.set_parameter("limb_driver", "environment.mode", "operator")
        if not ok:
            raise RuntimeError(f"limb_driver refused operator mode: {reason}")
        series = [MemorySeries(p.name, p.popen.pid) for p in procs]
        duration = args.minutes * 60.0
        for tracker in monitor.gaps.values():
            tracker.reset()
        monitor.driver_lateness_max_us, monitor.driver_rate_min = 0, float("inf")
        start, start_ns = time.monotonic(), time.time_ns()
        driver_at_start = dict(monitor.driver)
        next_sample = next_k = next_report = start
        k_index = 0
        loads: list[float] = []
        own_cpu = time.process_time()
        machine_at_start = suite_processes.machine_cpu_ticks()
        say(f"soak for {args.minutes:g} min: operator mode, K switched every {args.k_period:g} s, "
            f"RSS every {args.sample_period:g} s")
        while (now := time.monotonic()) < start + duration:
            dead = [p.name for p in procs if not p.alive()]
            if dead:
                raise RuntimeError(f"process(es) exited during the soak: {', '.join(dead)}\n" + group.report())
            if now >= next_sample:
                for s in series:
                    s.sample(now - start)
                loads.append(load_average())
                next_sample += args.sample_period
            if now >= next_k:
                experiment = TABLE1[k_index % len(TABLE1)]
                ok, reason = params.set_parameter("stiffness_controller", "cartesian_stiffness",
                                        [float(v) for v in experiment.desired.ravel()])
                if ok:
                    result["k_updates"]["accepted"] += 1
                else:
                    result["k_updates"]["refused"].append(f"experiment {experiment.number}: {reason}")
                k_index += 1
                next_k += args.k_period
            if now >= next_report:
                rss = ", ".join(f"{s.name} {s.rss_kb[-1] / 1024:.1f}" for s in series)
                say(f"K = Table 1 exp {TABLE1[(k_index - 1) % len(TABLE1)].number}; limb_driver at "
                    f"{monitor.driver.get('sim_time', '?')} s simulated; RSS MB: {rss}")
                next_report += 60.0
            time.sleep(max(0.0, min(next_sample, next_k, next_report, start + duration) - time.monotonic()))
        for s in series:
            s.sample(time.monotonic() - start)
        window = (start_ns, time.time_ns())
        result["monitor_gaps"] = {t: vars(g).copy() for t, g in monitor.gaps.items()}
        result["soak_process_cpu_percent"] = 100.0 * (time.process_time() - own_cpu) / duration
        busy, steal, total = (b - a for a, b in zip(machine_at_start, suite_processes.machine_cpu_ticks(), strict=True))
        result["machine_cpu"] = {"busy_percent": 100.0 * busy / total, "steal_percent": 100.0 * steal / total}
        time.sleep(1.0)  # diagnostics covering the window's last second reach the monitor
        say("stopping the recorder (SIGINT) so the bag is closed properly")
        group.stop(recorder)
        result["recorder_exit"] = recorder.popen.returncode
        result["recorder_counts"] = recorder_counts(recorder.output())
        result["series"] = series
        result["load_average"] = loads
        monitor.close()  # appending to the stamp arrays must stop before numpy views them
        result["driver"] = dict(monitor.driver)
        result["driver_at_start"] = driver_at_start
        result["controller"] = dict(monitor.controller)
        result["driver_lateness_max_us"] = monitor.driver_lateness_max_us
        result["driver_rate_min"] = monitor.driver_rate_min
        say("reading the bag")
        # diagnostics from <= 1 s before the start and >= 1 s after the end: an upper bound of the window's
        skipped = skipped_steps(monitor.driver) - skipped_steps(driver_at_start)
        result["recording"] = analyse_recording(bag, monitor, window, skipped)
    finally:
        for closable in (params, monitor):
            if closable is not None:
                closable.close()
        group.stop_all()
    return result


# ----------------------------------------------------------------------------- the summary

def summarise(result: dict, args, out: Path) -> int:
    warmup = min(60.0, 0.25 * args.minutes * 60.0)
    failures = []
    half = 0.5 * (warmup + args.minutes * 60.0)
    print(f"\nMemory (VmRSS; slope = least-squares line over the samples after the {warmup:.0f} s warm-up; "
          f"flat = |slope| <= {args.max_rss_slope:g} MB/min; a leak grows as fast in the second half, "
          f"a filling buffer slower)")
    print(f"  {'process':22s} {'pid':>7s} {'start MB':>9s} {'warm MB':>8s} {'end MB':>8s} {'peak MB':>8s} "
          f"{'MB/min':>8s} {'2nd half':>8s} {'CPU %':>6s}  verdict")
    memory = {}
    for s in result["series"]:
        slope = s.slope_mb_per_min(warmup)
        late = s.slope_mb_per_min(half)
        flat = abs(slope) <= args.max_rss_slope
        memory[s.name] = {"pid": s.pid, "start_mb": s.rss_kb[0] / 1024, "after_warmup_mb": s.rss_at(warmup),
                          "end_mb": s.rss_kb[-1] / 1024, "peak_mb": max(s.rss_kb) / 1024, "slope_mb_per_min": slope,
                          "samples": len(s.t), "cpu_percent": s.cpu_percent(),
                          "second_half_slope_mb_per_min": late}
        m = memory[s.name]
        print(f"  {s.name:22s} {s.pid:7d} {m['start_mb']:9.1f} {m['after_warmup_mb']:8.1f} {m['end_mb']:8.1f} "
              f"{m['peak_mb']:8.1f} {slope:+8.3f} {late:+8.3f} {s.cpu_percent():6.1f}  {'flat' if flat else 'GROWING' if slope > 0 else 'SHRINKING'}")
        if not flat:
            failures.append(f"memory of {s.name} not flat: {slope:+.3f} MB/min")

    print("  scheduling: " + "; ".join(f"{name} {how}" for name, how in result["scheduling"].items()))
    machine = result["machine_cpu"]
    print(f"  CPU: the suite {sum(m['cpu_percent'] for m in memory.values()):.0f} % of one core in all; the "
          f"machine's {os.cpu_count()} cores {machine['busy_percent']:.1f} % busy, {machine['steal_percent']:.2f} % "
          f"stolen by the hypervisor (/proc/stat over the window)")
    loads = result["load_average"]
    print(f"  this process (monitor, parameter client): {result['soak_process_cpu_percent']:.1f} % CPU; "
          f"machine load average (1 min) during the soak: mean {np.mean(loads):.2f}, max {max(loads):.2f} "
          f"on {os.cpu_count()} cores")
    rec = result["recording"]
    ls, sp, mon = rec["limb_states"], rec["actuator_setpoints"], result["monitor_gaps"]
    print(f"\nGaps between consecutive messages (largest [ms] / intervals > {MAX_GAP_MS:g} ms / intervals)")
    print(f"  {'':20s} {'bag header stamps':>26s} {'recorder receive (log_time)':>30s} {'monitor receive':>26s}")
    for name, topic in (("limb_states", ls), ("actuator_setpoints", sp)):
        st, rr, mg = topic["stamp_gaps"], topic["recorder_receive_gaps"], mon[name]
        print(f"  {name:20s} {st['largest_ms']:9.3f} / {st['over_2ms']:6d} / {st['intervals']:7d}"
              f" {rr['largest_ms']:12.3f} / {rr['over_2ms']:6d} / {rr['intervals']:7d}"
              + (f" {mg['largest'] * 1e3:9.3f} / {mg['over']:6d} / {max(0, mg['count'] - 1):7d}"
                 if mg["count"] else f" {'not watched':>26s}"))
        if st["largest_ms"] > MAX_GAP_MS:
            failures.append(f"{name}: {st['over_2ms']} stamp gap(s) > {MAX_GAP_MS:g} ms in the bag, "
                            f"largest {st['largest_ms']:.3f} ms")

    for g in rec["largest_limb_states_gaps"]:
        print(f"    limb_states gap {g['t_s']:7.2f} s into the soak: {g['gap_ms']:8.3f} ms, {g['missing']} missing, "
              f"{g['received_elsewhere']} of them received by the controller or the monitor; the recorder "
              f"received the two messages {g['recorder_waited_ms']:.1f} ms apart")
    driver, ctrl = result["driver"], result["controller"]
    d0 = result["driver_at_start"]
    published = round((float(driver["sim_time"]) - float(d0["sim_time"])) * 1000.0)
    overruns = int(driver.get("overruns", 0)) - int(d0.get("overruns", 0))
    print(f"\nCounts (soak window: {rec['window_s']:.1f} s, from the first K update to the recorder's stop)")
    print(f"  limb_driver published {published} limb_states (its /diagnostics sim_time, <= 1 s before the window "
          f"to >= 1 s after it); skipped steps {rec['driver_skipped_steps']} in {overruns} overrun(s); "
          f"publication lateness max {result['driver_lateness_max_us'] / 1000:.3f} ms (its 2 s windows); "
          f"lowest 2 s rate {result['driver_rate_min']:.1f} Hz")
    print(f"  stiffness_controller cycles {ctrl.get('cycles', '?')}, dropped inputs {ctrl.get('dropped_inputs', '?')}")
    counts = result["recorder_counts"]
    print(f"  recorder printed: limb_states {counts.get('/limb_states', '?')}, actuator_setpoints "
          f"{counts.get('/actuator_setpoints', '?')} (exit {result['recorder_exit']}); read back from the bag: "
          f"{rec['bag_counts']['limb_states']}, {rec['bag_counts']['actuator_setpoints']}")
    print(f"  bag limb_states in the window: {ls['in_window']} over {rec['bag_seconds']:.1f} s, "
          f"first {rec['head_ms']:.1f} ms after the window's start, last {rec['tail_ms']:.1f} ms before its end; {ls['span_slots']} 1 ms slots, "
          f"{ls['missing_slots']} without a message, {ls['duplicates']} duplicates, {ls['off_grid']} off the grid")
    print(f"  controller answers in the window: {sp['answered_in_window']}, their limb state missing from "
          f"the bag: {sp['answered_missing_from_bag']}")
    for topic, seen in rec["monitor_seen"].items() if result["monitor_gaps"]["limb_states"]["count"] else ():
        print(f"  monitor received {seen['in_window']} {topic} in the window; limb state missing from the "
              f"bag: {seen['missing_from_bag']}")
    print(f"  dropped by the recorder: {rec['proven_drops']} proven (another subscriber got them), "
          f"{rec['unexplained_missing']} missing slots not explained by limb_driver's skipped steps")
    if counts.get("/limb_states") != rec["bag_counts"]["limb_states"]:
        failures.append(f"recorder printed {counts.get('/limb_states')} limb_states, "
                        f"the bag holds {rec['bag_counts']['limb_states']}")
    if result["recorder_exit"] != 0:
        failures.append(f"recorder exited {result['recorder_exit']} on SIGINT")
    if rec["proven_drops"] or rec["unexplained_missing"] or ls["duplicates"]:
        failures.append(f"recording: {rec['proven_drops']} proven drops, {rec['unexplained_missing']} unexplained "
                        f"missing slots, {ls['duplicates']} duplicates")
    refused = result["k_updates"]["refused"]
    print(f"  K updates accepted: {result['k_updates']['accepted']}, refused: {len(refused)}")
    if refused:
        failures.append("K updates refused: " + "; ".join(refused))

    summary = {"minutes": args.minutes, "memory": memory, "recording": rec, "monitor_gaps": mon,
               "driver": driver, "driver_at_start": d0, "controller": ctrl, "recorder_counts": counts, "k_updates": result["k_updates"],
               "driver_lateness_max_us": result["driver_lateness_max_us"], "load_average": loads,
               "soak_process_cpu_percent": result["soak_process_cpu_percent"], "machine_cpu": result["machine_cpu"],
               "scheduling": result["scheduling"], "failures": failures}
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    with open(out / "rss.csv", "w") as f:
        f.write("process,pid,t_s,vm_rss_kb,rss_anon_kb\n")
        for s in result["series"]:
            for t, rss, anon in zip(s.t, s.rss_kb, s.anon_kb, strict=True):
                f.write(f"{s.name},{s.pid},{t:.2f},{rss},{anon}\n")
    print(f"\nwritten: {out / 'summary.json'}, {out / 'rss.csv'}, bag {out / 'soak_bag'}")
    print("Receive-time gaps are reported, not judged: they include the scheduling of the observing "
          "Python process; the criteria use limb_driver's stamps, in which a stall of the driver longer "
          "than its catch-up (5 steps) shows as a gap.")
    if failures:
        print("\nSOAK FAILED:\n  " + "\n  ".join(failures))
        return 1
    print("\nsoak passed: memory flat, no stamp gap over 2 ms, no dropped recording")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="soak duration [10]")
    parser.add_argument("--watch-topics", action="store_true",
                        help="also subscribe to limb_states / actuator_setpoints here (costs the suite CPU)")
    parser.add_argument("--k-period", type=float, default=30.0, help="seconds between K changes [30]")
    parser.add_argument("--sample-period", type=float, default=5.0, help="seconds between RSS samples [5]")
    parser.add_argument("--max-rss-slope", type=float, default=DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN,
                        help=f"flat memory: |VmRSS slope| at most this [MB/min, {DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN}]")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "soak"),
                        help="folder for the bag, logs, rss.csv, summary.json [benchmarks/results/soak]")
    args = parser.parse_args()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "soak_bag"
    if bag.exists():
        subprocess.run(["rm", "-rf", str(bag)], check=True)
    return suite_processes.run_script("soak", lambda: summarise(run_soak(args, out, bag), args, out))


if __name__ == "__main__":
    sys.exit(main())
