"""What bench_subscription_cpu and bench_publication_cpu share: one partner process runs throughout,
each measured role runs in turn in its own process and reports its CPU time as a JSON line."""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time


def reliable_qos(depth: int = 10):
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def spin_for(node, seconds: float | None) -> None:
    """Spin `node` on an EventsExecutor for `seconds` (None: until shutdown or Ctrl-C)."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    executor.add_node(node)
    end = None if seconds is None else time.monotonic() + seconds
    try:
        while rclpy.ok() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        pass


def report_cpu(node, kind: str, seconds: float, count: list[int]) -> None:
    """Spin for `seconds` and print this process's CPU and the rate of `count[0]` as a JSON line."""
    count[0] = 0
    cpu, wall = time.process_time(), time.monotonic()
    spin_for(node, seconds)
    cpu, wall = time.process_time() - cpu, time.monotonic() - wall
    print(json.dumps({"kind": kind, "cpu_percent": 100.0 * cpu / wall, "rate_hz": count[0] / wall,
                      "cpu_us_per_message": 1e6 * cpu / max(count[0], 1)}), flush=True)


def run_in_turn(script: str, partner: str, roles, seconds: float) -> list[dict] | None:
    """`script --role partner` in the background, each of `roles` in turn; their reports (None if one failed)."""
    me = [sys.executable, script]
    background = subprocess.Popen([*me, "--role", partner])
    results = []
    try:
        for kind in roles:
            out = subprocess.run([*me, "--role", kind, "--seconds", str(seconds)], capture_output=True,
                                 text=True, timeout=seconds + 60)
            lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
            if out.returncode or not lines:
                print(f"{kind} failed:\n{out.stdout}\n{out.stderr}", file=sys.stderr)
                return None
            results.append(json.loads(lines[-1]))
    finally:
        background.send_signal(2)
        background.wait(10)
    return results


def print_cpu_table(title: str, column: str, results: list[dict]) -> None:
    """The reports, each as a ratio to the first (the baseline)."""
    base = results[0]["cpu_percent"]
    print(title)
    print(f"  {column:14s} {'CPU % of a core':>16s} {'µs CPU / msg':>13s} {'rate Hz':>9s} "
          f"{'vs ' + results[0]['kind']:>12s}")
    for r in results:
        print(f"  {r['kind']:14s} {r['cpu_percent']:16.1f} {r['cpu_us_per_message']:13.0f} {r['rate_hz']:9.1f} "
              f"{r['cpu_percent'] / base:11.2f}×")


def benchmark_main(script: str, doc: str, partner: tuple, roles: dict, title: str, column: str):
    """A benchmark's main(argv): the measured run, or (with --role) the partner or one measured role.

    partner: (name, run()) for the background process; roles: name -> run(seconds), the first the
    baseline; title: the table's title, formatted with `seconds`."""
    def main(argv: list[str] | None = None) -> int:
        parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
        parser.add_argument("--seconds", type=float, default=10.0, help=f"measuring time per {column} [10]")
        parser.add_argument("--role", choices=(partner[0], *roles), help=argparse.SUPPRESS)
        args = parser.parse_args(argv)
        if args.role == partner[0]:
            partner[1]()
            return 0
        if args.role:
            roles[args.role](args.seconds)
            return 0
        results = run_in_turn(os.path.abspath(script), partner[0], roles, args.seconds)
        if results is None:
            return 1
        print_cpu_table(title.format(seconds=args.seconds), column, results)
        return 0

    return main
