"""Simulator speed in batch mode, and limb_driver's achieved 1 kHz rate and jitter over ROS.

    python benchmarks/bench_simulator.py            # batch figures, then the ROS timing if rclpy is there
    python benchmarks/bench_simulator.py --no-ros   # batch figures only
    python benchmarks/bench_simulator.py --seconds 10   # length of each ROS timing window

Batch mode (compliant_arm_sim.batch.run, 1 ms steps, sensors included) in three environments, as
multiples of real time (the requirement is >= 20x), against two baselines measured in the same run:
- the same number of 1 ms steps of a plain numpy RK4 of the arm linearised at home, a 3-DOF
  M X'' + C X' + K X = W (M the simulator's mass matrix, K = K_act B B^T, C = b1 B B^T): what the
  cheapest straightforward numpy model costs per step;
- scipy's solve_ivp (DOP853, rtol 1e-8: about the simulator's accuracy) on the simulator's own
  nonlinear mechanism equations, servos at rest, no sensors, one call over the same simulated time with
  output every 1 ms; a tight solve (DOP853, rtol 1e-11) is the reference for the accuracy of both.
  (With a controller in the loop solve_ivp would have to restart at every 1 ms setpoint change.)
ROS timing: limb_driver runs as its own process; a subscriber in this process (EventsExecutor)
records arrival times of limb_states for --seconds; then the same for a bare 1 kHz EventsExecutor timer
that publishes the same JointState and does nothing else (this file with --bare-publisher). Printed:
achieved rate, p50/p99/max inter-arrival interval, messages missing (gaps in the stamps, which both
publishers advance by exactly one period per message: lost on the way, or for limb_driver also steps
its pacer skipped after a stall), the node's own publish-side lateness from /diagnostics, and the
ratios to the bare publisher.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import threading
import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import passive_stiffness
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_control.transmission import force_transmission_matrix
from compliant_arm_sim.batch import run
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.simulator import Simulator

STEP = 1e-3
SIM_SECONDS = 20.0
REPEATS = 3
WRENCH = (2.0, -3.0, 0.05)  # N, N, N m: a few mm of deflection
MATCHED_IVP = ("DOP853", 1e-8, 1e-11)  # method, rtol, atol: about the accuracy of the simulator's 1 ms RK4


def _best(function, repeats: int = REPEATS) -> tuple[float, float]:
    """Fastest (wall, CPU) seconds of `repeats` calls; CPU time is the robust figure on a busy machine."""
    wall = cpu = float("inf")
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        function()
        wall = min(wall, time.perf_counter() - start)
        cpu = min(cpu, time.process_time() - start_cpu)
    return wall, cpu


# --- batch mode -----------------------------------------------------------------------------------
def batch_case(config: ArmConfig, environment: EnvironmentSettings, controller=None) -> tuple[float, float]:
    sim = Simulator(config, step=STEP, environment=environment)
    sim.set_external_wrench(WRENCH)
    return _best(lambda: run(sim, SIM_SECONDS, controller))


def stiffness_controller(config: ArmConfig):
    """The stiffness control law at every step (Table 1 experiment 2 of the paper, SI), as in the demo."""
    law = StiffnessLaw(config)
    K = [525.0, 175.0, 22.2, 175.0, 1751.0, 111.0, 22.2, 111.0, 113.0]
    home = tuple(inverse_kinematics(config.geometry, config.geometry.home_pose).tolist())
    return lambda lengths, velocities, forces, t: law.setpoints(lengths, K, (0.0, 0.0, 0.0), home)[0]


def linear_rk4(config: ArmConfig, steps: int) -> np.ndarray:
    """Plain numpy RK4 of the arm linearised at home, the same step count (state as a 6-vector)."""
    home = config.geometry.home_pose
    B = force_transmission_matrix(config.geometry, home)
    K = passive_stiffness(B, config.limbs.spring_stiffness)
    C = config.limbs.bearing_damping * B @ B.T
    M = Simulator(config).mechanism.mass_matrix(float(home[2]))
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ K, -Minv @ C]])
    b = np.concatenate([np.zeros(3), Minv @ np.asarray(WRENCH)])
    x = np.zeros(6)
    out = np.empty((steps, 6))
    h = STEP
    for k in range(steps):
        k1 = A @ x + b
        k2 = A @ (x + 0.5 * h * k1) + b
        k3 = A @ (x + 0.5 * h * k2) + b
        k4 = A @ (x + h * k3) + b
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[k] = x
    return out


def mechanism_ode(config: ArmConfig):
    accelerations = Simulator(config).mechanism.fast_accelerations
    rest = (0.0, 0.0, 0.0)

    def rhs(_t, s):
        a = accelerations(s[0], s[1], s[2], s[3], s[4], s[5], rest, rest, *WRENCH)
        return [s[3], s[4], s[5], a[0], a[1], a[2]]

    return rhs


def solve(config: ArmConfig, seconds: float, method: str, rtol: float, atol: float):
    from scipy.integrate import solve_ivp

    start = [*config.geometry.home_pose, 0.0, 0.0, 0.0]
    times = np.arange(1, round(seconds / STEP) + 1) * STEP
    return solve_ivp(mechanism_ode(config), (0.0, times[-1]), start, method=method, t_eval=times,
                     rtol=rtol, atol=atol)


def batch_benchmark() -> None:
    config = ArmConfig.default()
    steps = round(SIM_SECONDS / STEP)
    print(f"batch mode: {SIM_SECONDS:.0f} s simulated in {steps} steps of {STEP * 1e3:.0f} ms (best of {REPEATS}; "
          f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    cases = {
        "free + external wrench (RK4)": EnvironmentSettings(mode="free"),
        "operator coupling (RK4 + env)": EnvironmentSettings(mode="operator", operator_center=tuple(
            config.geometry.home_pose)),
        "clamped (servos only)": EnvironmentSettings(mode="clamped"),
    }
    times = {name: batch_case(config, env) for name, env in cases.items()}
    times["free + stiffness law every step"] = batch_case(config, cases["free + external wrench (RK4)"],
                                                           stiffness_controller(config))
    times["baseline: numpy RK4 of linear 3-DOF"] = _best(lambda: linear_rk4(config, steps))
    times["baseline: solve_ivp DOP853, same model"] = _best(
        lambda: solve(config, SIM_SECONDS, *MATCHED_IVP), repeats=1)
    print(f"  {'':44s} {'wall':>7s} {'x real time':>11s} {'CPU':>7s} {'x real time':>11s} {'CPU/step':>9s}")
    for name, (wall, cpu) in times.items():
        label = name if name.startswith("baseline") else f"simulator, {name}"
        print(f"  {label:44s} {wall:6.3f}s {SIM_SECONDS / wall:10.1f}x {cpu:6.3f}s {SIM_SECONDS / cpu:10.1f}x "
              f"{cpu / steps * 1e6:6.1f} us")
    free = times["free + external wrench (RK4)"][1]
    print(f"  CPU-time ratio simulator(free) / numpy linear RK4: {free / times['baseline: numpy RK4 of linear 3-DOF'][1]:.2f}"
          f", / solve_ivp DOP853: {free / times['baseline: solve_ivp DOP853, same model'][1]:.2f}  (< 1: simulator faster)")
    slowest_wall = max(times[name][0] for name in cases)
    slowest_cpu = max(times[name][1] for name in cases)
    verdict = "meets" if SIM_SECONDS / slowest_wall >= 20.0 else "MISSES"
    print(f"  slowest environment: {SIM_SECONDS / slowest_wall:.1f}x real time by the wall clock ({verdict} the >= 20x "
          f"requirement), {SIM_SECONDS / slowest_cpu:.1f}x by CPU time")

    # accuracy over 5 s against a tight reference solve of the same equations (servos at rest)
    seconds = 5.0
    reference = solve(config, seconds, "DOP853", 1e-11, 1e-14).y[:3].T
    sim = Simulator(config, step=STEP)
    sim.set_external_wrench(WRENCH)
    ours = run(sim, seconds + STEP).pose[1:]
    ivp = solve(config, seconds, *MATCHED_IVP).y[:3].T
    scale = np.max(np.abs(reference - config.geometry.home_pose), axis=0)
    print(f"  accuracy over {seconds:.0f} s (max |X - X_ref| / max |X_ref - home|, x y theta): "
          f"simulator {np.array2string(np.max(np.abs(ours - reference), axis=0) / scale, precision=1)}, "
          f"solve_ivp {MATCHED_IVP[0]} rtol {MATCHED_IVP[1]:g} "
          f"{np.array2string(np.max(np.abs(ivp - reference), axis=0) / scale, precision=1)}")


# --- ROS timing -----------------------------------------------------------------------------------
def bare_publisher(seconds: float) -> int:
    """A 1 kHz EventsExecutor timer publishing a 3-joint JointState on limb_states, nothing else."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bare_publisher")
    pub = node.create_publisher(JointState, "limb_states", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    msg = JointState(name=["limb_1", "limb_2", "limb_3"])
    count = [0]
    start_ns = node.get_clock().now().nanoseconds

    def tick():
        # stamps one period per message, as limb_driver's, so gaps in them are messages lost on the way
        count[0] += 1
        ns = start_ns + count[0] * 1_000_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        msg.position = [0.508, 0.7184, 0.508]
        msg.velocity = [0.0, 0.0, 0.0]
        msg.effort = [float(count[0]), 0.0, 0.0]
        pub.publish(msg)

    node.create_timer(1e-3, tick)
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + seconds
    try:
        while rclpy.ok() and time.monotonic() < deadline:  # spin_once loop, as the suite's nodes do
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


class ArrivalRecorder:
    """limb_states arrival times (monotonic) and stamps, and limb_driver's /diagnostics, in a thread."""

    def __init__(self, domain_id: int):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("bench_simulator_timing", context=self.context)
        self.arrivals: list[tuple[int, int]] = []
        self.diagnostics: dict[str, str] = {}
        self.recording = False
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, "limb_states", self._on_state, qos)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._running = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        while self._running and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_state(self, msg):
        if self.recording:
            self.arrivals.append((time.monotonic_ns(), msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
        else:
            self.arrivals = [(0, 0)]  # something arrived: the publisher is up

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith("limb_driver"):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def measure(self, proc_alive, seconds: float, warmup: float = 2.0) -> dict[str, float]:
        self.arrivals, self.recording = [], False
        deadline = time.monotonic() + 60.0
        while not self.arrivals and time.monotonic() < deadline and proc_alive():
            time.sleep(0.05)
        if not self.arrivals:
            raise RuntimeError("no limb_states arrived within 60 s")
        time.sleep(warmup)
        self.arrivals, self.recording = [], True
        time.sleep(seconds)
        self.recording = False
        data = np.array(self.arrivals, dtype=np.int64)
        intervals = np.diff(data[:, 0]) * 1e-9
        gaps = np.round(np.diff(data[:, 1]) / 1e6)  # stamp steps in ms
        return {
            "received": float(len(data)),
            "rate": (len(data) - 1) / ((data[-1, 0] - data[0, 0]) * 1e-9),
            "p50": float(np.percentile(intervals, 50)),
            "p99": float(np.percentile(intervals, 99)),
            "max": float(intervals.max()),
            "lost": float(np.sum(np.clip(gaps - 1, 0, None))),
        }

    def close(self):
        self._running = False
        self._thread.join(timeout=2.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def _print_timing(name: str, t: dict[str, float]) -> None:
    print(f"  {name:34s} {t['rate']:7.1f} Hz  interval p50 {t['p50'] * 1e6:6.0f} us  p99 {t['p99'] * 1e6:6.0f} us  "
          f"max {t['max'] * 1e3:6.1f} ms  missing {t['lost']:.0f} of {t['received'] + t['lost']:.0f}")


def ros_benchmark(seconds: float) -> None:
    try:
        import rclpy  # noqa: F401
        from rclpy.experimental import EventsExecutor  # noqa: F401

        import suite_processes
    except ImportError as exc:
        print(f"ROS timing skipped: {exc}")
        return
    import subprocess

    domain = int(os.environ.get("ROS_DOMAIN_ID", "42"))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_STATIC_PEERS"] = ""
    print(f"\nROS timing over {seconds:.0f} s each, limb_states arrivals in a separate subscriber process "
          f"(domain {domain}, load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    try:
        suite_processes.executable_path("limb_driver")
    except FileNotFoundError as exc:
        print(f"  skipped: {exc}")
        return
    recorder = ArrivalRecorder(domain)
    group = suite_processes.ProcessGroup(domain)
    try:
        driver = group.start("limb_driver", scheduling=suite_processes.Scheduling())  # normal, as the bare timer
        node = recorder.measure(driver.alive, seconds)
        diagnostics = dict(recorder.diagnostics)
        group.stop(driver)
        bare = subprocess.Popen([sys.executable, __file__, "--bare-publisher", str(seconds + 30.0)],
                                env=suite_processes.ros_environment(domain), stdin=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            base = recorder.measure(lambda: bare.poll() is None, seconds)
        finally:
            bare.send_signal(2)
            try:
                bare.wait(10.0)
            except subprocess.TimeoutExpired:
                bare.kill()
                bare.wait()
    finally:
        group.stop_all()
        recorder.close()
    _print_timing("limb_driver (simulation + publish)", node)
    _print_timing("bare 1 kHz EventsExecutor timer", base)
    print(f"  ratios limb_driver / bare: rate {node['rate'] / base['rate']:.3f}, "
          f"p50 {node['p50'] / base['p50']:.2f}, p99 {node['p99'] / base['p99']:.2f}")
    if diagnostics:
        keys = ("rate_hz", "lateness_p50_us", "lateness_p99_us", "lateness_max_us", "overruns", "skipped_time_s")
        print("  limb_driver's own /diagnostics (publish side, last 2 s): "
              + ", ".join(f"{k} {diagnostics.get(k, '?')}" for k in keys))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-ros", action="store_true", help="batch figures only")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each ROS timing window [s]")
    parser.add_argument("--bare-publisher", type=float, metavar="SECONDS", help=argparse.SUPPRESS)
    args = parser.parse_args([] if argv is None and __name__ != "__main__" else argv)
    if args.bare_publisher is not None:
        sys.exit(bare_publisher(args.bare_publisher))
    batch_benchmark()
    if not args.no_ros and math.isfinite(args.seconds) and args.seconds > 0:
        ros_benchmark(args.seconds)


if __name__ == "__main__":
    main()
