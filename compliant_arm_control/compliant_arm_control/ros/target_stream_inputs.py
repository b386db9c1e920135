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
The three subscriptions wake no executor (ros.polled_subscription): an arriving message is no event, so
in one process it never sits in the executor's queue between a setpoint and its in-process reader (as a
subscription callback did, 1 cycle in 10 of a 100 Hz stream). Their messages are taken raw every
POLL_INTERVAL while a stream runs, every IDLE_POLL_INTERVAL while none does (the bytes are read only for
the messages validated, as plain floats by stream_cdr; rclpy's deserializer only for bytes out of the
common case). Right after a cycle's setpoint is published
the node calls `handle_waiting`, which queues that take and the validation as a task of the node's
executor behind the events already waiting: in one process with the loop's other nodes (arm_container)
the setpoint reaches its reader first, and between processes the validation runs in the slack before
the next limb state. So a stream never delays a limb state's answer
(benchmarks/bench_control_latency.py --stream measures it). The node's timer calls it too while no cycle
runs. A slack has one piece of work at most: while cycles run, the status report is one too
(ros.slack_status), so a stage never shares a slack with it. A topic is validated at most every MIN_INTERVAL: a faster
stream is coalesced to its latest message (the replaced ones counted as superseded), so no stream rate
can take the control thread over.
"""

from __future__ import annotations

import time

from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

from compliant_arm_msgs.msg import CartesianStiffness

from .. import stream_cdr
from ..damping_channel import command_damping_changes
from ..target_streams import STREAMS, Coalescer, StreamRefused, check_frame
from .polled_subscription import PolledSubscription

QUEUE_DEPTH = 10
LOG_PERIOD = 1.0  # [s] between log lines about refused stream messages
# [s] between two validations of one topic: 100 Hz, each a parameter check (0.2-0.3 ms measured)
MIN_INTERVAL = 0.01
# [s] between two takes from the topics' readers while a stream runs (a message taken within STREAM_ACTIVE_FOR):
# half of MIN_INTERVAL, so a 100 Hz stream is validated at its rate, and QUEUE_DEPTH holds 2 kHz of messages
POLL_INTERVAL = 0.005
# [s] between two takes while none runs: a take's task costs 11-18 us (benchmarks/bench_stream_polling.py),
# up to 0.36 % of a core every 5 ms, 0.05-0.09 % every 20 ms; the first message of a stream waits at most this long
IDLE_POLL_INTERVAL = 0.02
STREAM_ACTIVE_FOR = 1.0  # [s]
_DONE = object()  # the end of a staged command


# per topic: the plain reader of the common case, and the fields of what rclpy deserializes otherwise
_READERS = {
    "target_pose": (stream_cdr.read_pose_target, stream_cdr.pose_target_of),
    "target_wrench": (stream_cdr.read_wrench_target, stream_cdr.wrench_target_of),
    "stiffness_command": (stream_cdr.read_stiffness_command, stream_cdr.stiffness_command_of),
}


class TargetStreamInputs:
    """Subscriptions of `node` that feed its controller core `core`. `subscribe(type, topic)` makes a reader
    with `take_all()` (default: a raw PolledSubscription of `node`, depth QUEUE_DEPTH)."""

    def __init__(self, node, core, subscribe=None) -> None:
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
        if subscribe is None:
            # raw: reading a message costs, and a superseded message never needs it
            def subscribe(kind, topic):
                return PolledSubscription(node, kind, topic, QoSProfile(depth=QUEUE_DEPTH), raw=True)
        self._readers = {topic: subscribe(kind, topic) for topic, kind in self._types.items()}
        self._next_poll = -float("inf")
        self._active_until = -float("inf")  # a stream runs until then (a message was taken)

    def destroy(self) -> None:
        for reader in self._readers.values():
            reader.destroy()

    def _offer(self, topic: str, data: bytes) -> None:
        self._coalescer.offer(topic, data)

    def _poll(self, now: float) -> None:
        """Every message the readers hold, to the coalescer, oldest first (a replaced one counts as superseded);
        the next take in POLL_INTERVAL while a stream runs, else in IDLE_POLL_INTERVAL."""
        for topic, reader in self._readers.items():
            for data, _info in reader.take_all():
                self._offer(topic, data)
                self._active_until = now + STREAM_ACTIVE_FOR
        self._next_poll = now + (POLL_INTERVAL if now < self._active_until else IDLE_POLL_INTERVAL)

    @property
    def waiting(self) -> bool:
        """A message waits to be validated, or a stiffness_command's commit (cheap: the cycle asks every time)."""
        return self._stage is not None or self._coalescer.waiting

    def handle_waiting(self, now: float | None = None) -> bool:
        """Run the next stage of the work waiting (a stiffness_command's commit, else the take of the
        readers when their turn has come and the validation of the messages whose turn has come) in a
        task queued on the node's executor behind the events already waiting (the setpoint just published,
        in one process); all of it at once if the node is on no executor. `now`: time.monotonic() (the
        cycle's). True if this slack has stream work (queued now or before)."""
        if self._queued:
            return True
        if now is None:
            now = time.monotonic()
        coalescer = self._coalescer  # (every cycle asks: nothing held is the common case, tested first)
        if self._stage is None and now < self._next_poll and not (coalescer.waiting and coalescer.ready(now)):
            return False
        executor = self._node.executor
        if executor is None:
            self._poll(now)
            self.validate_waiting()
            while self._stage is not None:
                self._advance()
            return True
        # (no clearance for the node's timer: while cycles run it leaves the status report to a slack of its own)
        self._queued = True
        executor.create_task(self._next_stage)
        return True

    def _next_stage(self) -> None:
        """One slack's work: a stiffness_command checked in the last one is committed, alone; else the
        readers' messages are taken (when due) and those whose turn has come validated."""
        self._queued = False
        if self._stage is not None:
            self._advance()
            return
        now = time.monotonic()
        if now >= self._next_poll:
            self._poll(now)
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
