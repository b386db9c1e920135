"""Controller-thread cost of one streamed message (target_pose, target_wrench, stiffness_command) against
one control cycle, in the same run.

    python benchmarks/bench_stream_validation.py
Each streamed message is validated where it arrives, in the controller's executor thread, between two
limb-state samples: this is how long it holds the 1 kHz loop up. target_pose / target_wrench: the core's
request_target_* (the parameters' validation plus the stroke and singularity checks); stiffness_command:
the core's request_update of a new K, which the node's parameter callback runs (the rclpy parameter
machinery around it adds about a third, measured by bench_control_latency --stream). The baseline is one
control cycle (core.step) at a pose off home.
"""

from __future__ import annotations

import math
import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.kinematics import inverse_kinematics

CALLS = 400
REPEATS = 5


def _best_per_call(run) -> float:
    """Fastest of REPEATS passes of CALLS calls, in microseconds per call."""
    best = math.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        for i in range(CALLS):
            run(i)
        best = min(best, time.perf_counter() - start)
    return best / CALLS * 1e6


def main(argv: list[str] | None = None) -> None:
    config = ArmConfig.default()
    home = [float(v) for v in config.geometry.home_pose]
    K0 = np.array(default_parameters(config)["cartesian_stiffness"]) * 0.8
    core = StiffnessControllerCore(config, {"cartesian_stiffness": K0.tolist(), "mode": "force"})
    lengths = [float(v) for v in inverse_kinematics(config.geometry, [home[0] + 1e-4, home[1], 0.0])]
    clock = iter(range(10**9))
    stamps = iter(range(1, 10**9))  # streamed stamps only go forward

    def cycle(i):
        t = next(clock) * 1e-3
        core.step(lengths, (0.0, 0.0, 0.0), int(t * 1e9), t)

    def target_pose(i):
        core.request_target_pose("arm_base", (home[0] + 1e-3 * (i % 2), home[1], 0.0), (0.0, 0.0, 0.0, 1.0), next(stamps))

    def target_wrench(i):
        core.request_target_wrench("arm_base", (1.0 * (i % 2), 0.0, 0.0), (0.0, 0.0, 0.0), next(stamps))

    def stiffness(i):
        core.request_update({"cartesian_stiffness": (K0 * (1.0 - 0.1 * (i % 2))).tolist()}, 0.0)

    def steady_pose(i):  # a steady stream: the target in force, repeated
        core.request_target_pose("arm_base", (home[0], home[1], 0.0), (0.0, 0.0, 0.0, 1.0), next(stamps))

    base = _best_per_call(cycle)
    print(f"one control cycle (core.step)   {base:7.1f} us")
    core.request_target_pose("arm_base", (home[0], home[1], 0.0), (0.0, 0.0, 0.0, 1.0), next(stamps))
    for name, run in (("target_pose", target_pose), ("target_wrench", target_wrench), ("stiffness_command", stiffness),
                      ("repeated target_pose", steady_pose)):
        cost = _best_per_call(run)
        print(f"one {name:21s} message  {cost:7.1f} us  ({cost / base:.1f} control cycles)")
    refused = sum(c.refused for c in core.streams.values())
    assert refused == 0, f"{refused} benchmark messages were refused: {[c.last_refusal for c in core.streams.values()]}"


if __name__ == "__main__":
    main()
