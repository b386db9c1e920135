"""Doing the soak's faults (soak_faults.py says which and when) to the running suite.

A FaultRunner holds the suite's processes by name with the ProcessSpec each was started from, so a
killed one restarts as it was started (the recorder into a new bag). Each fault returns a
soak_faults.FaultEvent with wall-clock start and end; what the fault did (updates accepted and
refused, messages sent, the controller's drop counter before and after) goes into its details.
"""
from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable
from pathlib import Path

from soak_faults import FLOOD_S, MALFORMED_COUNT, PAUSE_S, Fault, FaultEvent

import suite_processes

RESTART_TIMEOUT_S = 60.0
FLOOD_IN_FLIGHT = 20  # parameter requests outstanding during the flood


def malformed_limb_state(i: int):
    """The i-th of a cycle of malformed limb_states (stamp 0 s + i ns: outside any soak window)."""
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.header.stamp.nanosec = i
    good = ["limb_1", "limb_2", "limb_3"]
    kind = i % 6
    msg.name = ["a", "b", "c"] if kind == 0 else good
    if kind == 1:
        msg.position, msg.velocity, msg.effort = [math.nan, 4.0, 4.0], [0.0] * 3, [0.0] * 3
    elif kind == 2:
        msg.position, msg.velocity, msg.effort = [4.0] * 3, [0.0] * 3, [math.inf, 0.0, 0.0]
    elif kind == 3:
        msg.position, msg.velocity, msg.effort = [4.0, 4.0], [0.0], []
    elif kind == 4:
        msg.position, msg.velocity, msg.effort = [-1.0, 1e9, 0.0], [0.0] * 3, [1e12, 0.0, 0.0]
    elif kind == 5:
        msg.name = []
    return msg


class FaultRunner:
    """Faults on a running suite. `processes`: name -> (ProcessSpec or None for the recorder, SuiteProcess);
    `restart_recorder(n)` starts the n-th recorder (into its own bag) and returns it; `restore(nodes)`
    gives restarted nodes their runtime state back (operator mode, the K in force); `node` is an
    rclpy node of this process (the malformed messages' publisher); `client` sets parameters;
    `controller_drops()` reads the controller's dropped-input counter from /diagnostics."""

    def __init__(self, group: suite_processes.ProcessGroup, processes: dict, node, client,
                 restart_recorder: Callable, restore: Callable, controller_drops: Callable, say: Callable):
        self.group, self.processes, self.node, self.client = group, processes, node, client
        self.restart_recorder, self.restore, self.controller_drops, self.say = (
            restart_recorder, restore, controller_drops, say)
        self.recorders = 1
        self.restarted: list[str] = []

    def nodes_of(self, name: str) -> tuple[str, ...]:
        spec, _proc = self.processes[name]
        return spec.nodes if spec is not None else ()

    def run(self, fault: Fault, current_k: list[float]) -> FaultEvent:
        self.say(f"fault: {fault.label}")
        do = {"pause": self._pause, "malformed": self._malformed, "flood": self._flood, "kill": self._kill}
        return do[fault.kind](fault, current_k)

    def _pause(self, fault: Fault, _k) -> FaultEvent:
        pid = self.processes[fault.target][1].popen.pid
        start = time.time_ns()
        os.kill(pid, signal.SIGSTOP)
        time.sleep(PAUSE_S)
        os.kill(pid, signal.SIGCONT)
        end = time.time_ns()
        return FaultEvent(fault, start, end, self.nodes_of(fault.target), {"paused_s": (end - start) * 1e-9})

    def _malformed(self, fault: Fault, _k) -> FaultEvent:
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        pub = self.node.create_publisher(JointState, "limb_states",
                                         QoSProfile(depth=MALFORMED_COUNT, reliability=ReliabilityPolicy.RELIABLE))
        messages = [malformed_limb_state(i) for i in range(MALFORMED_COUNT)]
        suite_processes.wait_until(lambda: pub.get_subscription_count() > 0, 5.0)
        before = self.controller_drops()
        start = time.time_ns()
        for i, msg in enumerate(messages):  # one a millisecond, beside the driver's own
            pub.publish(msg)
            time.sleep(max(0.0, start * 1e-9 + (i + 1) * 1e-3 - time.time()))
        end = time.time_ns()
        time.sleep(2.5)  # the controller's next /diagnostics (every second) counts them
        after = self.controller_drops()
        self.node.destroy_publisher(pub)
        return FaultEvent(fault, start, end, self.nodes_of(fault.target),
                          {"sent": MALFORMED_COUNT, "controller_dropped": None if None in (before, after)
                           else after - before})

    def _flood(self, fault: Fault, k: list[float]) -> FaultEvent:
        """cartesian_stiffness for FLOOD_S, FLOOD_IN_FLIGHT requests outstanding at any time: the K in
        force and 1 % above it in turn, every fourth request a negative stiffness, which must be refused."""
        from rclpy.parameter import Parameter

        client = self.client.clients["stiffness_controller"]
        counts = {"sent": 0, "accepted": 0, "refused": 0, "unanswered": 0, "unexpected": []}
        pending: list = []
        start = time.time_ns()

        def send(i: int) -> None:
            bad = i % 4 == 3
            value = [-v for v in k] if bad else [v * (1.01 if i % 2 else 1.0) for v in k]
            pending.append((client.set_parameters([Parameter("cartesian_stiffness", value=value)]), bad, i))

        def collect() -> None:
            for item in [p for p in pending if p[0].done()]:
                pending.remove(item)
                future, bad, i = item
                result = future.result().results[0]
                counts["accepted" if result.successful else "refused"] += 1
                if result.successful == bad:
                    counts["unexpected"].append(f"request {i} ({'invalid' if bad else 'valid'}): {result.reason}")

        while time.time_ns() - start < FLOOD_S * 1e9:
            while len(pending) < FLOOD_IN_FLIGHT:
                send(counts["sent"])
                counts["sent"] += 1
            self.client.executor.spin_once(timeout_sec=0.005)
            collect()
        end = time.time_ns()
        drain = time.monotonic() + 5.0
        while pending and time.monotonic() < drain:
            self.client.executor.spin_once(timeout_sec=0.01)
            collect()
        counts["unanswered"] = len(pending)
        counts["answered_per_s"] = (counts["accepted"] + counts["refused"]) / ((end - start) * 1e-9)
        self.client.set_parameter("stiffness_controller", "cartesian_stiffness", k)
        return FaultEvent(fault, start, end, self.nodes_of(fault.target), counts)

    def _kill(self, fault: Fault, _k) -> FaultEvent:
        spec, proc = self.processes[fault.target]
        start = time.time_ns()
        proc.popen.send_signal(signal.SIGKILL)
        proc.popen.wait(10.0)
        end = time.time_ns()
        if spec is None:
            self.recorders += 1
            new = self.restart_recorder(self.recorders)
        else:
            new = self.group.start_process(spec)
        self.processes[fault.target] = (spec, new)
        self.restarted.append(fault.target)
        details = {"exit": proc.popen.returncode, "new_pid": new.popen.pid}
        if spec is not None:
            details["restored"] = self.restore(spec.nodes, RESTART_TIMEOUT_S)
        return FaultEvent(fault, start, end, self.nodes_of(fault.target), details)


def recorder_bag(bag: Path, n: int) -> Path:
    """Where the n-th recorder of a run writes: the bag, then bag_2, bag_3, … (a recorder does not
    write into a bag it did not start)."""
    return bag if n == 1 else bag.with_name(f"{bag.name}_{n}")
