"""What the controller's polled stream readers cost the loop while nothing streams, against one control cycle.

    python benchmarks/bench_stream_polling.py     (inside tools/isolated.sh with the workspace environment)
target_pose, target_wrench and stiffness_command wake no executor (ros.target_stream_inputs): every
POLL_INTERVAL while a stream runs, IDLE_POLL_INTERVAL while none does, a cycle queues a task that takes the
three readers. The idle one is the price every user pays, streaming or not. Timed here on a real node and
EventsExecutor: the task with its take of three empty readers, the same task with the take skipped (the
executor's cost of a task alone) and one control cycle (core.step) as the baseline; then the take's share
of one core at the 1 kHz loop.
"""
from __future__ import annotations

import math

from bench_stream_validation import _best_per_call  # (this directory) fastest of its passes, us a call

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.ros.target_stream_inputs import (
    IDLE_POLL_INTERVAL,
    POLL_INTERVAL,
    TargetStreamInputs,
)


def main() -> None:
    import rclpy
    from rclpy.experimental import EventsExecutor

    config = ArmConfig.default()
    core = StiffnessControllerCore(config, {"cartesian_stiffness": default_parameters(config)["cartesian_stiffness"]})
    home = [float(v) for v in config.geometry.home_pose]
    lengths = [float(v) for v in inverse_kinematics(config.geometry, [home[0] + 1e-4, home[1], 0.0])]
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("bench_stream_polling", context=context)
        executor = EventsExecutor(context=context)
        executor.add_node(node)
        inputs = TargetStreamInputs(node, core)
        clock = iter(range(10**9))

        def cycle(_i):
            t = next(clock) * 1e-3
            core.step(lengths, (0.0, 0.0, 0.0), int(t * 1e9), t)

        def queued(due: bool):
            def run(_i):
                if due:
                    inputs._next_poll = -math.inf  # the take is due: as every POLL_INTERVAL in the node
                else:
                    inputs._next_poll = math.inf
                inputs._queued = True
                executor.create_task(inputs._next_stage)
                while inputs._queued:
                    executor.spin_once(timeout_sec=0.0)
            return run

        base = _best_per_call(cycle)
        task = _best_per_call(queued(False))
        poll = _best_per_call(queued(True))
        print(f"one control cycle (core.step)               {base:7.1f} us")
        print(f"a queued stream task, no take               {task:7.1f} us  ({task / base:.2f} control cycles)")
        print(f"a queued stream task taking 3 empty readers {poll:7.1f} us  ({poll / base:.2f} control cycles)")
        for when, interval in (("while a stream runs", POLL_INTERVAL), ("while none does", IDLE_POLL_INTERVAL)):
            print(f"a take every {interval * 1e3:2.0f} ms ({when:19s}): {poll * 1e-3 / interval:.2f} us a 1 kHz cycle, "
                  f"{100 * poll * 1e-6 / interval:.2f} % of one core")
        inputs.destroy()
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


if __name__ == "__main__":
    main()
