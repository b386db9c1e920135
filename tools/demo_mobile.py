"""`make demo-mobile`: the paper's mobile-base task, as a number (Sugar & Kumar 2002, sec. 4 and Conclusions).

A simulated mobile base is not where it thinks it is, and its error moves (the limb_driver's base_error
environment: a static error plus a sway per axis); the arm holds a grasp force against a world-fixed
object through `target_wrench` in force mode. One run each, same base motion, same requested force:
  (a) compliant: the arm as designed, a soft K (the paper's Table 1, experiment 1);
  (b) stiff: that K scaled up to the highest the springs allow (the controller's own check, eq 34);
  (c) motors still: K = 0.999 x the springs' own K_act B B^T, so eq 47 keeps the actuators in place
      (they move by 0.1 % of the limb motion) and the springs alone take the base error.
Prints, per run, the grasp-force error (measured external wrench + requested wrench) against the base
error and against what K predicts for it (K times the object's offset, Sugar & Kumar 2002, eq 33), plots
both over time and against each other, and gives a verdict: the compliant arm must hold the grasp force
closer to the request than the stiff arm, and that one closer than the motors held still, with no fault.
Exit code 0 when it does, 1 when not. Uses the ArmClient (compliant_arm_control.ros.client).

    python tools/demo_mobile.py [--out DIR] [--duration S] [--summary FILE.json]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

import suite_processes
from compliant_arm_control import ArmClient
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from compliant_arm_control.stiffness import check_stiffness_request
from compliant_arm_control.suite_layout import simulated_arm_nodes
from compliant_arm_sim.environment import BaseError, EnvironmentSettings

ROOT = Path(__file__).resolve().parent.parent
GRASP = np.array([0.0, -10.0, 0.0])  # wrench the limbs exert on the object [N, N, N m]
BASE_ERROR = {  # the base is off by this and sways about it [m, m, rad], [Hz]
    "base_error.pose": [0.004, -0.003, 0.01],
    "base_error.amplitude": [0.004, 0.003, 0.015],
    "base_error.frequency": [0.2, 0.3, 0.25],
    "base_error.ramp_time": 2.0,
}
SETTLE = 1.0  # [s] after entering the grasp before the figures count (the force ramps in at 50 N/s)
_T0 = time.monotonic()


def say(text: str) -> None:
    print(f"[{time.monotonic() - _T0:6.1f} s] {text}", flush=True)


def stiffest_scale(K: np.ndarray, config: ArmConfig, envelope) -> float:
    """Largest s with s K accepted by the controller's check at home (bisection), backed off by 1 %:
    the controller re-checks K at the measured pose, a few micrometres off home."""
    low, high = 1.0, 100.0
    assert check_stiffness_request(K, config, envelope=envelope).ok, "the designed K itself is not achievable"
    for _ in range(40):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if check_stiffness_request(mid * K, config, envelope=envelope).ok else (low, mid)
    return 0.99 * low


def runs(config: ArmConfig) -> list[tuple[str, np.ndarray]]:
    params = default_parameters(config)
    designed = np.diag([175.0, 350.0, 22.6])  # Table 1, experiment 1, SI
    scale = stiffest_scale(designed, config, params["stiffness_envelope"])
    springs = np.reshape(params["cartesian_stiffness"], (3, 3))
    return [("compliant (as designed)", designed), (f"stiff ({scale:.3g} x designed)", scale * designed),
            ("motors still", 0.999 * springs)]


def object_offset_series(stamps: np.ndarray, t_entry: float) -> np.ndarray:
    """Where the grasped object appears in arm_base relative to where it was grasped (home), over time:
    the base error e seen through its inverse, rotation included (the motion the arm must absorb)."""
    settings = EnvironmentSettings.from_parameters({"environment.mode": "base_error", **BASE_ERROR})
    env = BaseError(settings.base_error_pose, settings.base_error_ramp_time, settings.base_error_coupling_stiffness,
                    settings.base_error_coupling_damping, settings.base_error_amplitude,
                    settings.base_error_frequency)
    home = ArmConfig.default().geometry.home_pose
    env.enter(0.0, home)
    return np.array([env.target(t - t_entry)[0] for t in stamps]) - home


def one_run(domain: int, logs: Path, K: np.ndarray, duration: float) -> dict:
    """Start limb_driver + stiffness_controller (force mode, K), grasp, let the base move; return the samples."""
    group = suite_processes.ProcessGroup(domain, logs)
    files = {spec.executable: [ROOT / p / "config" / f for p, f in spec.config_files[1:]] for spec in simulated_arm_nodes()}
    try:
        group.start("limb_driver", param_files=files["limb_driver"])
        group.start("stiffness_controller", param_files=files["stiffness_controller"],
                    params={"mode": "force", "cartesian_stiffness": [float(v) for v in K.ravel()]})
        with ArmClient(domain_id=domain) as arm:
            arm.wait_until_ready(30.0)
            driver = driver_parameter_client(arm)
            set_environment(driver, {"environment.mode": "base_error", **BASE_ERROR})
            t_entry = time.time()
            reason = arm.apply_wrench(GRASP)
            if reason:
                raise RuntimeError(f"target_wrench refused: {reason}")
            samples, last = [], None
            end = time.monotonic() + duration
            while time.monotonic() < end:
                state = arm.state()
                if state.stamp != last:
                    samples.append((state.stamp, *state.wrench, *state.actuator_setpoints))
                    last = state.stamp
                time.sleep(0.005)
            fault = arm.state().fault
    finally:
        group.stop_all()
    rows = np.array(samples)
    keep = rows[:, 0] >= t_entry + SETTLE
    return {"t": rows[keep, 0] - t_entry, "wrench": rows[keep, 1:4], "setpoints": rows[keep, 4:7],
            "base": object_offset_series(rows[keep, 0], t_entry), "fault": fault}


def driver_parameter_client(arm: ArmClient):
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(arm.node, "limb_driver")
    if not client.wait_for_services(timeout_sec=10.0):
        raise RuntimeError("limb_driver's parameter services did not appear")
    return client


def set_environment(client, values: dict) -> None:
    from rclpy.parameter import Parameter

    future = client.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
    if not suite_processes.wait_until(future.done, 10.0) or not future.result().result.successful:
        raise RuntimeError(f"limb_driver refused the environment {values}")


def summarise(name: str, K: np.ndarray, run: dict) -> dict:
    """The run's figures: grasp force error |F_xy| (rms, max), moment error, the object's offset |d_xy|
    (rms, max), the actuators' travel, and the force error K predicts from the offset (|(K d)_xy| rms)."""
    error = run["wrench"] + GRASP  # the object feels -W when the grasp is exact (ee_wrench = -B F)
    force = np.hypot(error[:, 0], error[:, 1])
    base = np.hypot(run["base"][:, 0], run["base"][:, 1])
    predicted = run["base"] @ np.asarray(K).T  # Sugar & Kumar 2002, eq 33: Delta W = K Delta X
    spread = np.ptp(run["setpoints"], axis=0)
    return {"name": name, "force_rms": _rms(force), "force_max": float(force.max()), "moment_rms": _rms(error[:, 2]),
            "predicted_force_rms": _rms(np.hypot(predicted[:, 0], predicted[:, 1])),
            "base_rms_mm": 1e3 * _rms(base), "base_max_mm": 1e3 * float(base.max()),
            "actuator_travel_mm": 1e3 * float(spread.max()), "force": force, "base": base, "t": run["t"],
            "fault": run["fault"]}


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def verdict(results: list[dict]) -> tuple[bool, str]:
    """Does the run show the paper's claim? compliant < stiff < motors still in grasp-force error, no fault."""
    compliant, stiff, still = results
    faults = [f"{r['name']}: {r['fault']}" for r in results if r["fault"]]
    if faults:
        return False, "a run faulted (" + "; ".join(faults) + ")"
    if not compliant["force_rms"] < stiff["force_rms"] < still["force_rms"]:
        return False, (f"the grasp force errors are not in the order compliant < stiff < motors still "
                       f"({compliant['force_rms']:.3g}, {stiff['force_rms']:.3g}, {still['force_rms']:.3g} N rms)")
    return True, (f"the compliant arm keeps the grasp force {still['force_rms'] / compliant['force_rms']:.1f} x closer "
                  f"to the request than motors held still, {stiff['force_rms'] / compliant['force_rms']:.1f} x closer "
                  "than the stiff arm")


def report_lines(results: list[dict], judged: tuple[bool, str]) -> list[str]:
    """The printed table: one line per run, and the verdict."""
    lines = [f"Grasp force {GRASP[:2]} N held against a fixed object while the base error moves: the object "
             f"appears up to {max(r['base_max_mm'] for r in results):.1f} mm (and "
             f"{1e3 * (abs(BASE_ERROR['base_error.pose'][2]) + BASE_ERROR['base_error.amplitude'][2]):.0f} mrad) "
             "from where it was grasped",
             f"{'arm':28s} {'|F err| rms':>12s} {'max':>8s} {'K d rms':>9s} {'M err rms':>10s} {'per mm offset':>15s} "
             f"{'actuators move':>15s}"]
    for r in results:
        lines.append(f"{r['name']:28s} {r['force_rms']:10.3f} N {r['force_max']:6.3f} N {r['predicted_force_rms']:7.3f} N "
                     f"{r['moment_rms']:8.4f} Nm {r['force_rms'] / r['base_rms_mm']:11.3f} N/mm "
                     f"{r['actuator_travel_mm']:12.2f} mm" + (f"   fault: {r['fault']}" if r["fault"] else ""))
    lines.append(("verdict: shown: " if judged[0] else "verdict: NOT shown: ") + judged[1])
    return lines


def summary_record(results: list[dict], judged: tuple[bool, str]) -> dict:
    """What --summary writes: the verdict and every run's scalar figures (JSON)."""
    scalars = [{k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for r in results]
    return {"shown": judged[0], "verdict": judged[1], "grasp_n": GRASP.tolist(), "runs": scalars}


def plot(results: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 7))
    top.plot(results[0]["t"], 1e3 * results[0]["base"], "k", label="object offset seen from the arm [mm]")
    for r in results:
        top.plot(r["t"], r["force"], label=f"{r['name']}: |F error| [N]")
        bottom.plot(1e3 * r["base"], r["force"], ".", ms=2, label=r["name"])
    top.set_xlabel("time after grasp [s]")
    top.legend(fontsize=8)
    bottom.set_xlabel("object offset from the grasp pose, seen from arm_base, |d_xy| [mm]")
    bottom.set_ylabel("grasp force error |F_xy| [N]")
    bottom.legend(fontsize=8)
    fig.suptitle("Mobile base with a moving pose error: grasp force error (Sugar & Kumar 2002, sec. 4)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def run_demo(args) -> int:
    domain = int(os.environ.get("ROS_DOMAIN_ID", "43"))
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    config = ArmConfig.default()
    results = []
    for name, K in runs(config):
        say(f"run {name}: K diag {np.round(np.diag(K), 1)} (SI), grasp {GRASP} N, base moving for {args.duration} s")
        results.append(summarise(name, K, one_run(domain, out / "logs", K, args.duration)))
    judged = verdict(results)
    print("\n" + "\n".join(report_lines(results, judged)))
    if args.summary:
        Path(args.summary).write_text(json.dumps(summary_record(results, judged), indent=1))
    plot(results, out / "mobile_base.png")
    say(f"plot: {out / 'mobile_base.png'}")
    return 0 if judged[0] else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="demo_mobile_output", help="directory for the plot and the logs")
    parser.add_argument("--duration", type=float, default=14.0,
                        help=f"seconds of base motion per run (the first {SETTLE:g} s do not count)")
    parser.add_argument("--summary", default=None, help="also write the verdict and the figures to this JSON file")
    args = parser.parse_args(argv)
    if not args.duration > SETTLE:
        print(f"demo_mobile: --duration {args.duration:g} s is too short: the first {SETTLE:g} s after the grasp "
              "do not count; give more", file=sys.stderr)
        return 2
    return suite_processes.run_script("demo-mobile", lambda: run_demo(args))


if __name__ == "__main__":
    raise SystemExit(main())
