"""What a parameter flood does to the composed loop's timing: on the loop's executor, or in a second thread.

    python benchmarks/bench_container_parameters.py [--seconds 5] [--in-flight 20] [--target NODE]
(inside tools/isolated.sh with the workspace environment).

limb_driver and stiffness_controller run in one process on one EventsExecutor, as arm_container runs
them (GC frozen, spin_once loop). Over --seconds the driver's own timing monitor (its /diagnostics
lateness) records how late each limb_states publication was, in four cases measured in turn in one run:
- quiet: no updates (the baseline of this run);
- services: valid and invalid cartesian_stiffness updates sent to the controller's parameter services as
  fast as it answers (--in-flight requests outstanding, as the soak's flood fault): the controller as
  shipped, which takes set_parameters requests in its cycles' slack (ros.slack_parameter_updates);
- services_rclpy: the same flood answered by rclpy's own parameter services, each request validated on
  the loop's executor thread as soon as it arrives (the controller before that change: the baseline);
- thread: the same validation work (StiffnessControllerCore.request_update of the same values, on a
  private core) in a second Python thread of the loop's process, the default interpreter switch
  interval (5 ms): what a second executor thread for the parameter services would do under the GIL;
- thread_switch_0.5ms: the same with sys.setswitchinterval(0.0005);
- thread_paced_switch_0.5ms: that, paced to PACED_RATE updates/s (the services flood's rate), a sleep
  between updates (what a thread answering the same client would do).
--target limb_driver floods the driver's services instead (environment.mode set to free, its default,
every fourth request an unknown mode, refused); the services cases then compare the driver as shipped
(requests taken after a step's publication) with rclpy's services on the driver. The thread cases
always do the controller's work.
Prints per case the lateness p50/p99/max and the updates handled per second.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ("stiffness_controller", "limb_driver")
CASES = ("quiet", "services", "services_rclpy", "thread", "thread_switch_0.5ms", "thread_paced_switch_0.5ms")
PACED_RATE = 1300.0  # [updates/s]: what the services flood reached in the soak
WARM_UP_S = 3.0
FILES = [ROOT / "compliant_arm_control" / "config" / "arm.yaml", ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
         ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml"]


def updates(k: list[float]):
    """The soak's flood values in turn: K in force, 1 % above it, every fourth one negative (refused)."""
    i = 0
    while True:
        yield [-v for v in k] if i % 4 == 3 else [v * (1.01 if i % 2 else 1.0) for v in k]
        i += 1


def mode_updates(mode: str):
    """limb_driver's flood values: the mode in force, every fourth an unknown one (refused)."""
    i = 0
    while True:
        yield "no_such_mode" if i % 4 == 3 else mode
        i += 1


def flood_parameters(target: str):
    """The (name, values) a flood sends to `target`."""
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.controller_core import default_parameters

    if target == "limb_driver":  # the driver's default mode, free: accepted, nothing changes
        return "environment.mode", mode_updates("free")
    return "cartesian_stiffness", updates(default_parameters(ArmConfig.default())["cartesian_stiffness"])


def flood_in_thread(stop: threading.Event, counter: list[int], rate: float | None) -> None:
    """request_update on a private core (the work, not the loop's state), as fast as it goes or at `rate`."""
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters

    config = ArmConfig.default()
    core = StiffnessControllerCore(config)
    values = updates(default_parameters(config)["cartesian_stiffness"])
    start = time.monotonic()
    while not stop.is_set():
        core.request_update({"cartesian_stiffness": next(values)}, time.monotonic())
        counter[0] += 1
        if rate:
            time.sleep(max(0.0, start + counter[0] / rate - time.monotonic()))


class _RclpyParameterUpdates:
    """Leaves rclpy's set_parameters services in place: nothing is answered in the slack."""

    def __init__(self, _node) -> None:
        pass

    def serve_next(self, _now=None) -> bool:
        return False

    def serve_all(self) -> int:
        return 0

    def destroy(self) -> None:
        pass


def run_loop(case: str, seconds: float, target: str) -> None:
    """The composed loop; prints 'ready' after the warm-up, then JSON of the window's lateness."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from compliant_arm_control.ros.spin import freeze_gc
    from compliant_arm_control.stiffness_controller_node import StiffnessControllerNode
    from compliant_arm_sim.driver_core import TimingMonitor
    from compliant_arm_sim.limb_driver_node import LimbDriver

    if case == "services_rclpy":  # the baseline: rclpy answers the target's set_parameters on the executor
        import compliant_arm_control.stiffness_controller_node as controller_node
        import compliant_arm_sim.limb_driver_node as driver_node
        (driver_node if target == "limb_driver" else controller_node).SlackParameterUpdates = _RclpyParameterUpdates
    args = ["bench_container_parameters", "--ros-args"]
    for f in FILES:
        args += ["--params-file", str(f)]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    driver, controller = LimbDriver(), StiffnessControllerNode()
    executor = EventsExecutor()
    executor.add_node(driver)
    executor.add_node(controller)
    freeze_gc()

    def spin_for(duration: float) -> None:
        end = time.monotonic() + duration
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)

    spin_for(WARM_UP_S)
    driver.timing = TimingMonitor(driver.period, window=int(2 * seconds / driver.period))
    stop, counter, worker = threading.Event(), [0], None
    if case.startswith("thread"):
        if case.endswith("switch_0.5ms"):
            sys.setswitchinterval(0.0005)
        rate = PACED_RATE if "paced" in case else None
        worker = threading.Thread(target=flood_in_thread, args=(stop, counter, rate), daemon=True)
        worker.start()
    print("ready", flush=True)
    start = time.monotonic()
    spin_for(seconds)
    elapsed = time.monotonic() - start
    stop.set()
    if worker is not None:
        worker.join(5.0)
    summary = driver.timing.summary()
    print(json.dumps({"case": case, "lateness": summary, "thread_updates_per_s": counter[0] / elapsed,
                      "steps": driver.pacer.steps, "overruns": driver.pacer.overruns}), flush=True)
    for node in (controller, driver):
        node.destroy_node()
    rclpy.try_shutdown()


def flood_services(seconds: float, in_flight: int, target: str) -> float:
    """Updates to `target`'s parameter services, `in_flight` outstanding; answers per second."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("parameter_flood", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = AsyncParameterClient(node, target)
    if not client.wait_for_services(10.0):
        raise SystemExit(f"{target}'s parameter services not found in 10 s")
    name, values = flood_parameters(target)
    pending, answered = [], 0
    end = time.monotonic() + seconds
    start = time.monotonic()
    while time.monotonic() < end:
        while len(pending) < in_flight:
            pending.append(client.set_parameters([Parameter(name, value=next(values))]))
        executor.spin_once(timeout_sec=0.005)
        done = [f for f in pending if f.done()]
        answered += len(done)
        pending = [f for f in pending if not f.done()]
    rate = answered / (time.monotonic() - start)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return rate


def measure(case: str, seconds: float, in_flight: int, target: str) -> dict:
    proc = subprocess.Popen([sys.executable, __file__, "--role", case, "--seconds", str(seconds), "--target", target],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, start_new_session=True)
    try:
        line = proc.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"{case}: the loop did not start ({line!r})")
        service_rate = flood_services(seconds, in_flight, target) if case.startswith("services") else 0.0
        result = json.loads(proc.stdout.readline())
        proc.wait(30.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    result["service_updates_per_s"] = service_rate
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="measurement window per case [5]")
    parser.add_argument("--in-flight", type=int, default=20, help="outstanding requests of the services flood [20]")
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES), help="cases to run, in order [all]")
    parser.add_argument("--target", choices=TARGETS, default=TARGETS[0], help="the node the services cases flood [stiffness_controller]")
    parser.add_argument("--role", choices=CASES, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args([] if argv is None else argv)
    if args.role:
        run_loop(args.role, args.seconds, args.target)
        return 0
    print(f"limb_driver + stiffness_controller on one EventsExecutor, {args.seconds:.0f} s per case; load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; the services cases flood {args.target}")
    for case in args.cases:
        r = measure(case, args.seconds, args.in_flight, args.target)
        late = r["lateness"]
        rate = r["service_updates_per_s"] or r["thread_updates_per_s"]
        print(f"{case:26s} lateness p50 {late['lateness_p50'] * 1e6:6.0f} us  p99 {late['lateness_p99'] * 1e6:6.0f} us  "
              f"max {late['lateness_max'] * 1e6:6.0f} us  rate {late['rate']:6.0f} Hz  overruns {r['overruns']}  "
              f"updates {rate:5.0f}/s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
