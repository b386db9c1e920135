"""Controller-thread cost of one streamed message (target_pose, target_wrench, stiffness_command) against
one control cycle, in the same run.

    python benchmarks/bench_stream_validation.py
Each streamed message is validated where it arrives, in the controller's executor thread, between two
limb-state samples: this is how long it holds the 1 kHz loop up. target_pose / target_wrench: the core's
request_target_* (the parameters' validation plus the stroke and singularity checks); stiffness_command:
the core's request_update of a new K, which the node's parameter callback runs, and the node's two stages
(prevalidate, then request_update committing its verdict). rclpy's set_parameters_atomically around the
callback adds about 50 us in a hot loop and about 300 us in the running node, where every call costs three
to five times what it does in this hot loop (docs/stream_cost.md). The baseline is one
control cycle (core.step) at a pose off home. Every streamed value is new (a pose along a circle, a wrench
and a K that vary), so no cache of the checks flatters the figure; then the same with a Cartesian damping D
in force, which each target re-checks where the arm will hold (docs/damping.md). Last, reading one
stiffness_command's bytes: rclpy's deserialize_message against stream_cdr's plain reader (the node's).
"""

from __future__ import annotations

import math
import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stream_cdr import read_stiffness_command

CALLS = 400
# Within what the limbs deliver passively at 0.8 x the motors-still K (about a quarter of the limit there)
DAMPING = np.diag([2.0, 2.0, 0.05])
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


def _core(config, K0, damping):
    extra = {"cartesian_damping": np.ravel(DAMPING).tolist()} if damping else {}
    return StiffnessControllerCore(config, {"cartesian_stiffness": K0.tolist(), "mode": "force", **extra})


def main(argv: list[str] | None = None) -> None:
    config = ArmConfig.default()
    home = [float(v) for v in config.geometry.home_pose]
    K0 = np.array(default_parameters(config)["cartesian_stiffness"]) * 0.8
    lengths = [float(v) for v in inverse_kinematics(config.geometry, [home[0] + 1e-4, home[1], 0.0])]
    stamps = iter(range(1, 10**9))  # streamed stamps only go forward
    for damping in (False, True):
        core = _core(config, K0, damping)
        clock = iter(range(10**9))

        def cycle(i, core=core, clock=clock):
            t = next(clock) * 1e-3
            core.step(lengths, (0.0, 0.0, 0.0), int(t * 1e9), t)

        def angle(i):
            return 2.0 * math.pi * (next(stamps) % 7919) / 7919.0  # a new value every message

        def target_pose(i, core=core):
            a = angle(i)
            core.request_target_pose("arm_base", (home[0] + 2e-3 * math.sin(a), home[1] + 1e-3 * math.cos(a), 0.0),
                                     (0.0, 0.0, 0.005 * math.sin(a), 1.0), next(stamps))

        def target_wrench(i, core=core):
            a = angle(i)
            core.request_target_wrench("arm_base", (math.sin(a), 0.5 * math.cos(a), 0.0), (0.0, 0.0, 0.02 * math.sin(a)),
                                       next(stamps))

        def stiffness(i, core=core):
            core.request_update({"cartesian_stiffness": (K0 * (1.0 - 0.1 * abs(math.sin(angle(i))))).tolist()}, 0.0)

        def stiffness_stages(i, core=core):  # the node's two stages: the verdict, then its commit
            changes = {"cartesian_stiffness": (K0 * (1.0 - 0.1 * abs(math.sin(angle(i))))).tolist()}
            core.prevalidate(changes)
            core.request_update(changes, 0.0)

        def steady_pose(i, core=core):  # a steady stream: the target in force, repeated
            core.request_target_pose("arm_base", (home[0], home[1], 0.0), (0.0, 0.0, 0.0, 1.0), next(stamps))

        print("with D = " + str(np.diag(DAMPING).tolist()) + " (SI) in force" if damping else "without damping")
        base = _best_per_call(cycle)
        print(f"  one control cycle (core.step)   {base:7.1f} us")
        for name, run in (("target_pose", target_pose), ("target_wrench", target_wrench),
                          ("stiffness_command", stiffness), ("stiffness_command, 2 stages", stiffness_stages)):
            cost = _best_per_call(run)
            print(f"  one {name:21s} message  {cost:7.1f} us  ({cost / base:.1f} control cycles)")
        core.request_target_pose("arm_base", (home[0], home[1], 0.0), (0.0, 0.0, 0.0, 1.0), next(stamps))
        cost = _best_per_call(steady_pose)
        print(f"  one {'repeated target_pose':21s} message  {cost:7.1f} us  ({cost / base:.1f} control cycles)")
        refused = sum(c.refused for c in core.streams.values())
        assert refused == 0, f"{refused} benchmark messages were refused: {[c.last_refusal for c in core.streams.values()]}"
    _reading(K0)


def _reading(K0) -> None:
    """One stiffness_command's bytes read: by rclpy (a Python message) and by stream_cdr (plain floats)."""
    from rclpy.serialization import deserialize_message, serialize_message

    from compliant_arm_msgs.msg import CartesianStiffness

    msg = CartesianStiffness(stiffness=K0.ravel().tolist())
    msg.header.frame_id = "arm_base"
    data = serialize_message(msg)
    print("reading one stiffness_command's bytes")
    for name, read in (("rclpy deserialize_message", lambda i: deserialize_message(data, CartesianStiffness)),
                       ("stream_cdr (the node's)", lambda i: read_stiffness_command(data))):
        print(f"  {name:27s} {_best_per_call(read):7.1f} us")


if __name__ == "__main__":
    main()
