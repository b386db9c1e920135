"""Cost of Cartesian damping in the controller: the 1 kHz cycle with and without D, and an update's check.

    python benchmarks/bench_damping.py
StiffnessControllerCore.step at Table 1 experiment 1's K with D = 0 (K only) and with D in force
(the velocity filter and one 3x3 matrix-vector product more), the damping term alone, and
request_update of K with and without D (the check sweeps the limbs' impedance over 300 frequencies),
a streamed target_pose with and without D (with D it re-checks D at the target and moves c there), and
the cycle while such a target's c is ramped in (rows interpolated each cycle, as during K's ramp).
Baseline measured in the same run: one 3x3 np.linalg.solve.
"""

from __future__ import annotations

import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.impedance import DampingTerm
from compliant_arm_control.kinematics import inverse_kinematics

CYCLES = 5000
REPEATS = 5
K = np.diag([175.0, 350.0, 22.6]).ravel().tolist()
D = np.diag([10.0, 10.0, 1.0]).ravel().tolist()


def _best_per_call(run, count: int) -> float:
    """Fastest of REPEATS passes of `run(i)` for i < count, in microseconds per call."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for i in range(count):
            run(i)
        best = min(best, time.perf_counter() - start)
    return best / count * 1e6


def _cycle(core, samples):
    state = {"k": 0}

    def run(i):
        state["k"] += 1
        k = state["k"]
        core.step(samples[i], (0.0, 0.0, 0.0), k * 1_000_000, k * 1e-3)

    return run


def main() -> None:
    config = ArmConfig.default()
    l_home = inverse_kinematics(config.geometry, config.geometry.home_pose)
    rng = np.random.default_rng(0)
    samples = [tuple((l_home + rng.normal(scale=2e-4, size=3)).tolist()) for _ in range(CYCLES)]
    k_only = StiffnessControllerCore(config, {"cartesian_stiffness": K, "stiffness_ramp_time": 0.0})
    damped = StiffnessControllerCore(config, {"cartesian_stiffness": K, "cartesian_damping": D,
                                              "stiffness_ramp_time": 0.0})
    plain_run, damped_run = _cycle(k_only, samples), _cycle(damped, samples)
    plain_us = damped_us = float("inf")
    for _ in range(3):  # interleaved, so both see the same machine load; best of all passes
        plain_us = min(plain_us, _best_per_call(plain_run, CYCLES))
        damped_us = min(damped_us, _best_per_call(damped_run, CYCLES))
    term = DampingTerm(config.limbs.spring_stiffness)
    term.set_joint_damping(np.eye(3) * 10.0)
    term_us = _best_per_call(lambda i: term.update(samples[i], 1e-3), CYCLES)
    updates = [np.diag([175.0 + i % 7, 350.0, 22.6]).ravel().tolist() for i in range(200)]
    update_k = _best_per_call(lambda i: k_only.request_update({"cartesian_stiffness": updates[i]}, 0.0), 200)
    update_kd = _best_per_call(lambda i: damped.request_update({"cartesian_stiffness": updates[i]}, 0.0), 200)
    home = config.geometry.home_pose
    stamps = iter(range(1, 10**9))

    def pose_stream(core):
        return lambda i: core.request_target_pose("arm_base", (home[0] + 1e-3 * (i % 2), home[1], 0.0),
                                                  (0.0, 0.0, 0.0, 1.0), next(stamps))

    stream_k, stream_kd = _best_per_call(pose_stream(k_only), 200), _best_per_call(pose_stream(damped), 200)
    ramping = StiffnessControllerCore(config, {"cartesian_stiffness": K, "cartesian_damping": D,
                                               "stiffness_ramp_time": 0.0})
    ramping.request_update({"stiffness_ramp_time": 30.0}, 0.0)  # the longest: 25 s of cycles below; K steady
    ramping.request_target_pose("arm_base", (home[0] + 1e-3, home[1], 0.0), (0.0, 0.0, 0.0, 1.0), 1)
    ramping_us = _best_per_call(_cycle(ramping, samples), CYCLES)
    A = np.array([[0.0, -0.7071, 0.0], [1.0, 0.7071, 1.0], [0.254, -0.1796, -0.254]])
    rhs = [np.array(s) for s in samples]
    baseline = _best_per_call(lambda i: np.linalg.solve(A, rhs[i]), CYCLES)
    print(f"core.step, K only (D = 0):             {plain_us:8.2f} us/cycle")
    print(f"core.step, D in force:                 {damped_us:8.2f} us/cycle  (+{damped_us - plain_us:.2f})")
    print(f"damping term alone (filter + 3x3 mv):  {term_us:8.2f} us/call")
    print(f"baseline: one np.linalg.solve of 3x3:  {baseline:8.2f} us/call")
    print(f"request_update of K, D = 0:            {update_k:8.0f} us")
    print(f"request_update of K, D in force:       {update_kd:8.0f} us  (the damping check: +{update_kd - update_k:.0f})")
    print(f"target_pose message, D = 0:            {stream_k:8.0f} us")
    print(f"target_pose message, D in force:       {stream_kd:8.0f} us  (the damping check: +{stream_kd - stream_k:.0f})")
    print(f"core.step, D's c ramping to a target:  {ramping_us:8.2f} us/cycle  (+{ramping_us - damped_us:.2f} over D steady)")


if __name__ == "__main__":
    main()
