"""CPU of the whole suite in each layout against the bare topology's floor, and of the loop alone, in one run.

    python benchmarks/bench_suite_cpu.py [--seconds 20] [--layouts LAYOUT ...] [--repeat 1]
(inside tools/isolated.sh with the workspace environment; `make bench` runs it with its defaults).

Layouts (normal scheduling, parameter files of the suite; the default is the first four):
- suite_separate: limb_driver, stiffness_controller, wrench_estimator, stiffness_estimator and the
  recorder (default topics, into a temporary bag), a process each;
- suite_composed: the same in the chosen layout (suite_layout.processes: limb_driver,
  stiffness_controller and wrench_estimator in one arm_container; the estimator and the recorder alone);
- floor_separate / floor_composed: the same topology of bare rclpy nodes (benchmarks/bare_topology.py:
  timer + raw publish of pre-serialized messages + polled subscriptions, no maths) in the same processes,
  its observer processes (estimator, recorder) on the same transport as the suite's (--observer-transport:
  the loop's process writes to them over UDP loopback or through their shared-memory ports, and that
  send is a third of the loop thread's time in both);
- separate / composed: limb_driver and stiffness_controller only, as two processes or in one container;
- separate_wrench / composed_wrench: the same with wrench_estimator as a third node;
- composed_all: stiffness_estimator in the same container too (its fits hold the interpreter lock).
After a warm-up each layout is measured over --seconds: CPU per process from /proc/<pid>/stat (user +
system, all threads) as % of one core, the controller's cycles/s from controller_status, the
driver's publication lateness p99/max (its /diagnostics timing monitor, last 2 s of the window), and
the machine's busy and steal share over the same window (the machine's speed varies from day to day:
compare layouts within one run only). Prints each suite layout's ratio to its floor.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
WARM_UP_S = 5.0
SUITE = ("limb_driver", "stiffness_controller", "wrench_estimator", "stiffness_estimator")
LAYOUTS = {
    "suite_separate": (False, SUITE),
    "suite_composed": (True, SUITE),
    "floor_separate": (False, ()),
    "floor_composed": (True, ()),
    "separate": (False, ("limb_driver", "stiffness_controller")),
    "composed": (True, ("limb_driver", "stiffness_controller")),
    "separate_wrench": (False, ("limb_driver", "stiffness_controller", "wrench_estimator")),
    "composed_wrench": (True, ("limb_driver", "stiffness_controller", "wrench_estimator")),
    # the observer in the loop's process too: what its fits (numpy, holding the GIL) do to the loop
    "composed_all": (True, ("limb_driver", "stiffness_controller", "wrench_estimator", "stiffness_estimator")),
}
DEFAULT_LAYOUTS = ["suite_separate", "suite_composed", "floor_separate", "floor_composed"]
# the bare roles standing in for the suite's nodes, grouped as the suite's processes are
FLOOR_PROCESSES = {False: [["driver"], ["controller"], ["wrench"], ["estimator"], ["recorder"]],
                   True: [["driver", "controller", "wrench"], ["estimator"], ["recorder"]]}
# the suite's observer each bare observer role stands in for: it receives as that one does
FLOOR_OBSERVERS = {"estimator": "stiffness_estimator", "recorder": "recorder"}
OWN_FILES = {
    "limb_driver": ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
    "stiffness_controller": ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml",
    "wrench_estimator": ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml",
    "stiffness_estimator": ROOT / "compliant_arm_control" / "config" / "stiffness_estimator.yaml",
}
TICKS = os.sysconf("SC_CLK_TCK")


def process_cpu_ticks(pid: int) -> int:
    """utime + stime of every thread of `pid` so far [clock ticks]."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return int(fields[11]) + int(fields[12])  # fields 14 and 15 of proc(5), counted after the name


class CycleCounter:
    """The controller's `cycles` from controller_status, read by a small node of this process."""

    def __init__(self, domain: int):
        import threading

        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        from compliant_arm_msgs.msg import ControllerStatus

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node("bench_suite_cpu", context=self.context)
        self.latest = None
        self.lateness_us = None  # (p99, max) of limb_driver's last report
        self.node.create_subscription(ControllerStatus, "controller_status",
                                      lambda m: setattr(self, "latest", (time.monotonic(), m.cycles)), 10)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name.endswith(": simulation"):
                values = {kv.key: kv.value for kv in status.values}
                self.lateness_us = (float(values["lateness_p99_us"]), float(values["lateness_max_us"]))

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # shutdown ends the spin
            pass

    def close(self):
        import rclpy

        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_layout(layout: str, group, sp, bag_dir: Path) -> list:
    """The processes of `layout`, at normal scheduling."""
    compose, nodes = LAYOUTS[layout]
    plain = sp.Scheduling()
    if layout.startswith("floor_"):
        return [group.start_command("+".join(roles), [sys.executable, str(ROOT / "benchmarks" / "bare_topology.py"),
                                                      *roles], plain, floor_environment(roles, sp, group))
                for roles in FLOOR_PROCESSES[compose]]
    if layout.startswith("suite_"):
        from compliant_arm_control.suite_layout import processes, simulated_arm_nodes

        specs = [s for s in simulated_arm_nodes() if s.name in nodes]
        procs = [group.start_process(p, scheduling=plain) for p in processes(specs, compose)]
        return procs + [group.start("recorder", "-o", str(bag_dir / layout), ros_args=False, scheduling=plain)]
    if compose:
        return [group.start_container(list(nodes), param_files=[OWN_FILES[n] for n in nodes], scheduling=plain)]
    return [group.start(n, param_files=[OWN_FILES[n]], scheduling=plain) for n in nodes]


def floor_environment(roles: list[str], sp, group) -> tuple[tuple[str, str], ...]:
    """The observer environment of the suite's process that a bare process of `roles` stands in for."""
    observers = [FLOOR_OBSERVERS[r] for r in roles if r in FLOOR_OBSERVERS]
    return sp.observer_environment(observers[0], group.observer_transport) if observers else ()


def measure(layout: str, seconds: float, domain: int, sp, bag_dir: Path, transport: str) -> dict:
    group = sp.ProcessGroup(domain, observer_transport=transport)
    counter = CycleCounter(domain)
    try:
        procs = start_layout(layout, group, sp, bag_dir)
        if not sp.wait_until(lambda: counter.latest is not None and counter.latest[1] > 1000, 60.0):
            raise RuntimeError(f"{layout}: the controller did not start cycling\n{group.report()}")
        time.sleep(WARM_UP_S)
        start_cpu = {p.name: process_cpu_ticks(p.popen.pid) for p in procs}
        start_machine, start_cycles, start = sp.machine_cpu_ticks(), counter.latest, time.monotonic()
        time.sleep(seconds)
        end_cpu = {p.name: process_cpu_ticks(p.popen.pid) for p in procs}
        end_machine, end_cycles, wall = sp.machine_cpu_ticks(), counter.latest, time.monotonic() - start
        lateness = counter.lateness_us
        if not all(p.alive() for p in procs):
            raise RuntimeError(f"{layout}: a process died\n{group.report()}")
    finally:
        counter.close()
        group.stop_all()
    per_process = {n: 100.0 * (end_cpu[n] - start_cpu[n]) / TICKS / wall for n in end_cpu}
    busy, steal, total = (e - s for e, s in zip(end_machine, start_machine, strict=True))
    return {
        "layout": layout, "per_process": per_process, "total": sum(per_process.values()),
        "cycles_per_s": (end_cycles[1] - start_cycles[1]) / (end_cycles[0] - start_cycles[0]),
        "machine_busy": 100.0 * busy / total, "machine_steal": 100.0 * steal / total,
        "lateness_p99_us": lateness[0] if lateness else float("nan"),
        "lateness_max_us": lateness[1] if lateness else float("nan"),
    }


def cpu_us_per_cycle(result: dict) -> float:
    """CPU of the layout per controller cycle: comparable when a starved machine runs fewer cycles."""
    return 1e4 * result["total"] / max(result["cycles_per_s"], 1e-9)


def report(result: dict) -> str:
    parts = ", ".join(f"{n} {v:.1f}" for n, v in result["per_process"].items())
    return (f"{result['layout']:<16} total {result['total']:5.1f} % of a core ({parts}); controller "
            f"{result['cycles_per_s']:.0f} cycles/s, {cpu_us_per_cycle(result):.0f} µs CPU per cycle; limb_states "
            f"lateness p99 {result['lateness_p99_us']:.0f} µs, max {result['lateness_max_us']:.0f} µs; machine busy {result['machine_busy']:.0f} %, "
            f"steal {result['machine_steal']:.1f} %")


def ratios(results: list[dict], layouts: list[str]) -> list[str]:
    """Each layout's mean CPU against the first layout's, and each suite layout's against its floor."""
    def mean(layout: str, figure) -> float:
        values = [figure(r) for r in results if r["layout"] == layout]
        return sum(values) / len(values)
    lines = []
    first = layouts[0]
    for layout in layouts[1:]:
        lines.append(f"{layout} / {first}: CPU {mean(layout, lambda r: r['total']) / mean(first, lambda r: r['total']):.2f}, "
                     f"CPU per cycle {mean(layout, cpu_us_per_cycle) / mean(first, cpu_us_per_cycle):.2f}")
    for layout in layouts:
        floor = layout.replace("suite_", "floor_")
        if layout.startswith("suite_") and floor in layouts:
            lines.append(f"{layout} / {floor}: CPU {mean(layout, lambda r: r['total']) / mean(floor, lambda r: r['total']):.2f} "
                         f"({mean(layout, lambda r: r['total']):.1f} % vs {mean(floor, lambda r: r['total']):.1f} % of one core)")
    return lines


def main(argv: list[str] | None = None) -> int:
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="measurement window per layout [20]")
    parser.add_argument("--layouts", nargs="+", choices=list(LAYOUTS), default=DEFAULT_LAYOUTS)
    parser.add_argument("--repeat", type=int, default=1, help="measure the layouts this many times, in turn")
    parser.add_argument("--observer-transport", choices=["udp", "shm"], default="udp",
                        help="how the observer processes receive, suite and floor alike [udp, the suite's default]")
    args = parser.parse_args([] if argv is None else argv)
    import suite_processes as sp  # tools/, on PYTHONPATH through tools/env.sh

    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_suite_cpu_") as bags:
        for _ in range(args.repeat):
            for layout in args.layouts:
                results.append(measure(layout, args.seconds, domain, sp, Path(bags) / str(len(results)),
                                       args.observer_transport))
                print(report(results[-1]), flush=True)
    print(f"observers (stiffness_estimator, recorder and their bare roles) receive over {args.observer_transport}")
    for line in ratios(results, args.layouts):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
