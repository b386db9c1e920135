"""Parameter updates per second the 1 kHz loop takes without a missed cycle.

    python benchmarks/bench_parameter_updates.py [--rates 0,50,100,200] [--seconds 3]
(inside tools/isolated.sh with the workspace environment; `make bench` does both).

limb_driver and stiffness_controller run as on a robot set up for them (real-time, a core each, where
the machine permits: the scheduling they got is printed). This process sends valid cartesian_stiffness
updates (Sugar & Kumar 2002, Table 1 experiments 2 and 3 alternately) at each rate for --seconds and
reads limb_driver's own counters on /diagnostics before and after: limb states published (simulation
steps) and setpoints received, so a state left unanswered is a missed cycle whatever this process does.
Rate 0, measured first in the same run, is the baseline: what the loop misses with no updates at all.
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Answers in flight when limb_driver takes either report: not misses.
IN_FLIGHT = 5


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class DriverCounters:
    """limb_driver's /diagnostics values, by stamp."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray

        self.lock = threading.Lock()
        self.reports: list[tuple[int, dict]] = []
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)

    def _on_diagnostics(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self.lock:
            self.reports.extend((stamp, {kv.key: kv.value for kv in s.values})
                                for s in msg.status if s.name.startswith("limb_driver"))

    def after(self, wall_ns: int, timeout: float = 10.0) -> dict:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                found = next((v for stamp, v in self.reports if stamp > wall_ns), None)
            if found is not None:
                return found
            time.sleep(0.02)
        raise RuntimeError("no /diagnostics from limb_driver")


def _flood(params, rate: float, seconds: float, values) -> list:
    from rclpy.parameter import Parameter

    futures, start, count = [], time.monotonic(), int(rate * seconds)
    if count == 0:
        time.sleep(seconds)
    for i in range(count):
        while time.monotonic() < start + i / rate:
            time.sleep(0.0005)
        futures.append(params.set_parameters([Parameter("cartesian_stiffness", value=values[i % 2])]))
    return futures


def measure(rates: list[float], seconds: float) -> list[dict]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter_client import AsyncParameterClient

    import suite_processes  # tools/, on PYTHONPATH by tools/env.sh
    from compliant_arm_analysis.paper_table1 import TABLE1
    from compliant_arm_control.suite_layout import simulated_arm_nodes

    values = [[float(v) for v in TABLE1[i].desired.ravel()] for i in (1, 2)]
    domain = int(os.environ.get("ROS_DOMAIN_ID", "78"))
    group = suite_processes.ProcessGroup(domain)
    specs = {s.executable: s for s in simulated_arm_nodes()}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node("parameter_update_bench", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        procs = {}
        for name in ("limb_driver", "stiffness_controller"):
            files = [ROOT / pkg / "config" / f for pkg, f in specs[name].config_files[1:]]
            procs[name] = group.start(name, param_files=files,
                                      scheduling=suite_processes.measured_loop_scheduling(name))
        counters = DriverCounters(node)
        params = AsyncParameterClient(node, "stiffness_controller")
        spinner.start()
        if not params.wait_for_services(timeout_sec=30.0):
            raise RuntimeError(f"stiffness_controller did not come up\n{group.report()}")
        time.sleep(2.0)  # past the start-up blend
        print("scheduling: " + "; ".join(f"{n} {suite_processes.scheduling_of(p.popen.pid)}" for n, p in procs.items()))
        rows = []
        for rate in rates:
            before = counters.after(time.time_ns())
            cpu0, ticks0 = _cpu_seconds(procs["stiffness_controller"].popen.pid), suite_processes.machine_cpu_ticks()
            t0 = time.monotonic()
            futures = _flood(params, rate, seconds, values)
            wall = time.monotonic() - t0
            after = counters.after(time.time_ns())
            cpu = _cpu_seconds(procs["stiffness_controller"].popen.pid) - cpu0
            busy, steal, total = (b - a for a, b in zip(ticks0, suite_processes.machine_cpu_ticks(), strict=True))
            deadline = time.monotonic() + 30.0
            while not all(f.done() for f in futures) and time.monotonic() < deadline:
                time.sleep(0.01)
            steps = round((float(after["sim_time"]) - float(before["sim_time"])) * 1000.0)
            answered = int(after["setpoints_received"]) - int(before["setpoints_received"])
            rows.append({
                "rate": rate, "steps": steps, "missed": steps - answered,
                "updates": len(futures), "accepted": sum(f.done() and f.result().results[0].successful for f in futures),
                "controller_cpu": cpu / wall, "busy": busy / max(total, 1), "steal": steal / max(total, 1),
            })
        return rows
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        group.stop_all()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="0,50,100,200,400", help="updates per second, comma-separated; 0 = baseline")
    parser.add_argument("--seconds", type=float, default=3.0, help="seconds per rate")
    args = parser.parse_args([] if argv is None else argv)
    rates = [float(r) for r in args.rates.split(",")]
    if rates[0] != 0.0:
        rates.insert(0, 0.0)
    rows = measure(rates, args.seconds)
    print(f"{args.seconds:.0f} s per rate; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("updates/s  limb states  unanswered  updates accepted  controller CPU  machine busy  stolen")
    for r in rows:
        print(f"{r['rate']:9.0f}  {r['steps']:11d}  {r['missed']:10d}  {r['accepted']:7d}/{r['updates']:<8d} "
              f"{100 * r['controller_cpu']:13.0f} %  {100 * r['busy']:11.0f} %  {100 * r['steal']:5.0f} %")
    baseline = rows[0]["missed"]
    clean = [r["rate"] for r in rows[1:] if r["missed"] <= baseline + IN_FLIGHT and r["accepted"] == r["updates"]]
    print(f"baseline (no updates) unanswered: {baseline}; highest rate with no more: "
          f"{max(clean):.0f} updates/s" if clean else f"baseline unanswered {baseline}; every rate missed more")
    return 0 if all(r["accepted"] == r["updates"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
