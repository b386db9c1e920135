"""State-in -> setpoint-out latency of the real stiffness_controller process against a bare relay node.

    python benchmarks/bench_control_latency.py [--samples N] [--block B] [--params-file FILE]
    python benchmarks/bench_control_latency.py --stream {stiffness_command,target_pose,target_wrench}
(inside tools/isolated.sh with the workspace environment; `make bench` does both).

Three processes besides this one: a probe publishes limb_states at 1 kHz from an EventsExecutor timer,
stamped with its monotonic clock, and times each answer on the same clock (round trip). Blocks of B
samples (50 ms) go alternately to stiffness_controller (the installed executable with its parameter
file) and to a relay node under /relay that republishes each JointState unchanged (same QoS,
EventsExecutor, spin_once loop like the suite's nodes), so both paths see the same machine load. The
relay's round trip is the floor (DDS, two executors, two Python callbacks); the controller's excess
over it is the latency the controller adds. Also reports the fraction of limb states answered.

`--stream TOPIC`: the controller alone, blocks alternating between quiet and TOPIC (stiffness_command,
target_pose or target_wrench) streamed at 100 Hz with two valid messages in turn (`--steady`: one
repeated, as a steady stream sends it): the p50/p99 the stream adds to the loop's round trip, from one
run, and how many of its messages the controller accepted.
"""
from __future__ import annotations

import argparse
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


def _qos():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    # = compliant_arm_control.ros.qos.limb_qos(): what limb_states / actuator_setpoints use
    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


# ---- roles, each in its own process ----------------------------------------------------------------
def run_relay() -> None:
    """JointState in -> the same JointState out, nothing else."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("relay", namespace=NAMESPACES["relay"])
    pub = node.create_publisher(JointState, "actuator_setpoints", _qos())
    node.create_subscription(JointState, "limb_states", pub.publish, _qos())
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()


def _wobble(msg, home, count: int) -> int:
    """Fill `msg` with limb state `count`: a slow wobble about home (0.5 mm, 1 Hz) with the spring forces
    of a small load, stamped now; returns the stamp [ns]."""
    w = 5e-4 * math.sin(2.0 * math.pi * count / RATE_HZ)
    msg.position = [home[0] + w, home[1] - w, home[2] + 0.5 * w]
    msg.velocity = [0.0, 0.0, 0.0]
    msg.effort = [1751.0 * w, -1751.0 * w, 0.0]
    stamp = time.monotonic_ns()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
    return stamp


def run_probe(samples: int, block: int) -> None:
    """Send `samples` limb states per path at 1 kHz in alternating blocks; print JSON round trips [us]."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.kinematics import inverse_kinematics

    config = ArmConfig.default()
    home = [float(v) for v in inverse_kinematics(config.geometry, config.geometry.home_pose)]
    rclpy.init()
    node = rclpy.create_node("latency_probe")
    sent: dict[int, str] = {}
    rtt: dict[str, list[float]] = {path: [] for path in PATHS}

    def on_answer(msg):
        now = time.monotonic_ns()
        path = sent.pop(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, None)
        if path is not None:  # (the controller's hold setpoints, between its blocks, are not answers)
            rtt[path].append((now - msg.header.stamp.sec * 1_000_000_000 - msg.header.stamp.nanosec) * 1e-3)

    pubs = {}
    for path in PATHS:
        ns = NAMESPACES[path].rstrip("/")
        pubs[path] = node.create_publisher(JointState, f"{ns}/limb_states", _qos())
        node.create_subscription(JointState, f"{ns}/actuator_setpoints", on_answer, _qos())
    msg = JointState(name=["limb_1", "limb_2", "limb_3"])
    count = 0

    def tick():
        nonlocal count
        if count >= 2 * samples:
            return
        path = PATHS[(count // block) % 2]
        sent[_wobble(msg, home, count)] = path
        pubs[path].publish(msg)
        count += 1

    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while any(p.get_subscription_count() < 1 for p in pubs.values()) or any(
            node.count_publishers(f"{NAMESPACES[p].rstrip('/')}/actuator_setpoints") < 1 for p in PATHS):
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit("probe: relay or controller not discovered in 30 s")
    time.sleep(0.5)  # let both ends finish matching
    node.create_timer(1.0 / RATE_HZ, tick)
    start = time.monotonic()
    while count < 2 * samples:
        executor.spin_once(timeout_sec=0.01)
    elapsed = time.monotonic() - start
    drain = time.monotonic() + 0.5
    while time.monotonic() < drain:
        executor.spin_once(timeout_sec=0.01)
    print(json.dumps({"sent": samples, "rate_hz": count / elapsed, "rtt_us": rtt}))
    rclpy.try_shutdown()


# ---- streamed inputs: the controller's round trip with a 100 Hz stream on one of its topics vs without ----
STREAMS = ("stiffness_command", "target_pose", "target_wrench")
STREAM_PATHS = ("quiet", "streaming")
STREAM_RATE_HZ = 100.0


def _stream_messages(topic: str, config):
    """Two valid messages of `topic` to alternate between (each one a real change for the controller)."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped

    from compliant_arm_control.controller_core import default_parameters
    from compliant_arm_msgs.msg import CartesianStiffness

    home = [float(v) for v in config.geometry.home_pose]
    passive = default_parameters(config)["cartesian_stiffness"]
    out = []
    for i in range(2):
        if topic == "stiffness_command":
            msg = CartesianStiffness(stiffness=[(0.8 - 0.1 * i) * v for v in passive])
        elif topic == "target_pose":
            msg = PoseStamped()
            msg.pose.position.x, msg.pose.position.y, msg.pose.orientation.w = home[0] + 1e-3 * i, home[1], 1.0
        else:
            msg = WrenchStamped()
            msg.wrench.force.x = 1.0 * i
        msg.header.frame_id = "arm_base"
        out.append(msg)
    return out


def run_stream_probe(samples: int, block: int, topic: str, steady: bool) -> None:
    """Limb states at 1 kHz to the controller in alternating blocks, `topic` streamed at 100 Hz during
    every other block (two messages in turn, or one repeated if `steady`); print JSON round trips [us]
    per block kind and what the controller accepted."""
    import rclpy
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.kinematics import inverse_kinematics
    from compliant_arm_msgs.msg import CartesianStiffness, ControllerStatus

    config = ArmConfig.default()
    home = [float(v) for v in inverse_kinematics(config.geometry, config.geometry.home_pose)]
    rclpy.init()
    node = rclpy.create_node("latency_stream_probe")
    sent: dict[int, str] = {}
    rtt: dict[str, list[float]] = {path: [] for path in STREAM_PATHS}
    status: list = []

    def on_answer(msg):
        now = time.monotonic_ns()
        path = sent.pop(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, None)
        if path is not None:
            rtt[path].append((now - msg.header.stamp.sec * 1_000_000_000 - msg.header.stamp.nanosec) * 1e-3)

    pub = node.create_publisher(JointState, "limb_states", _qos())
    node.create_subscription(JointState, "actuator_setpoints", on_answer, _qos())
    node.create_subscription(ControllerStatus, "controller_status", status.append, 10)
    types = {"stiffness_command": CartesianStiffness, "target_pose": PoseStamped, "target_wrench": WrenchStamped}
    stream_pub = node.create_publisher(types[topic], topic, 10)
    messages = _stream_messages(topic, config)
    every = int(round(RATE_HZ / STREAM_RATE_HZ))
    msg = JointState(name=["limb_1", "limb_2", "limb_3"])
    count = 0

    def tick():
        nonlocal count
        if count >= 2 * samples:
            return
        path = STREAM_PATHS[(count // block) % 2]
        sent[_wobble(msg, home, count)] = path
        pub.publish(msg)
        if path == "streaming" and count % every == 0:
            command = messages[0 if steady else (count // every) % 2]
            command.header.stamp = msg.header.stamp
            stream_pub.publish(command)
        count += 1

    executor = EventsExecutor()
    executor.add_node(node)
    deadline = time.monotonic() + 30.0
    while (pub.get_subscription_count() < 1 or stream_pub.get_subscription_count() < 1
           or node.count_publishers("actuator_setpoints") < 1):
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit("probe: controller not discovered in 30 s")
    time.sleep(0.5)
    node.create_timer(1.0 / RATE_HZ, tick)
    start = time.monotonic()
    while count < 2 * samples:
        executor.spin_once(timeout_sec=0.01)
    elapsed = time.monotonic() - start
    drain = time.monotonic() + 0.5
    while time.monotonic() < drain:
        executor.spin_once(timeout_sec=0.01)
    last = status[-1] if status else None
    counts = {k: getattr(last, f"{topic}_{k}") if last else -1 for k in ("accepted", "refused")}
    print(json.dumps({"sent": samples, "rate_hz": count / elapsed, "rtt_us": rtt, "stream": counts,
                      "last_refusal": getattr(last, f"{topic}_last_refusal", "") if last else ""}))
    rclpy.try_shutdown()


def _start_stiffness() -> list[float]:
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.controller_core import default_parameters

    return [0.9 * v for v in default_parameters(ArmConfig.default())["cartesian_stiffness"]]


def stream_benchmark(args, suite_processes) -> None:
    """p50/p99 of the controller's round trip with a 100 Hz `args.stream` stream vs without, same run."""
    domain = int(os.environ.get("ROS_DOMAIN_ID", "77"))
    env = suite_processes.ros_environment(domain)
    group = suite_processes.ProcessGroup(domain)
    try:
        # from 0.9 x the motors-still K: that one is on the springs' limit at home, and the controller's
        # re-check of K at the measured pose (which home_pose / preload changes run) refuses it off home
        group.start("stiffness_controller", param_files=[
            ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml", *args.params_file],
            params={"cartesian_stiffness": _start_stiffness()},
            scheduling=suite_processes.Scheduling())
        probe = subprocess.run([sys.executable, __file__, "--role", "stream_probe", "--samples", str(args.samples),
                                "--block", str(args.block), "--stream", args.stream]
                               + (["--steady"] if args.steady else []),
                               env=env, capture_output=True, text=True, timeout=300)
        if probe.returncode != 0:
            raise RuntimeError(f"probe failed: {probe.stderr[-2000:]}\n{group.report()}")
        result = json.loads(probe.stdout.strip().splitlines()[-1])
    finally:
        group.stop_all()
    print(f"{args.samples} limb states per block kind at {result['rate_hz']:.0f} Hz, alternating blocks of "
          f"{args.block}, {args.stream} at {STREAM_RATE_HZ:.0f} Hz in every other block "
          f"({'one message repeated' if args.steady else 'two messages in turn'}); load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    stats = {}
    for path in STREAM_PATHS:
        values = result["rtt_us"][path]
        stats[path] = (_percentile(values, 50), _percentile(values, 99), len(values) / result["sent"])
        print(f"{path:10s} round trip p50 {stats[path][0]:6.0f} us  p99 {stats[path][1]:6.0f} us  "
              f"answered {100 * stats[path][2]:.2f} %")
    (q50, q99, _), (s50, s99, _) = stats["quiet"], stats["streaming"]
    print(f"added by the stream: p50 {s50 - q50:+.0f} us, p99 {s99 - q99:+.0f} us; {args.stream} "
          f"accepted {result['stream']['accepted']}, refused {result['stream']['refused']} "
          f"{result['last_refusal']!r}")


# ---- the benchmark ---------------------------------------------------------------------------------
def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100.0 * (len(ordered) - 1))))]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="limb states per path (1 kHz)")
    parser.add_argument("--block", type=int, default=50, help="samples sent to one path before switching")
    parser.add_argument("--params-file", action="append", default=[], type=Path,
                        help="extra parameter file for stiffness_controller (after its own)")
    parser.add_argument("--stream", choices=STREAMS, default=None,
                        help="instead: the controller alone, this topic streamed at 100 Hz in every other block")
    parser.add_argument("--steady", action="store_true",
                        help="with --stream: one message repeated (a steady stream) instead of two in turn")
    parser.add_argument("--role", choices=("bench", "relay", "probe", "stream_probe"), default="bench",
                        help=argparse.SUPPRESS)
    args = parser.parse_args([] if argv is None else argv)
    if args.role == "relay":
        return run_relay()
    if args.role == "probe":
        return run_probe(args.samples, args.block)
    if args.role == "stream_probe":
        return run_stream_probe(args.samples, args.block, args.stream, args.steady)

    import suite_processes  # tools/, on PYTHONPATH by tools/env.sh

    if args.stream:
        return stream_benchmark(args, suite_processes)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "77"))
    env = suite_processes.ros_environment(domain)
    group = suite_processes.ProcessGroup(domain)
    try:
        group.start("stiffness_controller", param_files=[
            ROOT / "compliant_arm_control" / "config" / "stiffness_controller.yaml", *args.params_file],
            scheduling=suite_processes.Scheduling())  # normal, as the relay: a fair comparison
        log = group.log_dir / "relay.log"
        with open(log, "wb") as out:
            relay = subprocess.Popen([sys.executable, __file__, "--role", "relay"], env=env,
                                     stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                     start_new_session=True)
        group.processes.append(suite_processes.SuiteProcess("relay", relay, log))
        probe = subprocess.run([sys.executable, __file__, "--role", "probe", "--samples", str(args.samples),
                                "--block", str(args.block)], env=env, capture_output=True, text=True, timeout=300)
        if probe.returncode != 0:
            raise RuntimeError(f"probe failed: {probe.stderr[-2000:]}\n{group.report()}")
        result = json.loads(probe.stdout.strip().splitlines()[-1])
    finally:
        group.stop_all()

    print(f"{args.samples} limb states per path at {result['rate_hz']:.0f} Hz, alternating blocks of "
          f"{args.block}; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    stats = {}
    for path in ("relay", "controller"):
        rtt = result["rtt_us"][path]
        stats[path] = (_percentile(rtt, 50), _percentile(rtt, 99), len(rtt) / result["sent"])
        print(f"{path:10s} round trip p50 {stats[path][0]:6.0f} us  p99 {stats[path][1]:6.0f} us  "
              f"answered {100 * stats[path][2]:.2f} %")
    (r50, r99, _), (c50, c99, _) = stats["relay"], stats["controller"]
    print(f"added by the controller: p50 {c50 - r50:+.0f} us, p99 {c99 - r99:+.0f} us "
          f"(target: p99 < +500 us, answered >= 99.9 %)")
    print(f"ratio controller / relay: p50 {c50 / r50:.2f}, p99 {c99 / r99:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
