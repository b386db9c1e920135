"""Drive a running compliant arm from a script with ArmClient: stiffness, damping, equilibrium, force, state.

Start an arm first (here the simulated one; on a robot, its nodes), then run this against it:

    ./run limb_driver --ros-args --params-file compliant_arm_control/config/arm.yaml \
        --params-file compliant_arm_sim/config/limb_driver.yaml &
    ./run stiffness_controller --ros-args --params-file compliant_arm_control/config/arm.yaml \
        --params-file compliant_arm_control/config/stiffness_controller.yaml &
    . tools/env.sh && python examples/drive_arm.py [--namespace NS]

Prints what it does and what the arm reports; exits 1 with the reason if the arm refuses a command that
should be accepted.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from compliant_arm_control import ArmClient

# The paper's Table 1, experiment 1 (N/cm, N, N cm/rad there): diag(1.75, 3.50, 2260) -> SI
SOFT_K = np.diag([175.0, 350.0, 22.6])
# Cartesian damping beside it (N s/m, N s/m, N m s/rad): half of what the limbs can deliver passively there
# (docs/damping.md), so the equilibrium can move a few mm and keep it
SOFT_D = np.diag([5.0, 5.0, 0.5])


def fmt(values) -> str:
    return "(" + ", ".join(f"{v:+.5f}" for v in np.ravel(values)) + ")"


def require(reason: str | None, what: str) -> None:
    if reason is not None:
        sys.exit(f"{what} refused: {reason}")
    print(f"{what}: accepted")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--namespace", default="", help="namespace the arm's nodes run in")
    args = parser.parse_args(argv)
    with ArmClient(args.namespace) as arm:
        arm.wait_until_ready()
        state = arm.state()
        home = state.equilibrium_pose.copy()
        print(f"arm ready: mode {state.mode}, pose {fmt(state.pose)} (m, m, rad)")

        require(arm.set_stiffness(SOFT_K), "K = diag(175 N/m, 350 N/m, 22.6 N m/rad)")
        print(f"an impossible K (10x the springs) is refused: {arm.set_stiffness(10 * arm.state().target_stiffness)}")
        require(arm.set_damping(SOFT_D), "D = diag(5 N s/m, 5 N s/m, 0.5 N m s/rad)")
        print(f"too much damping (6x) is refused: {arm.set_damping(6 * SOFT_D)}")

        for corner in ([0.003, 0.0, 0.0], [0.003, 0.003, 0.0], [0.0, 0.003, 0.02], [0.0, 0.0, 0.0]):
            require(arm.move_equilibrium(home + corner, duration=0.5), f"equilibrium to {fmt(home + corner)}")
            time.sleep(1.0)
            print(f"  pose now {fmt(arm.state().pose)}")
        print(f"an unreachable target is refused: {arm.move_equilibrium(home + [0.0, 0.1, 0.0])}")

        require(arm.set_mode("force"), "force mode")
        W = np.array([0.0, -2.0, 0.0])
        require(arm.apply_wrench(W), f"limbs' wrench {fmt(W)} (N, N, N m)")
        time.sleep(1.5)
        moved = arm.state().pose - home
        print(f"  free arm moved {fmt(moved)}; K^-1 W = {fmt(np.linalg.solve(SOFT_K, W))}")
        require(arm.apply_wrench([0.0, 0.0, 0.0]), "wrench back to zero")
        time.sleep(1.0)
        require(arm.set_mode("cartesian_stiffness"), "cartesian_stiffness mode")
        require(arm.set_damping(np.zeros((3, 3))), "damping off")

        estimate = arm.live_estimate()
        print("live estimate: " + ("none (no stiffness_estimator running)" if estimate is None else
                                   f"valid={estimate.valid} K diag {fmt(np.diag(estimate.stiffness))} {estimate.message}"))
        final = arm.state()
        print(f"done: fault {final.fault!r}, stroke saturated {final.stroke_saturated}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
