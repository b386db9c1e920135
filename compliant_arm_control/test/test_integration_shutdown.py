"""SIGINT or SIGTERM at any moment stops every node with exit 0 and no traceback.

Each round starts one process of every node at once (limb_states flowing from a feeding limb_driver,
parameter updates flooding the nodes from the test node) and signals each after its own random delay
of 0 to 1.5 s, counted from the moment its stop handlers are installed: the first statement the suite
runs (before that the interpreter is still starting and no code of the suite can answer a signal).
So the signal lands during imports, node construction, mid-cycle or inside a parameter update.
Seeded: the same delays every run.
"""
from __future__ import annotations

import random
import signal
import subprocess
import threading
from pathlib import Path

import suite_processes

ROOT = Path(__file__).resolve().parents[2]
ROUNDS = 20
MAX_DELAY_S = 1.5
NODES = ("limb_driver", "wrench_estimator", "stiffness_controller", "stiffness_estimator", "recorder", "arm_markers",
         "arm_container")
OWN_FILES = {
    "limb_driver": ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml",
    "wrench_estimator": ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml",
    "stiffness_controller": ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml",
    "stiffness_estimator": ROOT / "compliant_arm_control" / "config" / "stiffness_estimator.yaml",
}
# (parameter, two values to alternate) that make each node run its set-parameters callback
UPDATES = {
    "limb_driver": ("environment.mode", ("clamped", "free")),
    "stiffness_controller": ("stiffness_ramp_time", (0.4, 0.5)),
    "stiffness_estimator": ("window_s", (3.0, 4.0)),
    "wrench_estimator": ("frame_id", ("arm_base", "arm_base")),  # read-only: refused by rclpy, answered
}
TRACEBACK_MARKS = ("Traceback", "RCLError", "Exception", "terminate called", "Segmentation fault")


class ParameterFlood:
    """Set a parameter of every node under test every 20 ms, not waiting for the answers."""

    def __init__(self, node):
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient

        self._clients = {name: AsyncParameterClient(node, name) for name in UPDATES}
        self._parameter = Parameter
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        i = 0
        while not self._stop.wait(0.02):
            for name, (param, values) in UPDATES.items():
                if self._clients[name].services_are_ready():
                    self._clients[name].set_parameters([self._parameter(param, value=values[i % 2])])
            i += 1

    def close(self):
        self._stop.set()
        self._thread.join(2.0)


def _start(launch, name: str, bag: Path):
    if name == "arm_markers":
        return launch("arm_markers")
    if name == "recorder":
        return launch("recorder", "-o", str(bag))
    if name == "arm_container":  # the composed loop, its nodes renamed so that they do not clash
        control = ("limb_driver", "stiffness_controller", "wrench_estimator")
        args = [a for n in control for a in ("-r", f"{n}:__node:=composed_{n}")]
        files = [suite_processes.SHARED_ARM_PARAMS, *(OWN_FILES[n] for n in control)]
        return launch("arm_container", *control, "--ros-args", *args,
                      *(a for f in files for a in ("--params-file", str(f))), ros_args=False)
    return launch(name, param_files=[OWN_FILES[name]])


def _signal_after_start(proc, delay: float, sig: int) -> None:
    assert suite_processes.wait_until(lambda: suite_processes.stop_handlers_installed(proc.popen.pid), 20.0, interval=0.002)
    threading.Event().wait(delay)
    proc.popen.send_signal(sig)


def _exit_code(proc, timeout: float = 20.0) -> int | str:
    try:
        return proc.popen.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.popen.kill()
        proc.popen.wait()
        return f"none: still running {timeout} s after the signal (killed)"


def test_a_signal_at_any_moment_exits_0_without_a_traceback(launch, ros_node, tmp_path):
    rng = random.Random(20261218)
    launch("limb_driver", name="feeder", param_files=[OWN_FILES["limb_driver"]])  # limb_states for all
    flood = ParameterFlood(ros_node.node)
    failures = []
    try:
        for round_ in range(ROUNDS):
            procs = {name: _start(launch, name, tmp_path / f"bag_{round_}") for name in NODES}
            plan = {name: (rng.uniform(0.0, MAX_DELAY_S), rng.choice((signal.SIGINT, signal.SIGTERM)))
                    for name in NODES}
            threads = [threading.Thread(target=_signal_after_start, args=(procs[n], *plan[n])) for n in NODES]
            for t in threads:
                t.start()
            for t in threads:
                t.join(30.0)
            for name, proc in procs.items():
                code = _exit_code(proc)
                text = proc.output()
                marks = [m for m in TRACEBACK_MARKS if m in text]
                if code != 0 or marks:
                    delay, sig = plan[name]
                    failures.append(f"round {round_} {name}: {signal.Signals(sig).name} after {delay:.3f} s "
                                    f"-> exit {code}, {marks}:\n{text[-1500:]}")
    finally:
        flood.close()
    assert not failures, "\n".join(failures[:5]) + f"\n({len(failures)} of {ROUNDS * len(NODES)} failed)"
