"""bench_control_latency --stream: does a 100 Hz stream on one of the controller's topics cost its loop?

The probe sends limb states at 1 kHz to stiffness_controller and times each answer on
actuator_setpoints (bench_control_latency.AnswerTimes), in blocks that alternate between quiet and
streaming. In both kinds the probe publishes the same stream messages at the same ticks (every 10th,
right after that tick's limb state): to the controller's topic in a streaming block, to a decoy topic
nobody subscribes to in a quiet one. The probe's own work is thus the same in both, and what differs is
what the controller does with the stream: receiving, deserializing, validating, applying. The effect
on p50/p99 comes with its 95 % interval and an A/A control (stream_effect.py).
- separate: the installed stiffness_controller and the probe, a process each;
- composed: a StiffnessControllerNode and the probe as nodes of one process on one EventsExecutor (as
  arm_container runs the loop), where the controller's handling of a message shares the probe's thread.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import bench_control_latency as latency
import stream_effect

STREAMS = ("stiffness_command", "target_pose", "target_wrench")
PATHS = ("quiet", "streaming")
STREAM_RATE_HZ = 100.0
DECOY_PREFIX = "bench_decoy/"  # quiet blocks publish here: same type, same bytes, no subscriber
# per block kind, 60 s of limb states: the verdict settles to within a few us run to run (docs/stream_cost.md)
SAMPLES = 30000
QUANTILES = (50.0, 99.0)


def stream_messages(topic: str, config) -> list:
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


def start_stiffness() -> list[float]:
    """0.9 x the motors-still K: that one is on the springs' limit at home, and the controller's re-check
    of K at the measured pose (which home_pose / preload changes run) refuses it off home."""
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.controller_core import default_parameters

    return [0.9 * v for v in default_parameters(ArmConfig.default())["cartesian_stiffness"]]


class StreamProbe:
    """The probe node's publishers and readers, and the send of one tick."""

    def __init__(self, node, topic: str, steady: bool, config) -> None:
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from sensor_msgs.msg import JointState

        from compliant_arm_msgs.msg import CartesianStiffness, ControllerStatus

        self.topic = topic
        self.answers = latency.AnswerTimes(PATHS, config)
        self.status: list = []
        self.limb_pub = node.create_publisher(JointState, "limb_states", latency._qos())
        node.create_subscription(JointState, "actuator_setpoints", self.answers.on_answer, latency._qos(), raw=True)
        node.create_subscription(ControllerStatus, "controller_status", self.status.append, 10)
        kind = {"stiffness_command": CartesianStiffness, "target_pose": PoseStamped,
                "target_wrench": WrenchStamped}[topic]
        self.stream_pubs = {"streaming": node.create_publisher(kind, topic, 10),
                            "quiet": node.create_publisher(kind, DECOY_PREFIX + topic, 10)}
        self.messages = stream_messages(topic, config)
        self.steady = steady
        self.every = int(round(latency.RATE_HZ / STREAM_RATE_HZ))
        self.send_ns: list[int] = []  # when each tick sent its limb state (the probe's timer lateness)
        self._node = node

    def discovered(self) -> bool:
        return (self.limb_pub.get_subscription_count() >= 1
                and self.stream_pubs["streaming"].get_subscription_count() >= 1
                and self._node.count_publishers("actuator_setpoints") >= 1)

    def send(self, path: str, count: int) -> None:
        stamp, data = self.answers.limb_state(path, count)
        self.send_ns.append(stamp)
        self.limb_pub.publish(data)
        if count % self.every == 0:  # in both block kinds: only the topic differs
            command = self.messages[0 if self.steady else (count // self.every) % 2]
            command.header.stamp.sec, command.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            self.stream_pubs[path].publish(command)

    def result(self, samples: int, rate: float) -> dict:
        last = self.status[-1] if self.status else None
        counts = {k: getattr(last, f"{self.topic}_{k}") if last else -1 for k in ("accepted", "refused")}
        return {"sent": samples, "rate_hz": rate, "rtt_us": self.answers.rtt, "counts": self.answers.counts,
                "send_ns": self.send_ns,
                "stream": counts, "last_refusal": getattr(last, f"{self.topic}_last_refusal", "") if last else ""}


def run_stream_probe(samples: int, block: int, topic: str, steady: bool, composed_files: list[Path] | None) -> None:
    """The probe (and, if `composed_files` is given, a StiffnessControllerNode with those parameter files
    on the same EventsExecutor, GC frozen as arm_container does); print JSON round trips [us] per kind."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.ros.spin import freeze_gc

    args = ["bench_control_latency", "--ros-args"]
    for f in composed_files or []:
        args += ["--params-file", str(f)]
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    if composed_files is not None:
        from compliant_arm_control.stiffness_controller_node import StiffnessControllerNode

        nodes.append(StiffnessControllerNode(
            parameter_overrides=[Parameter("cartesian_stiffness", value=start_stiffness())]))
    node = rclpy.create_node("latency_stream_probe")
    nodes.append(node)
    probe = StreamProbe(node, topic, steady, ArmConfig.default())
    executor = EventsExecutor()
    for n in nodes:
        executor.add_node(n)
    if composed_files is not None:
        freeze_gc()
    rate = latency.drive_blocks(node, executor, PATHS, samples, block, probe.send, probe.discovered)
    print(json.dumps(probe.result(samples, rate)))
    for n in reversed(nodes):
        n.destroy_node()
    rclpy.try_shutdown()


def _probe_args(args, role: str) -> list[str]:
    return (["--role", role, "--samples", str(args.samples), "--block", str(args.block), "--stream", args.stream]
            + (["--steady"] if args.steady else []))


def separate(args, suite_processes) -> dict:
    domain = int(os.environ.get("ROS_DOMAIN_ID", "77"))
    group = suite_processes.ProcessGroup(domain)
    try:
        group.start("stiffness_controller", param_files=[latency.CONTROLLER_FILE, *args.params_file],
                    params={"cartesian_stiffness": start_stiffness()}, scheduling=suite_processes.Scheduling())
        return latency._run_role(_probe_args(args, "stream_probe"), suite_processes.ros_environment(domain),
                                 group.report)
    finally:
        group.stop_all()


def composed(args, suite_processes) -> dict:
    env = suite_processes.ros_environment(int(os.environ.get("ROS_DOMAIN_ID", "77")))
    files = [suite_processes.SHARED_ARM_PARAMS, latency.CONTROLLER_FILE, *args.params_file]
    return latency._run_role(_probe_args(args, "composed_stream_probe") + [f"--params-file={f}" for f in files],
                             env, lambda: "")


def report(result: dict, args, layout: str) -> dict:
    """Print one layout's figures and verdicts; the figures as a dict (for --json)."""
    print(f"{layout}: {args.samples} limb states per block kind at {result['rate_hz']:.0f} Hz, alternating blocks "
          f"of {args.block}, {args.stream} at {STREAM_RATE_HZ:.0f} Hz ({'one message repeated' if args.steady else 'two messages in turn'}) "
          f"to the controller in streaming blocks, to a decoy topic in quiet ones; load average "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    latency._path_stats(result, PATHS)
    quiet, streaming = (stream_effect.paired_blocks(result["counts"][p], result["rtt_us"][p], args.block, kind)
                        for kind, p in enumerate(PATHS))
    out = {"layout": layout, "stream": result["stream"]}
    for q in QUANTILES:
        v = stream_effect.verdict(quiet, streaming, q)
        print("  round trip " + v.line("added by the stream"))
        out[f"p{q:g}"] = _figures(v)
    # the tick's own lateness: what the round trip cannot see (in one process, a validation that runs long
    # delays the probe's next tick, as it would delay limb_driver's in arm_container)
    sent = result["send_ns"]
    counts = list(range(1, len(sent)))
    interval = [(b - a) * 1e-3 for a, b in zip(sent, sent[1:], strict=False)]
    quiet_i, streaming_i = (stream_effect.paired_blocks(
        [c for c in counts if (c // args.block) % 2 == kind], [v for c, v in zip(counts, interval, strict=True)
                                                              if (c // args.block) % 2 == kind], args.block, kind)
        for kind in (0, 1))
    v = stream_effect.verdict(quiet_i, streaming_i, 99.0)
    print("  tick interval " + v.line("added by the stream"))
    out["tick_interval_p99"] = _figures(v)
    every = int(round(latency.RATE_HZ / STREAM_RATE_HZ))
    for kind, path in enumerate(PATHS):
        phases = stream_effect.by_phase(result["counts"][path], result["rtt_us"][path], args.block, kind, every, 99.0)
        print(f"  {path:9s} p99 by tick since a stream message 0..{every - 1}: "
              + " ".join(f"{v:.0f}" for v in phases) + " us")
    print(f"  {args.stream} accepted {result['stream']['accepted']}, refused {result['stream']['refused']} "
          f"{result['last_refusal']!r}")
    return out


def _figures(v) -> dict:
    return {"effect": v.effect.__dict__, "aa": v.control.__dict__, "visible": v.visible, "calibrated": v.calibrated}


def stream_benchmark(args, suite_processes) -> None:
    """Both layouts (or args.layout), one verdict line per quantile and layout."""
    summary = []
    for layout, run in (("separate", separate), ("composed", composed)):
        if args.layout in (layout, "both"):
            summary.append(report(run(args, suite_processes), args, layout))
    print("json " + json.dumps(summary))
