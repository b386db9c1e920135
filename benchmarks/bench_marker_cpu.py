"""CPU of the arm_markers publisher at 1 kHz limb_states: a node of its own, or hosted by wrench_estimator.

    python benchmarks/bench_marker_cpu.py [--seconds S]
(inside tools/isolated.sh with the workspace environment; `make bench` runs it with the others).

limb_driver publishes limb_states at 1 kHz throughout. Then, each for --seconds, measured from
/proc/<pid>/stat (utime + stime of every thread):
1. arm_markers as its own process;
2. wrench_estimator hosting ArmMarkerPublisher (one process; its parameters as `markers.*`);
3. the wrench_estimator and arm_markers nodes on one EventsExecutor in one process (as a container runs them).
A plain wrench_estimator runs in every window (its baseline under the same load): the marker cost inside one
process is (2) or (3) minus the baseline of that window. arm_markers messages are counted by a
raw subscription in this process, for the achieved rate. The machine's busy and stolen shares are printed
beside the figures (other load on the machine skews them; compare within one run).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG = {
    "arm": ROOT / "compliant_arm_control" / "config" / "arm.yaml",
    "wrench_estimator": ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml",
    "arm_markers": ROOT / "compliant_arm_control" / "config" / "arm_markers.yaml",
    "limb_driver": ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
}


def process_cpu_seconds(pid: int) -> float:
    """utime + stime of process `pid` so far [s] (/proc/<pid>/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run_hosted() -> int:
    """wrench_estimator with the marker publisher added to it, as h2's node would host it."""
    from compliant_arm_control.arm_config import PARAMETER_NAMES, ArmConfig
    from compliant_arm_control.arm_markers_node import host_markers
    from compliant_arm_control.ros.spin import spin_node
    from compliant_arm_control.wrench_estimator_node import WrenchEstimatorNode

    class HostingWrenchEstimator(WrenchEstimatorNode):
        def __init__(self, **kwargs) -> None:
            super().__init__(**kwargs)
            # the wrench estimator declared the arm.* parameters; its own code would keep the config it built
            config = ArmConfig.from_parameters({f"arm.{n}": self.get_parameter(f"arm.{n}").value
                                                for n in PARAMETER_NAMES})
            self._markers = host_markers(self, config)

        def destroy_node(self) -> None:
            self._markers.destroy()
            super().destroy_node()

    return spin_node(HostingWrenchEstimator, sys.argv[:1] + sys.argv[sys.argv.index("--ros-args"):])


def run_composed() -> int:
    """wrench_estimator and arm_markers as two nodes on one EventsExecutor in one process (as a container runs them)."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from compliant_arm_control.arm_markers_node import ArmMarkersNode
    from compliant_arm_control.wrench_estimator_node import WrenchEstimatorNode

    rclpy.init(args=sys.argv[:1] + sys.argv[sys.argv.index("--ros-args"):])
    nodes = [WrenchEstimatorNode(), ArmMarkersNode()]
    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


class MarkerCounter:
    """Counts arm_markers messages (raw: no decode) on the benchmark's domain, in a background thread."""

    def __init__(self, domain: int) -> None:
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from visualization_msgs.msg import MarkerArray

        self.count = 0
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=domain)
        self._node = rclpy.create_node("bench_marker_counter", context=self._context)
        self._node.create_subscription(MarkerArray, "arm_markers", self._on_message, 100, raw=True)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_message(self, _data) -> None:
        self.count += 1

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except Exception:  # shutdown ends the spin
            pass

    def close(self) -> None:
        import rclpy

        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)
        self._thread.join(timeout=2.0)


def measure(pids: dict[str, int], seconds: float, counter: MarkerCounter, sp) -> dict:
    """CPU % of one core of each process, the marker rate and the machine's busy / steal shares over `seconds`."""
    cpu0 = {name: process_cpu_seconds(pid) for name, pid in pids.items()}
    busy0, steal0, total0 = sp.machine_cpu_ticks()
    count0, wall0 = counter.count, time.monotonic()
    time.sleep(seconds)
    wall = time.monotonic() - wall0
    busy1, steal1, total1 = sp.machine_cpu_ticks()
    out = {name: 100.0 * (process_cpu_seconds(pid) - cpu0[name]) / wall for name, pid in pids.items()}
    out["markers_hz"] = (counter.count - count0) / wall
    ticks = max(total1 - total0, 1)
    out["machine_busy_percent"] = 100.0 * (busy1 - busy0) / ticks
    out["machine_steal_percent"] = 100.0 * (steal1 - steal0) / ticks
    return out


def _start(group, executable: str, files: list[Path], name: str | None = None):
    return group.start(executable, name=name, param_files=files, scheduling=None)


def _one_process(sp, domain: int, log: Path, role: str) -> subprocess.Popen:
    """This script as the hosted or composed process, with the suite's parameter files."""
    overrides = log / "hosted_markers.yaml"
    overrides.write_text("/**/wrench_estimator:\n  ros__parameters:\n    markers.publish_rate: 30.0\n")
    files = [CONFIG["arm"], CONFIG["wrench_estimator"]] + ([overrides] if role == "hosted" else [CONFIG["arm_markers"]])
    command = [sys.executable, __file__, "--role", role, "--ros-args"]
    for f in files:
        command += ["--params-file", str(f)]
    return subprocess.Popen(command, env=sp.ros_environment(domain), stdout=open(log / f"{role}.log", "wb"),
                            stderr=subprocess.STDOUT, start_new_session=True)


def _settle(counter: MarkerCounter, timeout: float = 30.0) -> None:
    start = time.monotonic()
    while counter.count < 10 and time.monotonic() - start < timeout:
        time.sleep(0.1)
    time.sleep(2.0)


def run(seconds: float) -> dict:
    import suite_processes as sp  # tools/ is on PYTHONPATH (tools/env.sh)

    domain = 150 + os.getpid() % 50
    log = Path(tempfile.mkdtemp(prefix="bench_marker_cpu_"))
    group = sp.ProcessGroup(domain, log)
    counter = MarkerCounter(domain)
    results = {}
    try:
        driver = _start(group, "limb_driver", [CONFIG["limb_driver"]])
        estimator = _start(group, "wrench_estimator", [CONFIG["wrench_estimator"]])
        markers = _start(group, "arm_markers", [CONFIG["arm_markers"]])
        _settle(counter)
        results["separate"] = measure({"wrench_estimator": estimator.popen.pid, "arm_markers": markers.popen.pid,
                                       "limb_driver": driver.popen.pid}, seconds, counter, sp)
        group.stop(markers)
        for role, label in (("hosted", "wrench_estimator+markers"), ("composed", "two nodes, one process")):
            proc = _one_process(sp, domain, log, role)
            try:
                counter.count = 0
                _settle(counter)
                results[role] = measure({label: proc.pid, "wrench_estimator": estimator.popen.pid,
                                         "limb_driver": driver.popen.pid}, seconds, counter, sp)
            finally:
                proc.send_signal(2)
                proc.wait(10)
    finally:
        group.stop_all()
        counter.close()
    return results


def print_table(results: dict, seconds: float) -> None:
    sep, host, comp = results["separate"], results["hosted"], results["composed"]
    print(f"arm_markers CPU at 1 kHz limb_states, {seconds:.0f} s windows (% of one core, /proc/<pid>/stat); "
          "a plain wrench_estimator runs in every window as its baseline")
    print(f"  {'window: configuration':50s} {'CPU %':>7s} {'markers Hz':>11s} {'machine busy / steal %':>23s}")
    rows = (("1: wrench_estimator alone (baseline)", sep["wrench_estimator"], sep),
            ("1: arm_markers, a node of its own", sep["arm_markers"], sep),
            ("2: wrench_estimator alone (baseline)", host["wrench_estimator"], host),
            ("2: wrench_estimator hosting ArmMarkerPublisher", host["wrench_estimator+markers"], host),
            ("2:   of which the markers (hosted - baseline)",
             host["wrench_estimator+markers"] - host["wrench_estimator"], host),
            ("3: wrench_estimator alone (baseline)", comp["wrench_estimator"], comp),
            ("3: both nodes in one process, one executor", comp["two nodes, one process"], comp),
            ("3:   of which the markers (composed - baseline)",
             comp["two nodes, one process"] - comp["wrench_estimator"], comp))
    for label, cpu, window in rows:
        print(f"  {label:50s} {cpu:7.1f} {window['markers_hz']:11.1f} "
              f"{window['machine_busy_percent']:12.0f} / {window['machine_steal_percent']:.1f}")
    print(f"  limb_driver (the 1 kHz input): {sep['limb_driver']:.1f}, {host['limb_driver']:.1f}, "
          f"{comp['limb_driver']:.1f} % in the three windows")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--role", choices=["hosted", "composed"], help=argparse.SUPPRESS)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON too")
    args, _ = parser.parse_known_args(argv)
    if args.role is not None:
        return run_hosted() if args.role == "hosted" else run_composed()
    results = run(args.seconds)
    print_table(results, args.seconds)
    if args.json:
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
