"""Per-cycle cost of the stiffness control math (FK + B + k + r_des) against one 3x3 np.linalg.solve.

    python benchmarks/bench_control_math.py
The controller runs this math once per limb-state sample (1 kHz on the hardware); the baseline is the
cheapest numpy linear-algebra call a cycle could make, measured in the same run. Also the whole
per-sample step of the controller core (the law plus the K ramp, the blend, the sample clock and the
stroke and speed clamps): what the node's limb_states callback costs besides decoding and publishing.
"""

from __future__ import annotations

import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.kinematics import forward_kinematics, inverse_kinematics
from compliant_arm_control.stiffness import actuator_setpoints, joint_stiffness
from compliant_arm_control.stiffness_law import StiffnessLaw
from compliant_arm_control.transmission import force_transmission_matrix

CYCLES = 5000
REPEATS = 5


def _best_per_call(run, inputs) -> float:
    """Fastest of REPEATS passes over inputs, in microseconds per call."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for item in inputs:
            run(item)
        best = min(best, time.perf_counter() - start)
    return best / len(inputs) * 1e6


def main() -> None:
    config = ArmConfig.default()
    geometry = config.geometry
    l_home = inverse_kinematics(geometry, geometry.home_pose)
    rng = np.random.default_rng(0)
    lengths = [tuple(l_home + rng.normal(scale=0.005, size=3)) for _ in range(CYCLES)]
    # Table 1 experiment 2 of the paper, SI, row-major
    K = [525.0, 175.0, 22.2, 175.0, 1751.0, 111.0, 22.2, 111.0, 113.0]
    f_des = (0.0, 0.0, 0.0)
    home = tuple(l_home.tolist())
    law = StiffnessLaw(config)

    ours = _best_per_call(lambda lens: law.setpoints(lens, K, f_des, home), lengths)

    K_array = np.array(K).reshape(3, 3)
    kact, d = config.limbs.spring_stiffness, config.limbs.free_length

    def numpy_cycle(lens):
        pose = forward_kinematics(geometry, lens)
        B = force_transmission_matrix(geometry, pose)
        return actuator_setpoints(joint_stiffness(B, K_array), lens, kact, d, f_des, l_home)

    pipeline = _best_per_call(numpy_cycle, lengths[: CYCLES // 5])

    core = StiffnessControllerCore(config, {"cartesian_stiffness": K})
    stamp = iter(range(10**9))  # limb states 1 ms apart, across every pass
    zero = (0.0, 0.0, 0.0)

    def core_step(lens):
        n = next(stamp)
        return core.step(lens, zero, n * 1_000_000, n * 1e-3)

    step = _best_per_call(core_step, lengths)

    A = force_transmission_matrix(geometry, geometry.home_pose)
    rhs = [np.array(item) for item in lengths]
    baseline = _best_per_call(lambda b: np.linalg.solve(A, b), rhs)

    print(f"StiffnessLaw.setpoints (FK + B + k + r_des, plain floats): {ours:8.2f} us/cycle")
    print(f"same math through the numpy API functions:                 {pipeline:8.2f} us/cycle")
    print(f"StiffnessControllerCore.step (law + ramp, blend, clamps):   {step:8.2f} us/cycle")
    print(f"baseline: one np.linalg.solve of a 3x3:                    {baseline:8.2f} us/call")
    print(f"ratio ours / baseline: {ours / baseline:.2f}   numpy pipeline / baseline: {pipeline / baseline:.2f}   "
          f"core step / baseline: {step / baseline:.2f}")
    print(f"budget at 1 kHz: {ours / 1000.0:.1%} of a 1 ms cycle")


if __name__ == "__main__":
    main()
