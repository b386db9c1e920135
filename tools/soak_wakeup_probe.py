"""The machine's own wake-up latency, the floor under the soak's wall-clock criteria (cyclictest-like).

    python tools/soak_wakeup_probe.py --seconds 60 [--priority 30]

One thread at SCHED_FIFO `--priority` sleeps to absolute 1 ms deadlines (CLOCK_MONOTONIC) and notes how
late it wakes; with nothing else of the suite running, what it measures is the kernel's and the
hypervisor's doing (a vCPU the host does not run shows as steal in /proc/stat). A loop whose 2 ms
criterion this floor already exceeds cannot pass it on that machine, whatever its code does.
Prints one line of figures and the wake-ups over 1 ms; exit 2 with one line if the priority is refused.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

PERIOD_NS = 1_000_000


def steal_ticks() -> list[int]:
    """Per-CPU steal time so far [USER_HZ ticks] (/proc/stat, column 8)."""
    with open("/proc/stat") as f:
        return [int(line.split()[8]) for line in f if line.startswith("cpu") and line[3] != " "]


def probe(seconds: float) -> tuple[list[int], list[tuple[float, float]]]:
    """Lateness [ns] of every wake-up, and (time into the probe [s], lateness [ms]) of those over 1 ms."""
    start = time.monotonic_ns()
    end, due, late, over = start + int(seconds * 1e9), start + PERIOD_NS, [], []
    while due < end:
        wait = due - time.monotonic_ns()
        if wait > 0:
            time.sleep(wait * 1e-9)
        now = time.monotonic_ns()
        late.append(now - due)
        if now - due > PERIOD_NS:
            over.append(((due - start) * 1e-9, (now - due) * 1e-6))
        due += PERIOD_NS
        while due < now:  # a wake-up later than a period: the next deadline still ahead
            due += PERIOD_NS
    return late, over


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="how long [60]")
    parser.add_argument("--priority", type=int, default=30, help="SCHED_FIFO priority [30, above the suite's 20]")
    args = parser.parse_args(argv)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.priority))
    except (OSError, ValueError) as exc:
        print(f"soak_wakeup_probe: SCHED_FIFO {args.priority} refused: {exc}", file=sys.stderr)
        return 2
    before = steal_ticks()
    late, over = probe(args.seconds)
    stolen = [b - a for a, b in zip(before, steal_ticks(), strict=True)]
    late.sort()
    n = len(late)
    print(f"{n} wake-ups at SCHED_FIFO {args.priority} over {args.seconds:g} s: lateness p50 {late[n // 2] / 1e3:.0f} us, "
          f"p99 {late[int(0.99 * n)] / 1e3:.0f} us, p99.9 {late[int(0.999 * n)] / 1e3:.0f} us, max {late[-1] / 1e3:.0f} us; "
          f"{sum(v > 1e6 for v in late)} over 1 ms, {sum(v > 2e6 for v in late)} over 2 ms; "
          f"stolen by the hypervisor per CPU: {[t * 1000 // os.sysconf('SC_CLK_TCK') for t in stolen]} ms")
    print("over 1 ms (s into the probe, ms late): " + ", ".join(f"{t:.3f} {v:.2f}" for t, v in over[:40]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
