"""`make demo`: the paper's Table 1 experiments, end to end, on the simulated arm.

Starts limb_driver, wrench_estimator, stiffness_controller, stiffness_estimator, arm_markers and the
recorder in the suite's chosen layout (the 1 kHz loop composed in one arm_container, the observers in
processes of their own; --separate: one process per node); for each experiment sets K at runtime through the parameter service while the
simulated operator moves the arm in x, y and theta; shows a refused update; then runs `identify` on
the recorded bag and prints desired / identified / 2002 hardware. Exits 1 if any identified K misses
its desired one by more than 3 % (entry-wise, relative to sqrt(K_ii K_jj)). Experiment 4
(demo_damping): experiment 1's K with the Cartesian damping D off and on, identified K and D, and a
wrench-step response of each (damping_step_response.png in the report folder).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import demo_damping
import numpy as np

import suite_processes
from compliant_arm_analysis.paper_table1 import TABLE1, to_paper_units
from compliant_arm_control.suite_layout import simulated_arm_nodes
from suite_client import SuiteClient

ROOT = Path(__file__).resolve().parent.parent

TOLERANCE = 0.03
_T0 = time.monotonic()


def say(text: str) -> None:
    print(f"[{time.monotonic() - _T0:6.1f} s] {text}", flush=True)


def format_matrix(k_si: np.ndarray) -> list[str]:
    """Rows of K in SI and in the paper's units, side by side."""
    paper = to_paper_units(k_si)
    return [
        "  ".join(f"{v:10.2f}" for v in k_si[i]) + "   |  " + "  ".join(f"{v:9.3f}" for v in paper[i])
        for i in range(3)
    ]


def scaled_error(identified: np.ndarray, desired: np.ndarray) -> float:
    """Largest entry error relative to sqrt(K_ii K_jj) of the desired K (unit-free)."""
    d = np.sqrt(np.abs(np.diag(desired)))
    return float(np.max(np.abs(identified - desired) / np.outer(d, d)))


def print_results(segments: list[dict]) -> float:
    worst = 0.0
    print("\nIdentified stiffness per Table 1 experiment (SI: N/m, N/rad, N·m/rad  |  paper: N/cm, N, N·cm/rad)")
    for experiment in TABLE1:
        # The longest stretch with this desired K and no added damping (experiment 4 adds D at exp 1's K;
        # a stale-input hold splits an experiment in two).
        matching = [s for s in segments if s.get("desired") is not None
                    and scaled_error(np.array(s["desired"]), experiment.desired) < 1e-6
                    and not np.any(s.get("desired_damping") or 0.0)]
        seg = max(matching, key=lambda s: s["samples"], default=None)
        print(f"\nExperiment {experiment.number}")
        if seg is None:
            print("  no segment of the bag carries this desired K")
            worst = float("inf")
            continue
        identified = np.array(seg["stiffness"])
        for title, k in (("desired", experiment.desired), ("identified", identified),
                         ("2002 hardware", experiment.hardware)):
            print(f"  {title}:")
            for row in format_matrix(k):
                print(f"    {row}")
        err = scaled_error(identified, experiment.desired)
        worst = max(worst, err)
        print(f"  {seg['samples']} samples, t = {seg['t_start']:.1f}..{seg['t_end']:.1f} s; "
              f"worst entry error {100 * err:.2f} % of sqrt(K_ii K_jj)")
    return worst


def run_demo(args) -> int:
    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "table1_experiments"
    if bag.exists():
        subprocess.run(["rm", "-rf", str(bag)], check=True)
    group = suite_processes.ProcessGroup(domain, out / "logs")
    demo = None
    try:
        say(f"starting the suite (ROS_DOMAIN_ID={domain}, loopback only; logs in {out / 'logs'})")
        group.start_layout(simulated_arm_nodes(), compose=not args.separate)
        recorder = group.start("recorder", "-o", str(bag), ros_args=False)
        demo = SuiteClient(domain, "compliant_arm_demo")
        if not demo.wait_for(lambda: demo.limb_states > 100, 30.0):
            raise RuntimeError("no limb_states from limb_driver within 30 s:\n" + group.report())
        demo.stop_counting_limb_states()
        say("limb_driver publishes limb_states; controller, estimators and recorder are up")
        say("scheduling: " + "; ".join(f"{p.name} {suite_processes.scheduling_of(p.popen.pid)}"
                                       for p in group.processes))
        too_stiff_accepted = drive_experiments(demo, args.seconds)
        demo_damping.run_experiment(demo, args.seconds, say)
        demo.set_parameter("limb_driver", "environment.mode", "free")
        say("stopping the recorder (SIGINT) so the bag is closed properly")
        group.stop(recorder)
    finally:
        if demo is not None:
            demo.close()
        group.stop_all()
    return identify_and_report(bag, out / "report", too_stiff_accepted)


def drive_experiments(demo: SuiteClient, seconds: float) -> bool:
    """The operator moves the arm under each Table 1 K (set at run time) for `seconds`, then a K beyond
    the springs is asked for; returns whether that was (unexpectedly) accepted."""
    ok, reason = demo.set_parameter("limb_driver", "environment.mode", "operator")
    if not ok:
        raise RuntimeError(f"limb_driver refused operator mode: {reason}")
    for experiment in TABLE1:
        k = experiment.desired
        ok, reason = demo.set_parameter("stiffness_controller", "cartesian_stiffness",
                                        [float(v) for v in k.ravel()])
        if not ok:
            raise RuntimeError(f"experiment {experiment.number}: K refused: {reason}")
        say(f"experiment {experiment.number}: K set at runtime "
            f"(Kxx {k[0, 0]:.0f} N/m, Kyy {k[1, 1]:.0f} N/m, Kθθ {k[2, 2]:.1f} N·m/rad); "
            f"operator moves the arm for {seconds:.0f} s")
        demo.spin_for(seconds)
        est = demo.estimate
        if est is not None and est.valid:
            say(f"  live estimate: Kxx {est.stiffness[0]:.0f}, Kyy {est.stiffness[4]:.0f}, "
                f"Kθθ {est.stiffness[8]:.1f} ({est.samples} samples)")
    too_stiff = np.diag([175.0, 35000.0, 22.6])
    ok, reason = demo.set_parameter("stiffness_controller", "cartesian_stiffness",
                                    [float(v) for v in too_stiff.ravel()])
    say(f"asking for Kyy = 35000 N/m (8x the springs' nominal): "
        f"{'accepted (unexpected)' if ok else 'refused'}: {reason}")
    return ok


def identify_and_report(bag: Path, report: Path, too_stiff_accepted: bool) -> int:
    """`identify` on the recorded bag, its segments against Table 1; exit code 0 within TOLERANCE."""
    say(f"identify {bag} --json --out {report}")
    result = subprocess.run([str(suite_processes.executable_path("identify")), str(bag), "--json",
                             "--out", str(report)], capture_output=True, text=True)
    if result.returncode != 0:
        print(result.stdout + result.stderr, file=sys.stderr)
        return 1
    segments = json.loads(result.stdout)["segments"]
    worst = print_results(segments)
    demo_damping.print_identified(segments)
    figure = demo_damping.report_steps(bag, report)
    print(f"\nworst relative error over the three experiments: {100 * worst:.2f} % "
          f"(limit {100 * TOLERANCE:.0f} %)")
    print(f"report with tables and plots: {report / 'report.md'}")
    if figure is not None:
        print(f"step responses with D off and on: {figure}")
    print(f"bag: {bag} (opens in ros2 bag info, Foxglove, PlotJuggler)")
    if not too_stiff_accepted:
        print("refused update shown above: the controller kept the last good K")
    print(f"demo took {time.monotonic() - _T0:.0f} s")
    return 0 if worst <= TOLERANCE else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(ROOT / "demo_output"), help="output folder [demo_output]")
    parser.add_argument("--seconds", type=float, default=20.0, help="operator motion per experiment [20]")
    parser.add_argument("--separate", action="store_true",
                        help="one process per node instead of the composed control process")
    args = parser.parse_args()
    return suite_processes.run_script("demo", lambda: run_demo(args))


if __name__ == "__main__":
    sys.exit(main())
