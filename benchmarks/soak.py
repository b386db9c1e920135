"""Soak run (not in CI): the simulated suite at 1 kHz for 10 minutes, memory flat, no control gap, no drops.

    make soak                                  # 10 minutes, the composed layout
    make soak SOAK_ARGS="--minutes 2"          # a shorter check
    make soak SOAK_ARGS="--separate"           # one process per node
    make soak SOAK_ARGS="--faults"             # with a kill, pause, flood and malformed input each
Starts the suite in its chosen layout (limb_driver, stiffness_controller and wrench_estimator in one
arm_container; stiffness_estimator, arm_markers and the recorder in processes of their own; --separate:
a process per node) with the project's process runner (the container publishing asynchronously; the
caller's RMW_FASTRTPS_PUBLICATION_MODE / FASTRTPS_DEFAULT_PROFILES_FILE apply where set, which is how
the variants in docs/soak.md were compared), switches K among the Table 1 matrices every
--k-period seconds, and measures:
- memory: VmRSS of every process every --sample-period seconds (/proc/<pid>/status), with the slope
  of a least-squares line after the warm-up (one intercept per stretch between faults);
- control gaps: intervals between consecutive limb_states and actuator_setpoints, from the bag's
  header stamps (limb_driver's simulated time; the controller echoes its input's stamp), from the
  recorder's receive times (the bag's log_time) and, with --watch-topics, from a monitoring node in
  this process (off by default: two more 1 kHz readers load the suite it measures);
- wall-clock timing: limb_driver's publication lateness (its own timing monitor, on /diagnostics)
  and the controller's answer latency (receive time of a setpoint minus that of the limb state it
  answers, both at the recorder): a driver that stalls and catches up leaves no gap in the stamps;
- recording: after the recorder is stopped with SIGINT, whether the bag holds every limb state that
  another subscriber (the controller, the monitor if watching) received, and every 1 ms slot that
  limb_driver did not skip itself.
The criteria are in tools/soak_verdict.py, the faults and their judging in tools/soak_faults.py; exit 1
if one fails. Receive-time gaps (recorder, monitor) are reported, not judged: a Python observer on 2
cores misses its own deadlines. Prints a summary, writes rss.csv and summary.json next to the bag.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from soak_bag import analyse_recording, read_streams, recorder_counts
from soak_fault_runner import FaultRunner, recorder_bag
from soak_faults import (
    JOIN_SETTLE_S,
    excused_intervals,
    fault_schedule,
    judge_fault,
    restart_reference,
)
from soak_monitor import MemorySeries, Monitor, bootstrapped_in_place, load_average
from soak_report import print_counts, print_faults, print_gaps, print_memory
from soak_verdict import failures, judged_reports

import suite_processes
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import load_arm_config
from compliant_arm_control.suite_layout import (
    DEFAULT_OBSERVER_TRANSPORT,
    OBSERVER_TRANSPORTS,
    simulated_arm_nodes,
)
from compliant_arm_control.suite_layout import processes as layout_processes
from suite_client import SuiteClient

ROOT = Path(__file__).resolve().parent.parent

# A leak of one pointer (8 B) per 1 kHz message grows 0.46 MB/min, of one Python object (>= 24 B)
# >= 1.4 MB/min; 0.3 MB/min catches both. Below it stays the growth that is by design: the recorder
# keeps an index entry per MCAP chunk for the summary written at close (about 1 kB per chunk, some
# 100 chunks/min here: ~0.1 MB/min). One allocator step (256 kB) moves a 9-minute fit by
# < 0.05 MB/min, a 1.5-minute one by 0.25: memory is judged only where one step moves the fit by at
# most half the limit (soak_verdict.memory_judged; docs/soak.md, "Memory: what a slope ... can show").
DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN = 0.3
_T0 = time.monotonic()


def say(text: str) -> None:
    print(f"[{time.monotonic() - _T0:6.1f} s] {text}", flush=True)


# ----------------------------------------------------------------------------- starting

def start_recorder(group: suite_processes.ProcessGroup, bag: Path) -> suite_processes.SuiteProcess:
    return group.start("recorder", "-o", str(bag), ros_args=False, name="recorder")


def start_suite(group: suite_processes.ProcessGroup, bag: Path, compose: bool) -> dict:
    """The suite in its layout plus the recorder: name -> (ProcessSpec, or None for the recorder, SuiteProcess)."""
    specs = layout_processes(simulated_arm_nodes(), compose)
    procs = {spec.name or spec.executable: (spec, group.start_process(spec)) for spec in specs}
    procs["recorder"] = (None, start_recorder(group, bag))
    return procs


def verify_pids(procs) -> None:
    deadline = time.monotonic() + 20.0
    for proc in procs:
        while (problem := bootstrapped_in_place(proc)) and time.monotonic() < deadline:
            time.sleep(0.2)
        if problem:
            raise RuntimeError(f"{proc.name} (pid {proc.popen.pid}): {problem}")
    say("pids verified: each is the node itself after the bootstrapper's in-place re-exec, no children")


# The suite's readers of limb_states (the recorder's node is "recorder"). Fast DDS opens a reader
# process's shared-memory port in the thread of the first write that goes to it, here limb_driver's
# publish; opening an existing port runs a health check that sleeps 333 ms (a third of its 1 s
# timeout) whenever one of the port's idle listeners was verified since its last wake-up. So a process
# that joins can stall the 1 kHz loop by 333 ms once; the window starts after every one has joined.
LIMB_STATES_READERS = ("stiffness_controller", "wrench_estimator", "stiffness_estimator", "arm_markers", "recorder")
# JOIN_SETTLE_S (soak_faults): after the last reader is in the graph, the writer has matched it and sent to it


def missing_readers(node, readers=LIMB_STATES_READERS) -> list[str]:
    """The nodes of `readers` that have no limb_states subscription in the ROS graph yet."""
    subscribed = {info.node_name for info in node.get_subscriptions_info_by_topic("/limb_states")}
    return [r for r in readers if r not in subscribed]


def wait_for_suite(group, monitor: Monitor, params: SuiteClient, procs: dict) -> None:
    """limb_driver stepping, every pid the node itself, every reader of limb_states joined, operator mode on."""
    if not suite_processes.wait_until(lambda: float(monitor.driver.get("sim_time", 0.0)) > 0.1, 40.0, 0.1):
        raise RuntimeError("limb_driver reports no simulation steps on /diagnostics within 40 s:\n" + group.report())
    verify_pids([p for _spec, p in procs.values()])
    if not suite_processes.wait_until(lambda: not missing_readers(params.node), 40.0, 0.1):
        raise RuntimeError(f"no limb_states subscription from {', '.join(missing_readers(params.node))} "
                           "within 40 s:\n" + group.report())
    time.sleep(JOIN_SETTLE_S)
    say(f"every reader of limb_states joined ({', '.join(LIMB_STATES_READERS)}); limb_driver skipped "
        f"{round(monitor.driver_totals.total('skipped_time_s') * 1000.0)} steps during the start-up")
    ok, reason = params.set_parameter("limb_driver", "environment.mode", "operator")
    if not ok:
        raise RuntimeError(f"limb_driver refused operator mode: {reason}")


# ----------------------------------------------------------------------------- the run

class SoakRun:
    """One soak: the suite, its observers, the K schedule, the faults, the samples."""

    def __init__(self, args, out: Path, bag: Path):
        self.args, self.out, self.bag = args, out, bag
        self.domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
        self.group = suite_processes.ProcessGroup(self.domain, out / "logs", args.observer_transport)
        self.result: dict = {"k_updates": {"accepted": 0, "refused": []}, "layout": "separate" if args.separate
                             else "composed", "observer_transport": self.group.observer_transport,
                             "fault_events": []}
        self.k_index, self.current_k = 0, [float(v) for v in TABLE1[0].desired.ravel()]
        self.monitor = self.params = self.runner = None

    def run(self) -> dict:
        try:
            self._start()
            self._loop()
            self._finish()
        finally:
            for closable in (self.params, self.monitor):
                if closable is not None:
                    closable.close()
            self.group.stop_all()
        return self.result

    def _start(self) -> None:
        say(f"starting the suite, {self.result['layout']} layout, observers on {self.group.observer_transport} "
            f"(ROS_DOMAIN_ID={self.domain}, loopback only; "
            f"logs in {self.out / 'logs'})")
        self.procs = start_suite(self.group, self.bag, not self.args.separate)
        self.monitor = Monitor(self.domain, self.args.watch_topics)
        self.params = SuiteClient(self.domain, "soak_parameters", watch_topics=False, signal_handlers=False)
        wait_for_suite(self.group, self.monitor, self.params, self.procs)
        self.result["scheduling"] = {n: suite_processes.scheduling_of(p.popen.pid) for n, (_s, p) in self.procs.items()}
        self.result["shm_listeners"] = {n: suite_processes.shared_memory_listeners(p.popen.pid)
                                        for n, (_s, p) in self.procs.items()}
        say("shared-memory listener threads: " + "; ".join(
            f"{n} {len(t)}" for n, t in self.result["shm_listeners"].items()))
        self.series = [MemorySeries(n, p.popen.pid) for n, (_s, p) in self.procs.items()]
        layout = layout_names(not self.args.separate)
        self.result["processes"] = layout
        self.faults = fault_schedule(self.args.minutes * 60.0, layout) if self.args.faults else []
        self.runner = FaultRunner(self.group, self.procs, self.params.node, self.params,
                                  lambda n: start_recorder(self.group, recorder_bag(self.bag, n)),
                                  self._restore, self._controller_drops, say)

    def _controller_drops(self) -> int | None:
        value = self.monitor.controller.get("dropped_inputs")
        return int(value) if value is not None else None

    def _restore(self, nodes, timeout: float) -> dict:
        """A restarted node's runtime state back: the driver's operator mode, the controller's K.
        Per node (accepted, reason, s until answered, s until last asked), from the restart.
        Asked again every 2 s: a request can go to the killed process's service, which DDS still
        lists until its lease expires, and is then never answered."""
        wanted = {"limb_driver": ("environment.mode", "operator"),
                  "stiffness_controller": ("cartesian_stiffness", self.current_k)}
        done = {}
        deadline = time.monotonic() + timeout
        for node in (n for n in nodes if n in wanted):
            ok, reason, asked = False, "not asked", 0.0
            while not ok and time.monotonic() < deadline:
                asked = timeout - (deadline - time.monotonic())
                ok, reason = self.params.set_parameter(node, *wanted[node], timeout=2.0)
            # (ok, reason, answered, asked for the last time): seconds after the restart
            done[node] = (ok, reason, round(timeout - (deadline - time.monotonic()), 2), round(asked, 3))
        return done

    def _switch_k(self) -> None:
        experiment = TABLE1[self.k_index % len(TABLE1)]
        self.current_k = [float(v) for v in experiment.desired.ravel()]
        ok, reason = self.params.set_parameter("stiffness_controller", "cartesian_stiffness", self.current_k)
        if ok:
            self.result["k_updates"]["accepted"] += 1
        else:
            self.result["k_updates"]["refused"].append(f"experiment {experiment.number}: {reason}")
        self.k_index += 1

    def _check_alive(self) -> None:
        dead = [n for n, (_s, p) in self.procs.items() if not p.alive()]
        if dead:
            raise RuntimeError(f"process(es) exited during the soak: {', '.join(dead)}\n" + self.group.report())

    def _run_fault(self, start: float) -> None:
        fault = self.faults.pop(0)
        event = self.runner.run(fault, self.current_k)
        self.result["fault_events"].append(event)
        if fault.kind == "kill":
            _spec, new = self.procs[fault.target]
            for s in self.series:
                if s.name.split(" ")[0] == fault.target:
                    s.judged = False
            self.series.append(MemorySeries(f"{fault.target} (restarted)", new.popen.pid, judged=False))

    def _loop(self) -> None:
        args, monitor = self.args, self.monitor
        duration = args.minutes * 60.0
        for tracker in monitor.gaps.values():
            tracker.reset()
        monitor.driver_rate_min = float("inf")
        start, self.start_ns = time.monotonic(), time.time_ns()
        self.driver_at_start = dict(monitor.driver)
        self.skipped_at_start = monitor.driver_totals.total("skipped_time_s")
        self.overruns_at_start = monitor.driver_totals.total("overruns")
        self.sim_at_start = monitor.driver_totals.total("sim_time")
        next_sample = next_k = next_report = start
        self.loads: list[float] = []
        own_cpu, machine_at_start = time.process_time(), suite_processes.machine_cpu_ticks()
        say(f"soak for {args.minutes:g} min: operator mode, K switched every {args.k_period:g} s, "
            f"RSS every {args.sample_period:g} s" + (f", {len(self.faults)} faults" if self.faults else ""))
        while (now := time.monotonic()) < start + duration:
            self._check_alive()
            if now >= next_sample:
                for s in self.series:
                    if s.judged or "restarted" in s.name:
                        s.sample(now - start)
                self.loads.append(load_average())
                next_sample += args.sample_period
            if now >= next_k:
                self._switch_k()
                next_k += args.k_period
            if self.faults and now - start >= self.faults[0].at_s:
                self._run_fault(start)
                continue
            if now >= next_report:
                rss = ", ".join(f"{s.name} {s.rss_kb[-1] / 1024:.1f}" for s in self.series if s.rss_kb)
                say(f"K = Table 1 exp {TABLE1[(self.k_index - 1) % len(TABLE1)].number}; limb_driver at "
                    f"{monitor.driver.get('sim_time', '?')} s simulated; RSS MB: {rss}")
                next_report += 60.0
            wake = min(next_sample, next_k, next_report, start + duration,
                       start + self.faults[0].at_s if self.faults else float("inf"))
            time.sleep(max(0.0, wake - time.monotonic()))
        for s in self.series:
            if s.judged or "restarted" in s.name:
                s.sample(time.monotonic() - start)
        self.window = (self.start_ns, time.time_ns())
        self.result["soak_process_cpu_percent"] = 100.0 * (time.process_time() - own_cpu) / duration
        busy, steal, total = (b - a for a, b in zip(machine_at_start, suite_processes.machine_cpu_ticks(), strict=True))
        self.result["machine_cpu"] = {"busy_percent": 100.0 * busy / total, "steal_percent": 100.0 * steal / total}

    def _finish(self) -> None:
        monitor, result = self.monitor, self.result
        time.sleep(1.5)  # diagnostics covering the window's last second reach the monitor
        say("stopping the recorder (SIGINT) so the bag is closed properly")
        _spec, recorder = self.procs["recorder"]
        self.group.stop(recorder)
        result["recorder_exit"] = recorder.popen.returncode
        result["recorder_counts"] = recorder_counts(recorder.output())
        result["bags"] = [recorder_bag(self.bag, n) for n in range(1, self.runner.recorders + 1)]
        result["series"], result["load_average"] = self.series, self.loads
        result["monitor_gaps"] = {t: vars(g).copy() for t, g in monitor.gaps.items()}
        monitor.close()  # appending to the stamp arrays must stop before numpy views them
        totals = monitor.driver_totals
        result["driver"], result["controller"] = dict(monitor.driver), dict(monitor.controller)
        result["published"] = round((totals.total("sim_time") - self.sim_at_start) * 1000.0)
        result["overruns"] = int(totals.total("overruns") - self.overruns_at_start)
        result["driver_rate_min"] = monitor.driver_rate_min
        result["driver_reports"] = list(monitor.driver_reports)
        result["skipped"] = round((totals.total("skipped_time_s") - self.skipped_at_start) * 1000.0)
        result["window"] = self.window
        result["monitor_stamps"] = {t: np.frombuffer(a, np.int64) for t, a in monitor.stamps.items() if len(a)}


# ----------------------------------------------------------------------------- the summary

# After a fault, every process's memory steps once (the restarted process's participant discovered,
# the killed one's dropped when its 20 s DDS lease expires): the slope is fitted between the faults.
MEMORY_SETTLE_S = 25.0


def memory_breaks(events, window_start_ns: int) -> list[tuple[float, float]]:
    """(from, to) seconds into the soak that the memory fit leaves out: each fault and its settling."""
    return [((e.start_ns - window_start_ns) * 1e-9, (e.end_ns - window_start_ns) * 1e-9 + MEMORY_SETTLE_S)
            for e in events]


def memory_summary(series, warmup: float, half: float, breaks=()) -> dict:
    memory = {}
    for s in series:
        if len(s.t) < 2:
            continue
        memory[s.name] = {"pid": s.pid, "judged": s.judged, "start_mb": s.rss_kb[0] / 1024,
                          "after_warmup_mb": s.rss_at(min(warmup, s.t[-1])), "end_mb": s.rss_kb[-1] / 1024,
                          "peak_mb": max(s.rss_kb) / 1024, "slope_mb_per_min": s.slope_mb_per_min(warmup, breaks=breaks),
                          "second_half_slope_mb_per_min": s.slope_mb_per_min(half, breaks=breaks),
                          "step_effect_mb_per_min": s.step_effect_mb_per_min(warmup, breaks=breaks),
                          "samples": len(s.t), "cpu_percent": s.cpu_percent()}
    return memory


def judge_faults(result: dict, streams) -> list[dict]:
    """Each fault's verdict (soak_faults.judge_fault); the actuators' position after a driver restart
    is the one implied by the first limb state the new controller answered (soak_faults.restart_reference)."""
    events, verdicts = result["fault_events"], []
    limbs = load_arm_config(suite_processes.SHARED_ARM_PARAMS).limbs
    for i, event in enumerate(events):
        next_start = events[i + 1].start_ns if i + 1 < len(events) else result["window"][1]
        reference = None
        if event.fault.kind == "kill" and "limb_driver" in event.nodes:
            answered = streams.stamps["actuator_setpoints"][streams.log["actuator_setpoints"] > event.end_ns]
            reference = restart_reference(answered, streams.stamps["limb_states"], streams.lengths, streams.forces,
                                          limbs.spring_stiffness, limbs.free_length)
        verdicts.append(judge_fault(event, streams, result["processes"], next_start, reference))
    return verdicts


def build_summary(result: dict, args) -> dict:
    """Everything the verdict and the report need, from the run's result and its bags."""
    warmup = min(60.0, 0.25 * args.minutes * 60.0)
    say(f"reading the bag{'s' if len(result['bags']) > 1 else ''}")
    data, streams = read_streams(result["bags"])
    faults = judge_faults(result, streams) if result["fault_events"] else []
    excused = excused_intervals(result["fault_events"], faults)  # the bag's criteria
    loop_stops = excused_intervals(result["fault_events"], faults, recording=False)  # the wall-clock ones
    driver_starts = [e.end_ns for e in result["fault_events"] if e.fault.kind == "kill" and "limb_driver" in e.nodes]
    recording = analyse_recording(data, result["window"], result["skipped"], result["monitor_stamps"],
                                  driver_starts, excused, loop_stops)
    last = data if len(result["bags"]) == 1 else read_streams(result["bags"][-1:])[0]
    recording["last_bag_counts"] = {t: len(last[t]) for t in ("limb_states", "actuator_setpoints")}
    keys = ("k_updates", "layout", "observer_transport", "shm_listeners", "scheduling", "machine_cpu", "soak_process_cpu_percent", "load_average",
            "recorder_exit", "recorder_counts", "driver", "controller", "published", "overruns", "driver_rate_min",
            "monitor_gaps")
    reports = judged_reports(result["driver_reports"], result["window"], loop_stops)
    worst = sorted(reports, key=lambda r: -r[1])[:5]
    return {"minutes": args.minutes, **{k: result[k] for k in keys}, "recording": recording, "faults": faults,
            "memory": memory_summary(result["series"], warmup, 0.5 * (warmup + args.minutes * 60.0),
                                     memory_breaks(result["fault_events"], result["window"][0])),
            "driver_lateness_max_us": max((v for _t, v in reports), default=float("nan")),
            "driver_lateness": {"reports": len(result["driver_reports"]), "judged": len(reports),
                                "over_2ms": sum(v > 2000 for _t, v in reports),
                                "worst": [{"t_s": (t - result["window"][0]) * 1e-9, "lateness_max_us": v} for t, v in worst],
                                "all": [[(t - result["window"][0]) * 1e-9, v] for t, v, *_ in result["driver_reports"]]},
            "bags": len(result["bags"]), "excused_s": sum(b - a for a, b in excused) * 1e-9,
            "loop_stops_s": sum(b - a for a, b in loop_stops) * 1e-9,
            "suite_cpu_percent": suite_cpu_percent(result["series"], (result["window"][1] - result["window"][0]) * 1e-9)}


def suite_cpu_percent(series, window_s: float) -> float:
    """CPU of every process of the suite over the window [% of one core], a killed one and its
    restart counted for the time each ran."""
    return 100.0 * sum(s.cpu_s[-1] - s.cpu_s[0] for s in series if len(s.cpu_s) > 1) / window_s


def write_outputs(summary: dict, series, out: Path) -> None:
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    with open(out / "rss.csv", "w") as f:
        f.write("process,pid,t_s,vm_rss_kb,rss_anon_kb\n")
        for s in series:
            for t, rss, anon in zip(s.t, s.rss_kb, s.anon_kb, strict=True):
                f.write(f"{s.name},{s.pid},{t:.2f},{rss},{anon}\n")
    print(f"\nwritten: {out / 'summary.json'}, {out / 'rss.csv'}")


def summarise(result: dict, args, out: Path) -> int:
    summary = build_summary(result, args)
    summary["failures"] = failures(summary, args.max_rss_slope)
    print_memory(summary, args.max_rss_slope, min(60.0, 0.25 * args.minutes * 60.0))
    print_gaps(summary)
    print_counts(summary)
    print_faults(summary)
    write_outputs(summary, result["series"], out)
    if summary["failures"]:
        print("\nSOAK FAILED:\n  " + "\n  ".join(summary["failures"]))
        return 1
    print("\nsoak passed: memory flat, no stamp gap over 2 ms, no lateness over 2 ms, no dropped recording"
          + (", every fault recovered bumplessly" if summary["faults"] else ""))
    return 0


def parse_args(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0, help="soak duration [10]")
    parser.add_argument("--separate", action="store_true", help="one process per node (default: composed layout)")
    parser.add_argument("--observer-transport", choices=OBSERVER_TRANSPORTS, default=None,
                        help="how stiffness_estimator, arm_markers and the recorder receive: shm (shared memory) "
                             "or udp (config/fastdds_udp_loopback.xml for them only) "
                             f"[{DEFAULT_OBSERVER_TRANSPORT}]")
    parser.add_argument("--faults", action="store_true",
                        help="kill -9 and restart the controller's, the estimators' and the recorder's processes, "
                             "flood parameter updates, inject malformed limb states, pause the driver")
    parser.add_argument("--watch-topics", action="store_true",
                        help="also subscribe to limb_states / actuator_setpoints here (costs the suite CPU)")
    parser.add_argument("--k-period", type=float, default=30.0, help="seconds between K changes [30]")
    parser.add_argument("--sample-period", type=float, default=5.0, help="seconds between RSS samples [5]")
    parser.add_argument("--max-rss-slope", type=float, default=DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN,
                        help=f"flat memory: |VmRSS slope| at most this [MB/min, {DEFAULT_MAX_RSS_SLOPE_MB_PER_MIN}]")
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "soak"),
                        help="folder for the bag(s), logs, rss.csv, summary.json [benchmarks/results/soak]")
    return parser.parse_args(argv)


def layout_names(compose: bool) -> list[tuple[str, tuple[str, ...]]]:
    """(process name, its nodes) of the suite in a layout, the recorder last (as start_suite starts it)."""
    specs = layout_processes(simulated_arm_nodes(), compose)
    return [(s.name or s.executable, s.nodes) for s in specs] + [("recorder", ())]


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.faults:
        try:
            fault_schedule(args.minutes * 60.0, layout_names(not args.separate))
        except ValueError as exc:
            print(f"soak: --faults: {exc}", file=sys.stderr)
            return 2
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "soak_bag"
    for old in out.glob("soak_bag*"):
        subprocess.run(["rm", "-rf", str(old)], check=True)
    return suite_processes.run_script("soak", lambda: summarise(SoakRun(args, out, bag).run(), args, out))


if __name__ == "__main__":
    sys.exit(main())
