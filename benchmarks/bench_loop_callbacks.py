"""Per-cycle CPU of the 1 kHz loop's callbacks, each node's callback called directly (no executor).

    python benchmarks/bench_loop_callbacks.py [--cycles N] [--profile]
(inside tools/isolated.sh with the workspace environment).

limb_driver, stiffness_controller and wrench_estimator are built in this one process, as arm_container
builds them, with the suite's parameter files. Each cycle does
what the composed loop does, in its order: the driver applies the controller's last setpoint bytes
(decode, checks) and steps (simulator step, limb_states encoded and published, sim/ee_pose every 10th),
the controller takes that limb state from its subscription and answers it (`_on_limb_states`), and every
10th cycle the wrench estimator works off the ten samples queued since its last batch (`_on_batch`, its
batch_period); limb_states and actuator_setpoints are delivered in-process, as in the container. The time of each callback is
summed per node; the best of three passes is reported, in microseconds per 1 kHz cycle, with the
controller's 50 Hz status report (`_on_timer`) per call. `--profile` runs one pass under cProfile and
prints where the time goes. The figures are CPU of the interpreter at a hot loop's speed: inside the
real process (DDS threads, executor) the same code runs slower; compare figures within one run only.
"""
from __future__ import annotations

import argparse
import cProfile
import math
import pstats
import time

PASSES = 3
BATCH = 10  # wrench_estimator's batch_period / the loop period


class _Loop:
    """The three nodes and one cycle's callbacks, each timed."""

    def __init__(self) -> None:
        from compliant_arm_control.stiffness_controller_node import StiffnessControllerNode
        from compliant_arm_control.wrench_estimator_node import WrenchEstimatorNode
        from compliant_arm_sim.limb_driver_node import LimbDriver

        self.driver = LimbDriver()
        self.controller = StiffnessControllerNode()
        self.wrench = WrenchEstimatorNode()
        self.driver.pacer.due = lambda _now: 1  # one step per call, whatever the wall clock says
        # the controller's limb_states subscription, taken as the executor takes it before the callback
        self._states = next(s for s in self.controller.subscriptions if s.topic_name.endswith("/limb_states"))
        self.totals = {"limb_driver": 0.0, "stiffness_controller": 0.0, "wrench_estimator": 0.0}

    def cycle(self, i: int) -> None:
        clock = time.perf_counter
        t0 = clock()
        self.driver._run_due_steps()  # takes the controller's last setpoint (delivered in-process)
        t1 = clock()
        states = self._states.handle
        with states:
            taken = states.take_message(self._states.msg_type, self._states.raw)
        self.controller._on_limb_states(taken[0])
        t2 = clock()
        self.totals["limb_driver"] += t1 - t0
        self.totals["stiffness_controller"] += t2 - t1
        if i % BATCH == BATCH - 1:
            self.wrench._on_batch()  # the ten samples queued since its last batch
            self.totals["wrench_estimator"] += clock() - t2

    def run(self, cycles: int, start: int) -> dict[str, float]:
        for name in self.totals:
            self.totals[name] = 0.0
        for i in range(start, start + cycles):
            self.cycle(i)
        return {name: total / cycles * 1e6 for name, total in self.totals.items()}

    def status_us(self, calls: int) -> float:
        start = time.perf_counter()
        for _ in range(calls):
            self.controller._on_timer()
        return (time.perf_counter() - start) / calls * 1e6


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cycles", type=int, default=5000, help="cycles per pass (default 5000)")
    parser.add_argument("--profile", action="store_true", help="one pass under cProfile, top functions")
    args = parser.parse_args(argv)

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from compliant_arm_control.ros.spin import freeze_gc
    from suite_processes import SHARED_ARM_PARAMS, node_config_files

    ros_args = ["bench_loop_callbacks", "--ros-args"]
    for path in [SHARED_ARM_PARAMS, *node_config_files("limb_driver"), *node_config_files("stiffness_controller"),
                 *node_config_files("wrench_estimator")]:
        ros_args += ["--params-file", str(path)]
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    loop = _Loop()
    freeze_gc()
    loop.run(1000, 0)  # warm-up: the controller's bumpless start and ramps are over
    done = 1000
    if args.profile:
        profiler = cProfile.Profile()
        profiler.enable()
        loop.run(args.cycles, done)
        profiler.disable()
        pstats.Stats(profiler).sort_stats("tottime").print_stats(35)
    else:
        best = {name: math.inf for name in loop.totals}
        status = math.inf
        for _ in range(PASSES):
            figures = loop.run(args.cycles, done)
            done += args.cycles
            best = {name: min(best[name], figures[name]) for name in best}
            status = min(status, loop.status_us(200))
        for name, value in best.items():
            print(f"{name:22s} {value:7.1f} us per cycle")
        print(f"{'the three':22s} {sum(best.values()):7.1f} us per cycle")
        print(f"{'controller_status':22s} {status:7.1f} us per report (50 Hz)")
        dropped = loop.controller.core.dropped_inputs, loop.wrench._drops.total
        print(f"cycles {loop.controller.core.cycles}, dropped by controller / wrench_estimator: {dropped}")
    for node in (loop.wrench, loop.controller, loop.driver):
        node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
