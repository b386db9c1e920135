"""What the soak watches while it runs: memory and CPU of every process (/proc), and a monitoring node.

The monitoring node keeps limb_driver's and the controller's /diagnostics (every limb_driver report's
publication lateness with its header stamp, so the verdict can judge each report's window), and with
`watch_topics` the header stamps and receive gaps of limb_states / actuator_setpoints. It publishes
the soak's malformed limb states too (soak --faults).
"""
from __future__ import annotations

import os
import threading
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import suite_processes
from compliant_arm_control.cdr import header_stamp_ns
from compliant_arm_control.ros.polled_subscription import PolledSubscription

MAX_GAP_MS = 2.0


# ----------------------------------------------------------------------------- processes and memory

ALLOCATOR_STEP_MB = 0.25  # one step of a process's RSS by allocation granularity (largest seen: 256 kB)


def pooled_slope(t_segments, kb_segments) -> float:
    """Least-squares slope [MB/min] of kB samples at seconds `t_segments` (one array per segment),
    each segment with its own intercept."""
    num = den = 0.0
    for t, y in zip(t_segments, kb_segments, strict=True):
        x = (np.asarray(t, float) - np.mean(t)) / 60.0
        den += float(x @ x)
        num += float(x @ ((np.asarray(y, float) - np.mean(y)) / 1024.0))
    return num / den if den > 0 else float("nan")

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
    """VmRSS and CPU samples of one process; `judged` False once a fault killed or restarted it."""

    name: str
    pid: int
    judged: bool = True
    t: list[float] = field(default_factory=list)
    rss_kb: list[int] = field(default_factory=list)
    anon_kb: list[int] = field(default_factory=list)
    cpu_s: list[float] = field(default_factory=list)

    def sample(self, now: float) -> None:
        try:
            status = proc_status_kb(self.pid)
        except OSError:  # killed by a fault: its series ends
            self.judged = False
            return
        self.cpu_s.append(cpu_seconds(self.pid))
        self.t.append(now)
        self.rss_kb.append(status["VmRSS"])
        self.anon_kb.append(status.get("RssAnon", 0))

    def slope_mb_per_min(self, after: float, until: float = float("inf"), breaks=()) -> float:
        """VmRSS slope over the samples taken from `after` to `until` seconds [MB/min]: least squares
        with one intercept per segment between `breaks` ((from, to) seconds left out), so a step at a
        fault (a restarted process's discovery) is no slope; nan without 3 samples in a segment."""
        t, rss = self._kept(after, until, breaks)
        return pooled_slope(t, rss) if t else float("nan")

    def step_effect_mb_per_min(self, after: float, until: float = float("inf"), breaks=(),
                               step_mb: float = ALLOCATOR_STEP_MB) -> float:
        """How far one allocator step of `step_mb` in the middle of a segment can move that slope
        [MB/min], the segment where it moves it most: the resolution of the memory criterion."""
        t, _ = self._kept(after, until, breaks)
        effects = []
        for k, seg in enumerate(t):
            steps = [np.zeros(len(other)) for other in t]
            steps[k] = (seg > np.median(seg)) * step_mb * 1024.0
            effects.append(abs(pooled_slope(t, steps)))
        return max(effects, default=float("inf"))

    def _kept(self, after: float, until: float, breaks) -> tuple[list, list]:
        """The samples from `after` to `until` outside `breaks`, as segments of >= 3 samples (t, rss)."""
        t, rss = np.array(self.t), np.array(self.rss_kb, float)
        keep = (t >= after) & (t <= until)
        edges = sorted(breaks)
        for a, b in edges:
            keep &= (t < a) | (t > b)
        segment = np.searchsorted([a for a, _b in edges], t)
        ts, ys = [], []
        for k in np.unique(segment[keep]):
            m = keep & (segment == k)
            if m.sum() >= 3:
                ts.append(t[m])
                ys.append(rss[m])
        return ts, ys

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
        # (the report's header stamp [ns], lateness_max_us, the worst step's stamp [ns] or None)
        self.driver_reports: list[tuple[int, int, int | None]] = []
        self.driver_rate_min = float("inf")
        self.driver_totals = RunningTotals(("sim_time", "skipped_time_s", "overruns"))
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
                self.driver_totals.update(values)
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec  # when it was computed
                worst = values.get("lateness_max_stamp_ns")  # the worst step's own stamp, where the driver says it
                self.driver_reports.append((stamp, int(values.get("lateness_max_us", 0)),
                                            int(worst) if worst and worst.isdigit() else None))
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




class RunningTotals:
    """Counters of a node summed over its restarts: a value that drops is a new process's count."""

    def __init__(self, keys):
        self.base = {k: 0.0 for k in keys}
        self.last = {k: 0.0 for k in keys}

    def update(self, values: dict[str, str]) -> None:
        for k in self.base:
            try:
                v = float(values[k])
            except (KeyError, ValueError):
                continue
            if v < self.last[k]:
                self.base[k] += self.last[k]
            self.last[k] = v

    def total(self, key: str) -> float:
        return self.base[key] + self.last[key]
