"""stiffness_estimator's CPU per limb_states sample without DDS: one sample at a time against the batch path.

    python benchmarks/bench_estimator_samples.py [--passes 3]
(with the workspace environment; no ROS graph is used).

Ten seconds of raw limb_states near the home pose (JointStateEncoder, the driver's encoding) are handed
over in takes of 100, as the estimator's 10 Hz timer takes them. CPU time per sample, best of --passes:
- floor: the takes only (every message's bytes looked at);
- one_at_a_time: JointStateDecoder + PoseWrenchEstimator.from_limb_state (InputDrops) + SampleWindow.add,
  the node's path before limb_state_batch;
- batch: LimbStateBatch.samples + SampleWindow.add_many (the node's path).
Then one fit of the default 4 s window (fit_stiffness, damping term on) on still and on moving samples.
Prints the machine's load average beside the figures (compare within one run only).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.joint_state_cdr import JointStateDecoder, JointStateEncoder
from compliant_arm_control.kinematics import ForwardKinematics
from compliant_arm_control.limb_state_batch import LimbStateBatch
from compliant_arm_control.online_estimator import SampleWindow, fit_stiffness
from compliant_arm_control.pose_wrench import PoseWrenchEstimator
from compliant_arm_control.ros.drops import InputDrops

CONFIG = ArmConfig.default()
SAMPLES = 10_000
TAKE = 100
BASE_NS = 1_797_000_000_000_000_000


def limb_states() -> list[bytes]:
    fk, home = ForwardKinematics(CONFIG.geometry), CONFIG.geometry.home_pose
    encode = JointStateEncoder(("limb_1", "limb_2", "limb_3"), "", (3, 3, 3))
    out = []
    for k in range(SAMPLES):
        w = 2 * math.pi * k * 1e-3
        lengths = fk.lengths(home[0] + 5e-3 * math.sin(0.3 * w), home[1] + 5e-3 * math.sin(0.5 * w + 1),
                             home[2] + 0.02 * math.sin(0.7 * w + 2))
        out.append(encode(BASE_NS + k * 1_000_000, lengths, (0.0, 0.0, 0.0),
                          (1.0 + 0.5 * math.sin(0.3 * w), -2.0, 0.5 * math.cos(0.5 * w))))
    return out


def floor(takes) -> None:
    n = 0
    for take in takes:
        for data in take:
            n += len(data) > 0


def one_at_a_time(takes) -> None:
    estimator, decode, drops, window = PoseWrenchEstimator(CONFIG), JointStateDecoder(), InputDrops(), SampleWindow()

    def check(s):
        return estimator.from_limb_state(s.name, s.position, s.effort)

    for take in takes:
        for data in take:
            accepted = drops.accept(data, decode, check)
            if accepted is not None:
                sample, (pose, wrench) = accepted
                window.add(sample.stamp_ns * 1e-9, pose, wrench)


def batch(takes) -> None:
    columns, window = LimbStateBatch(CONFIG), SampleWindow()
    for take in takes:
        window.add_many(*columns.samples(take, lambda data: None))


def _best(run, *args, passes: int) -> float:
    best = math.inf
    for _ in range(passes):
        start = time.process_time()
        run(*args)
        best = min(best, time.process_time() - start)
    return best


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--passes", type=int, default=3)
    args = parser.parse_args(argv)
    data = limb_states()
    takes = [data[i:i + TAKE] for i in range(0, SAMPLES, TAKE)]
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; {SAMPLES} samples in takes of {TAKE}, best of {args.passes}")
    for run in (floor, one_at_a_time, batch):
        us = 1e6 * _best(run, takes, passes=args.passes) / SAMPLES
        print(f"{run.__name__:<14} {us:6.2f} µs CPU per sample = {us / 10:5.2f} % of a core at 1 kHz", flush=True)
    columns, window = LimbStateBatch(CONFIG), SampleWindow()
    window.add_many(*columns.samples(data[-4000:], lambda d: None))
    t, X, W = window.window(window.latest_time(), 4.0)
    still = np.tile(X[:1], (len(X), 1)) + 1e-7 * np.arange(len(X))[:, None]
    for label, poses in (("moving", X), ("still", still)):
        ms = 1e3 * _best(lambda p: fit_stiffness(t, p, W, (1e-3,) * 3, 50, True), poses, passes=args.passes)
        print(f"fit, {label:<7} {ms:6.2f} ms CPU per fit of {len(t)} samples = {ms:5.2f} % of a core at 10 Hz")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
