"""`make bags`: record the sample bags of this folder from the running suite with the real `recorder`.

    python bags/make_bags.py [--out DIR] [--seconds S] [--sweep-seconds S] [--attempts N] [--full-suite]
                             [--separate] [--only NAME ...]

table1_experiment_1/2/3: limb_driver, stiffness_controller and arm_markers run in the suite's chosen
layout (limb_driver and stiffness_controller in one arm_container, arm_markers a process of its own;
--separate: one process per node); they are the suite's nodes whose topics the bags hold (wrench_estimator
and stiffness_estimator are left out so the 1 kHz loop has the CPU, --full-suite starts them too); limb_driver's simulated operator moves the end effector along x, y and θ
(environment.mode = operator); for each experiment K is set at runtime through stiffness_controller's
parameter service (what `ros2 param set` calls), and once its ramp has settled the recorder records
that K for S seconds (so each bag is one segment; controller_status in it carries the commanded K).

sweep_limb_1_clamped: only limb_driver (and arm_markers) runs, with the end effector clamped at home (the paper's
one-limb force-control bandwidth set-up). stiffness_controller is NOT started: it would answer every
limb_states message with its own actuator_setpoints, so sweep_publisher.py (its own process) is the
only publisher; it answers every limb_states message with a logarithmic sine sweep on limb 1's setpoint.

Each bag is a rosbag2 directory (metadata.yaml + one MCAP file) and is checked with the `identify`
executable before it is kept: Table 1 bags must give the desired K within 3 %, the sweep 24 ± 1 Hz.
A recording that misses (a loaded machine starves the 1 kHz loop) is made again, up to --attempts
times; then the script exits 1. README.md in this folder lists what identify gives on each bag.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import suite_processes
from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.suite_layout import simulated_arm_nodes
from suite_client import SuiteClient

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# What identify needs (limb_states; controller_status for the commanded K) and what shows the run
# (actuator_setpoints, arm_markers for Foxglove/RViz, /parameter_events, /diagnostics); the 1 kHz
# ee_pose / ee_wrench are left out because identify recomputes both from limb_states and they would
# double the size.
TABLE1_NODES = ("limb_driver", "stiffness_controller", "arm_markers")
TABLE1_TOPICS = ("limb_states", "actuator_setpoints", "controller_status", "arm_markers", "/parameter_events",
                 "/diagnostics")
SWEEP_TOPICS = ("limb_states", "actuator_setpoints", "arm_markers", "/diagnostics")
SWEEP_NAME = "sweep_limb_1_clamped"
SWEEP_LIMB = 1  # 1-based, as identify --frequency-response
SWEEP_AMPLITUDE = 0.0005  # [m]: 2 pi * 60 Hz * 0.5 mm = 0.19 m/s, below the 0.25 m/s actuator speed limit
SWEEP_BAND = (0.5, 60.0)  # [Hz], logarithmic; covers the servo's 24 Hz and its -3 dB point (29 Hz)
SETTLE_S = 1.5  # after the K ramp (0.5 s) before recording starts
TOLERANCE = 0.03  # identify must reproduce K within this (|ΔK_ij| / sqrt(K_ii K_jj)), as the tests demand
BANDWIDTH_HZ, BANDWIDTH_TOLERANCE_HZ = 24.0, 1.0  # the paper's servo bandwidth (-90° phase)
_T0 = time.monotonic()


def say(text: str) -> None:
    print(f"[{time.monotonic() - _T0:6.1f} s] {text}", flush=True)


def start_recorder(group, out: Path, topics, wait_for=None) -> suite_processes.SuiteProcess:
    """`recorder -o OUT TOPICS...`, returned once it records `wait_for` (default: every topic but
    /parameter_events, which has no publisher until a parameter changes), or RuntimeError."""
    if out.exists():
        shutil.rmtree(out)
    proc = group.start("recorder", "-o", str(out), *topics, ros_args=False, name=f"recorder_{out.name}")
    wait_for = wait_for or [t for t in topics if t != "/parameter_events"]
    wanted = {t if t.startswith("/") else "/" + t for t in wait_for}

    def subscribed() -> bool:
        text = proc.output()
        return all(f"recording {t} (" in text for t in wanted) or not proc.alive()

    if not suite_processes.wait_until(subscribed, 20.0) or not proc.alive():
        raise RuntimeError(f"recorder did not subscribe to {sorted(wanted)}:\n{group.report()}")
    return proc


def stop_recorder(group, proc) -> None:
    code = group.stop(proc)
    if code != 0:
        raise RuntimeError(f"recorder exited {code}:\n{proc.output()}")
    for line in proc.output().splitlines():
        if line.startswith(("recorder: wrote", "  /")):
            say(f"  {line.strip()}")


def bag_size_mb(bag: Path) -> float:
    return sum(f.stat().st_size for f in bag.iterdir()) / 1e6


def identify_json(bag: Path) -> dict:
    """`identify BAG --json` (the installed executable) as a dict; RuntimeError if it fails."""
    result = subprocess.run([str(suite_processes.executable_path("identify")), str(bag), "--json"],
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"identify {bag.name} failed:\n{result.stderr}")
    return json.loads(result.stdout)


def table1_error(bag: Path, number: int) -> float:
    """Worst |ΔK_ij| / sqrt(K_ii K_jj) of the bag's segment of Table 1 experiment `number` (inf if none)."""
    doc = identify_json(bag)
    errors = [max(abs(v) for row in s["relative_error"] for v in row)
              for s in doc["segments"] if s.get("table1_experiment") == number and s.get("relative_error")]
    return min(errors, default=float("inf"))


def sweep_bandwidth(bag: Path) -> float | None:
    fr = identify_json(bag).get("frequency_response") or {}
    return fr.get("phase_crossover_hz")


def record_table1(out: Path, domain: int, seconds: float, wanted: set[str], attempts: int,
                  full_suite: bool, compose: bool) -> None:
    group = suite_processes.ProcessGroup(domain)  # logs in a temporary folder, shown on failure
    client = None
    try:
        specs = [s for s in simulated_arm_nodes() if full_suite or s.executable in TABLE1_NODES]
        procs = group.start_layout(specs, compose)
        say(f"started {', '.join(s.executable for s in specs)} as {len(procs)} process(es): "
            f"{', '.join(p.name for p in procs)} (ROS_DOMAIN_ID={domain})")
        client = SuiteClient(domain, "make_bags")
        if not client.wait_for(lambda: client.limb_states > 100, 30.0):
            raise RuntimeError("no limb_states within 30 s:\n" + group.report())
        ok, reason = client.set_parameter("limb_driver", "environment.mode", "operator")
        if not ok:
            raise RuntimeError(f"limb_driver refused operator mode: {reason}")
        for experiment in TABLE1:
            name = f"table1_experiment_{experiment.number}"
            if name not in wanted:
                continue
            ok, reason = client.set_parameter("stiffness_controller", "cartesian_stiffness",
                                              [float(v) for v in experiment.desired.ravel()])
            if not ok:
                raise RuntimeError(f"{name}: K refused: {reason}")
            say(f"{name}: K set at runtime; waiting {SETTLE_S} s after its ramp")
            client.spin_for(0.5 + SETTLE_S)
            bag = out / name
            for attempt in range(1, attempts + 1):
                recorder = start_recorder(group, bag, TABLE1_TOPICS)
                say(f"{name}: recording {seconds:.0f} s of operator motion (attempt {attempt})")
                client.spin_for(seconds)
                stop_recorder(group, recorder)
                error = table1_error(bag, experiment.number)
                say(f"{name}: {bag_size_mb(bag):.2f} MB; identify: worst entry error {100 * error:.2f} %")
                if error <= TOLERANCE:
                    break
            else:
                raise RuntimeError(f"{name}: no recording within {100 * TOLERANCE:.0f} % in {attempts} attempts")
        client.set_parameter("limb_driver", "environment.mode", "free")
    finally:
        if client is not None:
            client.close()
        group.stop_all()


def run_sweep_publisher(group, domain: int, seconds: float) -> str:
    """Run sweep_publisher.py to its end (it starts once limb_driver and the recorder subscribe)."""
    log = group.log_dir / "sweep_publisher.log"
    with open(log, "wb") as fh:
        proc = subprocess.Popen(
            [sys.executable, str(HERE / "sweep_publisher.py"), "--duration", str(seconds), "--limb", str(SWEEP_LIMB),
             "--amplitude", str(SWEEP_AMPLITUDE), "--band", *map(str, SWEEP_BAND), "--subscribers", "2"],
            stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=suite_processes.ros_environment(domain), start_new_session=True)
    try:
        code = proc.wait(seconds + 60.0)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        proc.wait(5.0)
        raise RuntimeError(f"sweep_publisher did not finish:\n{log.read_text()}") from None
    if code != 0:
        raise RuntimeError(f"sweep_publisher exited {code}:\n{log.read_text()}")
    return log.read_text().strip()


def record_sweep(out: Path, domain: int, seconds: float, attempts: int) -> None:
    bag = out / SWEEP_NAME
    specs = [s for s in simulated_arm_nodes() if s.executable in ("limb_driver", "arm_markers")]
    for attempt in range(1, attempts + 1):
        group = suite_processes.ProcessGroup(domain)
        try:
            say(f"starting limb_driver alone (and arm_markers), end effector clamped at home (attempt {attempt})")
            # no controller, so nothing to compose: a process each in either layout
            group.start_layout(specs, compose=True, params={"limb_driver": {"environment.mode": "clamped"}})
            recorder = start_recorder(group, bag, SWEEP_TOPICS,
                                      wait_for=("limb_states", "arm_markers", "/diagnostics"))
            say(f"{SWEEP_NAME}: limb {SWEEP_LIMB} setpoint sweeps {SWEEP_BAND[0]}-{SWEEP_BAND[1]} Hz, "
                f"{SWEEP_AMPLITUDE * 1e3:.1f} mm, for {seconds:.0f} s")
            sent = run_sweep_publisher(group, domain, seconds)
            time.sleep(0.3)
            stop_recorder(group, recorder)
        finally:
            group.stop_all()
        f = sweep_bandwidth(bag)
        say(f"{SWEEP_NAME}: {sent}; {bag_size_mb(bag):.2f} MB; identify: servo -90° at "
            f"{'none' if f is None else f'{f:.2f}'} Hz")
        if f is not None and abs(f - BANDWIDTH_HZ) <= BANDWIDTH_TOLERANCE_HZ:
            return
    raise RuntimeError(f"{SWEEP_NAME}: no recording within {BANDWIDTH_HZ} ± {BANDWIDTH_TOLERANCE_HZ} Hz "
                       f"in {attempts} attempts")


def main() -> int:
    names = [f"table1_experiment_{e.number}" for e in TABLE1] + [SWEEP_NAME]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default=str(HERE), help="folder for the bags [this folder]")
    parser.add_argument("--seconds", type=float, default=20.0, help="recorded operator motion per experiment [20]")
    parser.add_argument("--sweep-seconds", type=float, default=24.0, help="duration of the sine sweep [24]")
    parser.add_argument("--attempts", type=int, default=3, help="recordings tried per bag before giving up [3]")
    parser.add_argument("--full-suite", action="store_true",
                        help="also run wrench_estimator and stiffness_estimator during the Table 1 runs")
    parser.add_argument("--separate", action="store_true",
                        help="one process per node instead of limb_driver + stiffness_controller in one arm_container")
    parser.add_argument("--only", nargs="+", choices=names, default=names, metavar="NAME",
                        help=f"bags to remake (default all: {', '.join(names)})")
    args = parser.parse_args()
    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    wanted = set(args.only)

    def record() -> int:
        if wanted - {SWEEP_NAME}:
            record_table1(out, domain, args.seconds, wanted, args.attempts, args.full_suite, not args.separate)
        if SWEEP_NAME in wanted:
            record_sweep(out, domain, args.sweep_seconds, args.attempts)
        say(f"done: {', '.join(sorted(wanted))} in {out}")
        return 0

    return suite_processes.run_script("make_bags", record)


if __name__ == "__main__":
    sys.exit(main())
