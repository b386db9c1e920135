"""The live estimate's published standard errors against the spread of its published estimates.

limb_driver (simulated operator moving the arm), wrench_estimator, stiffness_controller (Table 1
experiment 1's K, the 1 kHz loop real-time as in the live-estimate test) and stiffness_estimator as
separate processes. Once the estimator has SPREAD_WINDOWS disjoint windows of operator motion behind it,
the stiffness_estimate messages over several more disjoint windows are judged: the RMS of the stderr
they claim must be within a factor 2 either way of the spread of the K published under the motion
(those windows and the history their claims come from), for every entry.
"""
from __future__ import annotations

import threading
import time

import numpy as np

from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.estimate_spread import SPREAD_WINDOWS

K1 = TABLE1[0].desired
WINDOW = 4.0  # [s] stiffness_estimator's default window_s
JUDGED_WINDOWS = 6  # disjoint windows of estimates judged, after the history is full
FADE_IN = 0.7  # [s] the operator's 0.5 s fade-in and some
FACTOR = 2.0


class Estimates:
    def __init__(self, node):
        from compliant_arm_msgs.msg import StiffnessEstimate

        self.lock = threading.Lock()
        self.messages: list = []
        node.create_subscription(StiffnessEstimate, "stiffness_estimate", self._keep, 100)

    def _keep(self, msg) -> None:
        with self.lock:
            self.messages.append(msg)

    def valid_from(self, t_ns: int) -> list:
        with self.lock:
            return [m for m in self.messages if m.valid and _ns(m.window_start) >= t_ns]


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_published_stderr_is_within_a_factor_two_of_the_spread_of_published_estimates(live_estimate_arm, ros_node):
    processes = live_estimate_arm
    estimates = Estimates(ros_node.node)
    assert ros_node.wait_for(lambda: bool(estimates.messages), 40.0), [(p.name, p.alive()) for p in processes]
    clients = ros_node.parameter_clients("stiffness_controller", "limb_driver")
    ros_node.set_parameter(clients["stiffness_controller"], "cartesian_stiffness", [float(v) for v in K1.ravel()])
    ros_node.set_parameter(clients["limb_driver"], "environment.mode", "operator")
    # the estimates' history of motion is still filling for SPREAD_WINDOWS windows: claims judged after it
    # (limb_states, hence the windows, are stamped with the wall clock)
    motion_from = time.time_ns() + int(FADE_IN * 1e9)
    judged_from = motion_from + int(SPREAD_WINDOWS * WINDOW * 1e9)
    span = int(JUDGED_WINDOWS * WINDOW * 1e9)

    def between(start):
        return [m for m in estimates.valid_from(start) if _ns(m.window_end) <= judged_from + span + WINDOW * 1e9]

    done = ros_node.wait_for(
        lambda: any(_ns(m.window_start) > judged_from + span for m in estimates.valid_from(judged_from)),
        FADE_IN + (SPREAD_WINDOWS + JUDGED_WINDOWS + 1) * WINDOW * 2.0)
    assert done, f"no estimate {JUDGED_WINDOWS} windows into the judged span: {estimates.messages[-1].message!r}"
    # claims of the judged span against the spread of every estimate from the oldest window their spreads
    # use on (a stall of a loaded machine then counts in both; the first window of motion is not one)
    messages, repeats = between(judged_from), between(judged_from - int((SPREAD_WINDOWS - 1) * WINDOW * 1e9))
    disjoint = _disjoint(messages)
    assert len(disjoint) >= JUDGED_WINDOWS, f"{len(disjoint)} disjoint windows among {len(messages)} estimates"
    K = np.array([np.reshape(m.stiffness, (3, 3)) for m in repeats])
    claimed = np.array([np.reshape(m.stderr, (3, 3)) for m in messages])
    spread = np.std(K, axis=0, ddof=1)
    ratio = np.sqrt(np.mean(claimed**2, axis=0)) / spread
    d = np.sqrt(np.diag(K1))
    print(f"{len(repeats)} estimates, {len(messages)} judged over {len(disjoint)} disjoint windows; claimed / spread:\n{np.round(ratio, 2)}\n"
          f"spread / sqrt(K_ii K_jj):\n{np.round(spread / np.outer(d, d), 4)}\n"
          f"median K - K1 (same scale):\n{np.round((np.median(K, axis=0) - K1) / np.outer(d, d), 4)}")
    assert np.all((ratio > 1 / FACTOR) & (ratio < FACTOR)), (np.round(ratio, 2), spread)
    assert all(p.alive() for p in processes)


def _disjoint(messages: list) -> list:
    """The estimates of disjoint windows, oldest first, each the first to start after the last one ended."""
    picked, after = [], -1
    for m in messages:
        if _ns(m.window_start) > after:
            picked.append(m)
            after = _ns(m.window_end)
    return picked
