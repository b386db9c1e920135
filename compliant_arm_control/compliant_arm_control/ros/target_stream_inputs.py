"""The stiffness controller's streamed inputs over ROS: target_pose, target_wrench, stiffness_command.

ROS glue of the controller node (the checks and ramps are in controller_streams / target_streams):
- `target_pose` (geometry_msgs/PoseStamped, arm_base): the equilibrium pose X_o, validated like home_pose;
- `target_wrench` (geometry_msgs/WrenchStamped, arm_base): the force-mode wrench, like preload_wrench;
- `stiffness_command` (compliant_arm_msgs/CartesianStiffness, arm_base): set as the node's own
  parameters in one atomic update, so it is validated once, by the same callback as `ros2 param set`,
  and `param get cartesian_stiffness` shows what the topic set. Its home_pose, when all zero (not a
  pose of the arm: the ground pivot of limb 3), and its preload_wrench, when equal to the parameter,
  are left as they are, so a K-only command does not disturb a streamed pose or wrench; its damping, when
  empty, leaves the D in force (9 values set cartesian_damping in the same update).
Each refusal is counted per topic and its reason kept for controller_status and /diagnostics.
A subscription callback only stores its message, raw (its bytes, read only for the messages validated, in
the slack, as plain floats by stream_cdr; rclpy's deserializer only for bytes out of the common case).
Right after a cycle's setpoint is published the node calls `handle_waiting`, which queues the validation
as a task of the node's executor behind the events already waiting: in one process with the loop's other
nodes (arm_container) the setpoint reaches its reader first, and between processes the validation runs in
the slack before the next limb state. So a stream never delays a limb state's answer
(benchmarks/bench_control_latency.py --stream measures it). The node's timer calls it too while no cycle
runs. A validation is not started while that timer is due within TIMER_CLEARANCE: the timer's work and a
stage in one slack overran the next limb state. A topic is validated at most every MIN_INTERVAL: a faster
stream is coalesced to its latest message (the replaced ones counted as superseded), so no stream rate
can take the control thread over.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from compliant_arm_msgs.msg import CartesianStiffness

from .. import stream_cdr
from ..damping_channel import command_damping_changes
from ..target_streams import STREAMS, Coalescer, StreamRefused, check_frame

QUEUE_DEPTH = 10
LOG_PERIOD = 1.0  # [s] between log lines about refused stream messages
# [s] between two validations of one topic: 100 Hz, each a parameter check (0.2-0.3 ms measured)
MIN_INTERVAL = 0.01
# [s] a validation is not started while one of the node's own timers (the status report: ~0.6 ms in the
# running node) is due within this: a stiffness_command's two stages take this slack and the next, and a
# timer firing in one of them made that slack overrun the next limb state. A timer this frequent or more
# (period <= TIMER_CLEARANCE_MIN_PERIOD) is not waited for: the stream would never get its turn.
TIMER_CLEARANCE = 0.002
TIMER_CLEARANCE_MIN_PERIOD = 0.01
_DONE = object()  # the end of a staged command


# per topic: the plain reader of the common case, and the fields of what rclpy deserializes otherwise
_READERS = {
    "target_pose": (stream_cdr.read_pose_target, stream_cdr.pose_target_of),
    "target_wrench": (stream_cdr.read_wrench_target, stream_cdr.wrench_target_of),
    "stiffness_command": (stream_cdr.read_stiffness_command, stream_cdr.stiffness_command_of),
}


class TargetStreamInputs:
    """Subscriptions of `node` that feed its controller core `core`."""

    def __init__(self, node, core) -> None:
        self._node = node
        self._core = core
        self._last_log = -float("inf")
        self._coalescer = Coalescer(STREAMS, MIN_INTERVAL)
        self._queued = False  # a validation task is queued on the executor
        self._stage = None  # a stiffness_command checked, its commit waiting for the next slack
        self._handlers = {"target_pose": self._on_target_pose, "target_wrench": self._on_target_wrench,
                          "stiffness_command": self._on_stiffness_command}
        self._types = {"target_pose": PoseStamped, "target_wrench": WrenchStamped,
                       "stiffness_command": CartesianStiffness}
        for topic, kind in self._types.items():
            # raw: reading a message costs, and a superseded message never needs it
            node.create_subscription(kind, topic, lambda data, topic=topic: self._offer(topic, data), QUEUE_DEPTH,
                                     raw=True)

    def _offer(self, topic: str, data: bytes) -> None:
        self._coalescer.offer(topic, data)

    @property
    def waiting(self) -> bool:
        """A message waits to be validated, or a stiffness_command's commit (cheap: the cycle asks every time)."""
        return self._stage is not None or self._coalescer.waiting

    def handle_waiting(self) -> bool:
        """Run the next stage of the work waiting (a stiffness_command's commit, else the validation of the
        messages whose turn has come) in a task queued on the node's executor behind the events already
        waiting (the setpoint just published, in one process); all of it at once if the node is on no
        executor. True if this slack has stream work (queued now or before)."""
        if self._queued:
            return True
        if self._stage is None and not self._coalescer.ready(time.monotonic()):
            return False
        executor = self._node.executor
        if executor is None:
            self.validate_waiting()
            while self._stage is not None:
                self._advance()
            return True
        if self._stage is None and self._timer_due_soon():  # (a commit is never put off: its verdict is fresh)
            return False
        self._queued = True
        executor.create_task(self._next_stage)
        return True

    def _timer_due_soon(self) -> bool:
        """One of the node's timers (period above TIMER_CLEARANCE_MIN_PERIOD) is due within TIMER_CLEARANCE."""
        for timer in self._node.timers:
            due = timer.time_until_next_call()  # [ns], None when cancelled
            if (due is not None and due < TIMER_CLEARANCE * 1e9
                    and timer.timer_period_ns > TIMER_CLEARANCE_MIN_PERIOD * 1e9):
                return True
        return False

    def _next_stage(self) -> None:
        """One slack's work: a stiffness_command checked in the last one is committed, alone."""
        self._queued = False
        if self._stage is not None:
            self._advance()
        else:
            self.validate_waiting()

    def _advance(self) -> None:
        if next(self._stage, _DONE) is _DONE:
            self._stage = None

    def validate_waiting(self) -> None:
        """Validate, now, the waiting messages whose turn has come (a stiffness_command: its first stage,
        the commit following in the next slack)."""
        self._queued = False
        for topic, data in self._coalescer.take(time.monotonic()):
            read, fields_of = _READERS[topic]
            msg = read(data)  # plain floats (rclpy's deserializer cost ~0.2 ms a message in the running node)
            if msg is None:  # not the common case: rclpy reads it, or refuses it in its own words
                try:
                    msg = fields_of(deserialize_message(data, self._types[topic]))
                except Exception as exc:  # (rclpy raises its own types) a message must never take the node down
                    self._core.streams[topic].refuse(f"could not be deserialized: {exc}")
                    self._log_refusal(topic, exc)
                    continue
            if topic == "stiffness_command":
                self._stage = self._stiffness_command_stages(msg)
                self._advance()
            else:
                self._handlers[topic](msg)

    def _on_target_pose(self, msg: stream_cdr.PoseTarget) -> None:
        result = self._core.request_target_pose(msg.frame_id, msg.position, msg.orientation, msg.stamp_ns)
        self._log_refusal("target_pose", result)

    def _on_target_wrench(self, msg: stream_cdr.WrenchTarget) -> None:
        result = self._core.request_target_wrench(msg.frame_id, msg.force, msg.torque, msg.stamp_ns)
        self._log_refusal("target_wrench", result)

    def _on_stiffness_command(self, msg: stream_cdr.StiffnessCommand) -> None:
        """A stiffness_command in one go (its stages run back to back)."""
        for _ in self._stiffness_command_stages(msg):
            pass

    def _stiffness_command_stages(self, msg: stream_cdr.StiffnessCommand):
        """A stiffness_command in two stages, each fitting a cycle's slack (~0.9 ms together in a running node
        did not): the checks, including the core's verdict for exactly these changes (prevalidate); then,
        after the next cycle, the commit through set_parameters_atomically, whose callback commits that
        verdict without checking twice if nothing it depends on changed (else it checks again, in full)."""
        counters = self._core.streams["stiffness_command"]
        stamp = msg.stamp_ns
        try:
            check_frame(msg.frame_id)
            counters.check_stamp(stamp)
            parameters = self._command_parameters(msg)
        except StreamRefused as exc:
            counters.refuse(str(exc))
            self._log_refusal("stiffness_command", exc)
            return
        if len(parameters) == 1 and parameters[0].value == list(self._core.params["cartesian_stiffness"]):
            counters.accept(stamp)  # a steady stream repeats the K in force: nothing to validate or set
            return
        verdict = self._core.prevalidate({p.name: p.value for p in parameters})
        if not verdict.successful:  # refused as the parameter callback would: nothing to set
            self._refuse_command(counters, verdict.reason, verdict)
            return
        yield  # the commit in the next slack
        # the node's on-set-parameters callback commits (core.request_update) and the parameter shows it
        try:
            result = self._node.set_parameters_atomically(parameters)
        except (ValueError, ArithmeticError, TypeError) as exc:  # a message must never take the node down
            self._refuse_command(counters, f"could not be validated: {exc}", exc)
            return
        if result.successful:
            counters.accept(stamp)
        else:
            self._refuse_command(counters, result.reason, result)

    def _refuse_command(self, counters, reason: str, result) -> None:
        counters.refuse(reason)
        self._log_refusal("stiffness_command", result)

    def _command_parameters(self, msg: stream_cdr.StiffnessCommand) -> list[Parameter]:
        params = self._core.params
        out = [Parameter("cartesian_stiffness", value=[float(v) for v in msg.stiffness])]
        preload = [float(v) for v in msg.preload_wrench]
        if preload != list(params["preload_wrench"]):
            out.append(Parameter("preload_wrench", value=preload))
        home = [float(v) for v in msg.home_pose]
        if any(home) and home != list(params["home_pose"]):
            out.append(Parameter("home_pose", value=home))
        damping, reason = command_damping_changes(msg.damping, params)  # issue 18: empty keeps D in force
        if reason:
            raise StreamRefused("invalid", reason)
        out += [Parameter(name, value=value) for name, value in damping.items()]
        return out

    def _log_refusal(self, topic: str, result) -> None:
        """At most one log line per LOG_PERIOD (an rclpy log call costs about 1 ms of the loop's thread)."""
        if getattr(result, "successful", False):
            return
        now = time.monotonic()
        if now - self._last_log < LOG_PERIOD:
            return
        self._last_log = now
        counters = self._core.streams[topic]
        self._node.get_logger().warning(
            f"{topic}: refused {counters.refused} message(s) so far; last: {counters.last_refusal}"
        )

    def fill_status(self, msg) -> None:
        """The stream fields of a ControllerStatus."""
        status = self._core.stream_status()
        for name in ("equilibrium_pose", "target_pose", "preload_wrench", "target_wrench"):
            setattr(msg, name, [float(v) for v in status[name]])
        for topic, (accepted, refused, reason) in status["streams"].items():
            setattr(msg, f"{topic}_accepted", accepted)
            setattr(msg, f"{topic}_refused", refused)
            setattr(msg, f"{topic}_superseded", self._coalescer.superseded[topic])
            setattr(msg, f"{topic}_last_refusal", reason)

    def diagnostic_values(self) -> list[KeyValue]:
        """Per topic: accepted, refused, superseded, last refusal."""
        values = []
        for topic in STREAMS:
            c = self._core.streams[topic]
            values += [
                KeyValue(key=f"{topic}.accepted", value=str(c.accepted)),
                KeyValue(key=f"{topic}.refused", value=str(c.refused)),
                KeyValue(key=f"{topic}.superseded", value=str(self._coalescer.superseded[topic])),
                KeyValue(key=f"{topic}.last_refusal", value=c.last_refusal),
            ]
        return values
