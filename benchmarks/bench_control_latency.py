"""State-in -> setpoint-out latency of stiffness_controller against a bare relay node, separate and composed.

    python benchmarks/bench_control_latency.py [--layout separate|composed|both] [--samples N] [--block B]
                                               [--params-file FILE]
    python benchmarks/bench_control_latency.py --stream {stiffness_command,target_pose,target_wrench}
(inside tools/isolated.sh with the workspace environment; `make bench` does the default, both layouts).

A probe publishes limb_states at 1 kHz from an EventsExecutor timer, stamped with its monotonic clock,
and times each answer on the same clock (round trip). Blocks of B samples (50 ms) go alternately to
stiffness_controller (with its parameter file) and to a bare relay node under /relay that republishes
each limb_states message (raw) unchanged on actuator_setpoints, so both paths see the same machine load.
The probe is raw too (pre-encoded JointState out, the stamp read from the answer's bytes). The relay's
round trip is the floor; the controller's excess over it is the latency the controller adds. Also
reports the fraction of limb states answered.
- `--layout separate`: the installed stiffness_controller, the relay and the probe, a process each
  (floor: DDS between processes, two executors); target p99 < floor + 500 us.
- `--layout composed`: the probe, a StiffnessControllerNode and the relay as nodes of one process on one
  EventsExecutor, the way arm_container composes the loop (floor: in-process delivery, one executor);
  target p99 <= 1.2 x the floor.

`--stream TOPIC`: instead, whether a 100 Hz stream of TOPIC (stiffness_command, target_pose or
target_wrench) costs the controller's loop anything visible, in both layouts (or `--layout`): blocks
alternate between quiet and streaming, the probe publishing the same messages at the same ticks in both,
to TOPIC in the streaming blocks and to a decoy topic nobody reads in the quiet ones; the p50/p99 the
stream adds, their 95 % intervals from a paired block bootstrap and an A/A control (quiet vs quiet)
beside them, and a verdict line (stream_latency.py, stream_effect.py).
"""
from __future__ import annotations

import argparse
import bisect
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RATE_HZ = 1000.0
PATHS = ("controller", "relay")
NAMESPACES = {"controller": "/", "relay": "/relay"}
CONTROLLER_FILE = ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml"


def _qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    # = compliant_arm_control.ros.qos.limb_qos(): what limb_states / actuator_setpoints use
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


# ---- the probe's pieces, shared by every mode ------------------------------------------------------
class AnswerTimes:
    """Round trips [us] per path: each limb state sent is stamped with the monotonic clock, and an answer
    carrying that stamp (the controller and the relay both stamp their output with their input's) is timed
    on the same clock. Raw in and out, so the probe itself costs what a bare node costs."""

    def __init__(self, paths, config) -> None:
        from compliant_arm_control.joint_state_cdr import JointStateEncoder
        from compliant_arm_control.kinematics import inverse_kinematics

        self.home = [float(v) for v in inverse_kinematics(config.geometry, config.geometry.home_pose)]
        self.encode = JointStateEncoder(("limb_1", "limb_2", "limb_3"), lengths=(3, 3, 3))
        self.sent: dict[int, tuple[str, int]] = {}
        self.rtt: dict[str, list[float]] = {path: [] for path in paths}
        self.counts: dict[str, list[int]] = {path: [] for path in paths}  # the tick count of each answer
        self.stamps: dict[str, list[int]] = {path: [] for path in paths}  # the send time [ns] of each answer

    def limb_state(self, path: str, count: int) -> tuple[int, bytes]:
        """Limb state `count` for `path`: a slow wobble about home (0.5 mm, 1 Hz) with the spring forces of
        a small load, stamped now; (stamp [ns], bytes)."""
        home, w = self.home, 5e-4 * math.sin(2.0 * math.pi * count / RATE_HZ)
        stamp = time.monotonic_ns()
        self.sent[stamp] = (path, count)
        return stamp, self.encode(stamp, (home[0] + w, home[1] - w, home[2] + 0.5 * w), (0.0, 0.0, 0.0),
                                  (1751.0 * w, -1751.0 * w, 0.0))

    def on_answer(self, data: bytes) -> None:
        from compliant_arm_control.cdr import header_stamp_ns

        now = time.monotonic_ns()
        stamp = header_stamp_ns(data)
        sent = self.sent.pop(stamp, None)
        if sent is not None:  # (the controller's hold setpoints, between its blocks, are not answers)
            self.rtt[sent[0]].append((now - stamp) * 1e-3)
            self.counts[sent[0]].append(sent[1])
            self.stamps[sent[0]].append(stamp)


def drive_blocks(node, executor, paths, samples: int, block: int, send, discovered) -> float:
    """Once `discovered()`, call send(path, count) from a 1 kHz timer, `samples` times per path in
    alternating blocks of `block`; spin until done and half a second more (late answers). Returns the rate."""
    deadline = time.monotonic() + 30.0
    while not discovered():
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit("probe: its peers were not discovered in 30 s")
    settle = time.monotonic() + 0.5  # let every end finish matching
    while time.monotonic() < settle:
        executor.spin_once(timeout_sec=0.01)
    count = 0

    def tick():
        nonlocal count
        if count < 2 * samples:
            send(paths[(count // block) % 2], count)
            count += 1

    node.create_timer(1.0 / RATE_HZ, tick)
    start = time.monotonic()
    while count < 2 * samples:
        executor.spin_once(timeout_sec=0.01)
    elapsed = time.monotonic() - start
    drain = time.monotonic() + 0.5
    while time.monotonic() < drain:
        executor.spin_once(timeout_sec=0.01)
    return count / elapsed


def add_relay(node) -> None:
    """The bare relay: each limb_states message (raw) republished unchanged on actuator_setpoints."""
    from sensor_msgs.msg import JointState

    pub = node.create_publisher(JointState, "actuator_setpoints", _qos())
    node.create_subscription(JointState, "limb_states", pub.publish, _qos(), raw=True)


def add_probe(node, answers: AnswerTimes, paths) -> dict:
    """limb_states publishers and actuator_setpoints readers (raw) of each path; {path: publisher}."""
    from sensor_msgs.msg import JointState

    pubs = {}
    for path in paths:
        ns = NAMESPACES[path].rstrip("/")
        pubs[path] = node.create_publisher(JointState, f"{ns}/limb_states", _qos())
        node.create_subscription(JointState, f"{ns}/actuator_setpoints", answers.on_answer, _qos(), raw=True)
    return pubs


def _send_to(answers: AnswerTimes, pubs: dict):
    def send(path: str, count: int) -> None:
        pubs[path].publish(answers.limb_state(path, count)[1])
    return send


# ---- roles, each in its own process ----------------------------------------------------------------
def run_relay() -> None:
    """JointState in -> the same JointState out, nothing else (spin_once loop like the suite's nodes)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    rclpy.init()
    node = rclpy.create_node("relay", namespace=NAMESPACES["relay"])
    add_relay(node)
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def run_probe(samples: int, block: int) -> None:
    """Send `samples` limb states per path at 1 kHz in alternating blocks; print JSON round trips [us]."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from compliant_arm_control.arm_config import ArmConfig

    rclpy.init()
    node = rclpy.create_node("latency_probe")
    answers = AnswerTimes(PATHS, ArmConfig.default())
    pubs = add_probe(node, answers, PATHS)
    executor = EventsExecutor()
    executor.add_node(node)

    def discovered() -> bool:
        return all(p.get_subscription_count() >= 1 for p in pubs.values()) and all(
            node.count_publishers(f"{NAMESPACES[p].rstrip('/')}/actuator_setpoints") >= 1 for p in PATHS)

    rate = drive_blocks(node, executor, PATHS, samples, block, _send_to(answers, pubs), discovered)
    print(json.dumps({"sent": samples, "rate_hz": rate, "rtt_us": answers.rtt}))
    rclpy.try_shutdown()


class StatusCalls:
    """When the controller's status work ran in the composed probe: each call of its timer (a report, or
    the tick leaving it to a slack) and each report made in a cycle's slack, as (start, end) [ns] on the
    probe's clock. The wrapped callables are the ones the executor looks up at each call."""

    def __init__(self, controller) -> None:
        self.calls: dict[str, list[tuple[int, int]]] = {"timer": [], "slack": [], "diagnostics": []}
        for timer in controller.timers:
            timer.callback = self._wrap("timer", timer.callback)
        for kind, name in (("slack", "_report_in_slack"), ("diagnostics", "_publish_diagnostics")):
            if hasattr(controller, name):  # (a build without reports in the slack has no _report_in_slack)
                setattr(controller, name, self._wrap(kind, getattr(controller, name)))

    def _wrap(self, kind: str, callback):
        calls, clock = self.calls[kind], time.monotonic_ns

        def timed(*args):
            start = clock()
            try:
                return callback(*args)
            finally:
                calls.append((start, clock()))
        return timed


def run_composed_probe(samples: int, block: int, param_files: list[Path]) -> None:
    """The probe, stiffness_controller and the bare relay as nodes of this one process on one
    EventsExecutor, the way arm_container runs the loop (its GC freeze too); print JSON round trips [us],
    the send times of the answered limb states and the controller's status calls (StatusCalls). With
    COMPLIANT_ARM_CALLBACK_TRACE set, the three nodes' callbacks are traced as in the suite."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.ros import callback_trace
    from compliant_arm_control.ros.spin import freeze_gc

    args = ["bench_control_latency", "--ros-args"]
    for f in param_files:
        args += ["--params-file", str(f)]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    from compliant_arm_control.stiffness_controller_node import StiffnessControllerNode

    controller = StiffnessControllerNode()
    relay = rclpy.create_node("relay", namespace=NAMESPACES["relay"])
    add_relay(relay)
    node = rclpy.create_node("latency_probe")
    answers = AnswerTimes(PATHS, ArmConfig.default())
    pubs = add_probe(node, answers, PATHS)
    status = StatusCalls(controller)
    trace = callback_trace.install([controller, relay, node])  # off unless COMPLIANT_ARM_CALLBACK_TRACE is set
    executor = EventsExecutor()
    for n in (controller, relay, node):
        executor.add_node(n)
    freeze_gc()
    rate = drive_blocks(node, executor, PATHS, samples, block, _send_to(answers, pubs),
                        lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()))
    callback_trace.write(trace)
    print(json.dumps({"sent": samples, "rate_hz": rate, "rtt_us": answers.rtt, "stamps_ns": answers.stamps,
                      "status_ns": status.calls}))
    for n in (node, relay, controller):
        n.destroy_node()
    rclpy.try_shutdown()


# ---- the benchmark ---------------------------------------------------------------------------------
def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))]


def _path_stats(result: dict, paths) -> list[tuple[float, float]]:
    """Print each path's round-trip p50 / p99 and share answered; [(p50, p99), ...] in `paths` order."""
    stats = []
    for path in paths:
        rtt = result["rtt_us"][path]
        p50, p99 = _percentile(rtt, 50), _percentile(rtt, 99)
        print(f"{path:10s} round trip p50 {p50:6.0f} us  p99 {p99:6.0f} us  answered {100 * len(rtt) / result['sent']:.2f} %")
        stats.append((p50, p99))
    return stats


def _report(result: dict, block: int, layout: str) -> None:
    print(f"{layout}: {result['sent']} limb states per path at {result['rate_hz']:.0f} Hz, alternating blocks of "
          f"{block}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    (r50, r99), (c50, c99) = _path_stats(result, ("relay", "controller"))
    target = "p99 <= 1.2 x the in-process relay's" if layout == "composed" else "p99 < +500 us"
    print(f"added by the controller: p50 {c50 - r50:+.0f} us, p99 {c99 - r99:+.0f} us "
          f"(target: {target}, answered >= 99.9 %)")
    print(f"ratio controller / relay: p50 {c50 / r50:.2f}, p99 {c99 / r99:.2f}")
    if "status_ns" in result:
        _status_report(result)


REPORT_US = 20.0  # [us] a status call this long made the report (a tick leaving it to a slack takes a few)


def _status_report(result: dict) -> None:
    """Composed: what the controller's status work cost in place, and the round trips of the limb states
    that had a status call start between their send and their answer (the status in front of them)."""
    starts = []
    for kind, calls in result["status_ns"].items():
        if not calls:
            continue
        us = [(end - start) * 1e-3 for start, end in calls]
        reports = [u for u in us if u >= REPORT_US]
        print(f"status {kind:11s}: {len(us)} calls, mean {sum(us) / len(us):5.1f} us, p99 {_percentile(us, 99):5.0f} us, "
              f"max {max(us):5.0f} us; {len(reports)} of them >= {REPORT_US:.0f} us")
        if kind != "diagnostics":  # (inside a timer's or a slack's call)
            starts += [(start, kind) for start, end in calls if (end - start) * 1e-3 >= REPORT_US]
    starts.sort()
    behind, clear, kinds = [], [], {}
    for stamp, rtt in zip(result["stamps_ns"]["controller"], result["rtt_us"]["controller"], strict=True):
        k = bisect.bisect_left(starts, (stamp, ""))
        if k < len(starts) and starts[k][0] <= stamp + rtt * 1e3:
            behind.append(rtt)
            kinds[starts[k][1]] = kinds.get(starts[k][1], 0) + 1
        else:
            clear.append(rtt)
    if behind:
        print(f"controller limb states with a status report in front: {len(behind)} "
              f"({100 * len(behind) / (len(behind) + len(clear)):.2f} %, {kinds}), p50 {_percentile(behind, 50):.0f} us, "
              f"p99 {_percentile(behind, 99):.0f} us; the others p99 {_percentile(clear, 99):.0f} us")
    else:
        print(f"controller limb states with a status report in front: none; p99 {_percentile(clear, 99):.0f} us")


def separate_benchmark(args, suite_processes) -> dict:
    """The controller and the relay as processes of their own, the probe a third."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", "77"))
    env = suite_processes.ros_environment(domain)
    group = suite_processes.ProcessGroup(domain)
    try:
        group.start("stiffness_controller", param_files=[CONTROLLER_FILE, *args.params_file],
                    scheduling=suite_processes.Scheduling())  # normal, as the relay: a fair comparison
        log = group.log_dir / "relay.log"
        with open(log, "wb") as out:
            relay = subprocess.Popen([sys.executable, __file__, "--role", "relay"], env=env,
                                     stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        group.processes.append(suite_processes.SuiteProcess("relay", relay, log))
        return _run_role(["--role", "probe", "--samples", str(args.samples), "--block", str(args.block)], env,
                         group.report)
    finally:
        group.stop_all()


def composed_benchmark(args, suite_processes) -> dict:
    """The probe, the controller and the relay in one process (run_composed_probe)."""
    env = suite_processes.ros_environment(int(os.environ.get("ROS_DOMAIN_ID", "77")))
    files = [str(suite_processes.SHARED_ARM_PARAMS), str(CONTROLLER_FILE), *map(str, args.params_file)]
    return _run_role(["--role", "composed_probe", "--samples", str(args.samples), "--block", str(args.block),
                      *(f"--params-file={f}" for f in files)], env, lambda: "")


def _run_role(role_args: list[str], env: dict, report) -> dict:
    probe = subprocess.run([sys.executable, __file__, *role_args], env=env, capture_output=True, text=True,
                           timeout=300)
    if probe.returncode != 0:
        raise RuntimeError(f"probe failed: {probe.stderr[-2000:]}\n{report()}")
    return json.loads(probe.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    import stream_latency  # (this directory; it imports this module's probe pieces)
    from stream_latency import STREAMS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=None,
                        help="limb states per path (1 kHz) [5000; with --stream 30000 per block kind]")
    parser.add_argument("--block", type=int, default=50, help="samples sent to one path before switching")
    parser.add_argument("--params-file", action="append", default=[], type=Path,
                        help="extra parameter file for stiffness_controller (after its own)")
    parser.add_argument("--layout", choices=("separate", "composed", "both"), default="both",
                        help="processes of their own, all in one process, or one run of each [both]")
    parser.add_argument("--stream", choices=STREAMS, default=None,
                        help="instead: the controller alone, this topic streamed at 100 Hz in every other block "
                             "(a decoy topic in the others)")
    parser.add_argument("--steady", action="store_true",
                        help="with --stream: one message repeated (a steady stream) instead of two in turn")
    parser.add_argument("--role", choices=("bench", "relay", "probe", "composed_probe", "stream_probe",
                                           "composed_stream_probe"),
                        default="bench", help=argparse.SUPPRESS)
    args = parser.parse_args([] if argv is None else argv)
    if args.samples is None:
        args.samples = stream_latency.SAMPLES if (args.stream and args.role == "bench") else 5000
    if args.role == "relay":
        return run_relay()
    if args.role == "probe":
        return run_probe(args.samples, args.block)
    if args.role == "composed_probe":
        return run_composed_probe(args.samples, args.block, args.params_file)
    if args.role in ("stream_probe", "composed_stream_probe"):
        return stream_latency.run_stream_probe(args.samples, args.block, args.stream, args.steady,
                                               args.params_file if args.role == "composed_stream_probe" else None)

    import suite_processes  # tools/, on PYTHONPATH by tools/env.sh

    if args.stream:
        return stream_latency.stream_benchmark(args, suite_processes)
    for layout, run in (("separate", separate_benchmark), ("composed", composed_benchmark)):
        if args.layout in (layout, "both"):
            _report(run(args, suite_processes), args.block, layout)


if __name__ == "__main__":
    main(sys.argv[1:])
