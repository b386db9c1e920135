"""Streamed targets of the stiffness controller: message checks, stamp order, refusal counts, rate limits.

Pure (plain floats, no ROS): the controller node hands each `target_pose`, `target_wrench` and
`stiffness_command` message's fields to these functions; the controller core moves its equilibrium
pose X_o (l_o of Sugar & Kumar 2002, eq 47) and its preload wrench toward the accepted targets no faster
than the configured rates, so a jump in a stream is not a jump of the arm.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

FRAME = "arm_base"
STREAMS = ("target_pose", "target_wrench", "stiffness_command")
# Largest |q_x|, |q_y| of a unit quaternion accepted as a rotation about z (about 0.1 deg of tilt).
PLANAR_TOLERANCE = 1.0e-3
# A gap in the limb states longer than this does not move a target further in one cycle than this long.
MAX_STEP_TIME = 0.1  # [s]

Vector3 = tuple[float, float, float]


class StreamRefused(ValueError):
    """A streamed message that is not used; `kind` names why (a key of the refusal counters)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def _finite(values: Sequence[float], what: str) -> None:
    for v in values:
        if not (-math.inf < v < math.inf):  # NaN fails both comparisons
            raise StreamRefused("not_finite", f"{what} must be finite, got {list(values)}")


def check_frame(frame_id: str) -> None:
    """Only `arm_base` is accepted: without tf2 there is no transform to apply."""
    if frame_id != FRAME:
        raise StreamRefused(
            "frame", f"frame_id {frame_id!r} is not {FRAME!r}; express the target in {FRAME} (no tf2 here)"
        )


def planar_pose(position: Sequence[float], orientation: Sequence[float]) -> Vector3:
    """(x, y, theta) of a pose (position x, y, z; quaternion x, y, z, w); z of the position is ignored.

    The orientation must be a rotation about z (the arm is planar); it is normalised first.
    """
    _finite(list(position) + list(orientation), "target pose")
    qx, qy, qz, qw = (float(v) for v in orientation)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if norm < 1.0e-9:
        raise StreamRefused("not_planar", "orientation is the zero quaternion; give a unit quaternion about z")
    if abs(qx) > PLANAR_TOLERANCE * norm or abs(qy) > PLANAR_TOLERANCE * norm:
        raise StreamRefused(
            "not_planar",
            f"orientation ({qx:.4g}, {qy:.4g}, {qz:.4g}, {qw:.4g}) tilts out of the arm's plane; "
            "give a rotation about z only (x = y = 0)",
        )
    return float(position[0]), float(position[1]), 2.0 * math.atan2(qz, qw)


def planar_wrench(force: Sequence[float], torque: Sequence[float]) -> Vector3:
    """(fx, fy, mz) of a wrench; force.z, torque.x and torque.y act out of the plane and are ignored."""
    _finite(list(force) + list(torque), "target wrench")
    return float(force[0]), float(force[1]), float(torque[2])


def stroke_reason(
    lengths: Sequence[float],
    free_length: Sequence[float],
    preload: Sequence[float],
    spring_stiffness: Sequence[float],
    stroke: tuple[float, float],
) -> str | None:
    """Why the actuators cannot hold equilibrium limb lengths `lengths` with limb preload `preload` (None if they can).

    At the equilibrium l = l_o the law asks r = l_o - d + f_des / K_act (Sugar & Kumar 2002, eq 47).
    """
    low, high = stroke
    for i in range(3):
        r = lengths[i] - free_length[i] + preload[i] / spring_stiffness[i]
        if not low <= r <= high:
            return (
                f"limb {i + 1}'s actuator would sit at {r:.4g} m, outside its stroke [{low:.4g}, {high:.4g}] m; "
                "give a target closer to home_pose or a smaller wrench"
            )
    return None


@dataclass
class StreamCounters:
    """What became of one stream's messages: counts and the last refusal, for status and diagnostics."""

    accepted: int = 0
    refused: int = 0
    last_refusal: str = ""
    last_stamp_ns: int | None = None

    def check_stamp(self, stamp_ns: int) -> None:
        """A message older than the last accepted one (a stamp going back) is dropped."""
        if self.last_stamp_ns is not None and stamp_ns < self.last_stamp_ns:
            raise StreamRefused(
                "out_of_order",
                f"stamp {stamp_ns} ns is older than the last accepted {self.last_stamp_ns} ns; dropped",
            )

    def accept(self, stamp_ns: int) -> None:
        self.accepted += 1
        self.last_stamp_ns = stamp_ns

    def refuse(self, reason: str) -> None:
        self.refused += 1
        self.last_refusal = reason


def step_toward(current: Vector3, target: Vector3, max_planar: float, max_third: float) -> Vector3:
    """`current` moved toward `target`: (x, y) along the straight line by at most `max_planar`, the third
    coordinate by at most `max_third` (a pose: m and rad; a wrench: N and N m)."""
    dx, dy, dz = target[0] - current[0], target[1] - current[1], target[2] - current[2]
    dist = math.hypot(dx, dy)
    if dist > max_planar:
        scale = max_planar / dist
        dx, dy = dx * scale, dy * scale
    if dz > max_third:
        dz = max_third
    elif dz < -max_third:
        dz = -max_third
    return current[0] + dx, current[1] + dy, current[2] + dz


class RateLimitedTarget:
    """A 3-vector that follows its target at most `rates` = (planar rate, third-coordinate rate) per second.

    `advance(now)` moves it by the time since the previous call (at most MAX_STEP_TIME's worth, so a
    stall of the input does not become a jump) and returns it; `moving` is False once it is there.
    """

    def __init__(self, value: Sequence[float], rates: Sequence[float]) -> None:
        self.value: Vector3 = (float(value[0]), float(value[1]), float(value[2]))
        self.target: Vector3 = self.value
        self.rates = (float(rates[0]), float(rates[1]))
        self.moving = False
        self._last: float | None = None

    def reset(self, value: Sequence[float]) -> None:
        """Jump value and target to `value` (a parameter set them: the parameter's own blend applies)."""
        self.value = self.target = (float(value[0]), float(value[1]), float(value[2]))
        self.moving = False
        self._last = None

    def retarget(self, target: Sequence[float]) -> None:
        """Head for `target` from where the value is; from rest the first advance() only starts the clock
        (the caller's clock, whatever it is, need not be the one this message arrived on)."""
        if not self.moving:
            self._last = None
        self.target = (float(target[0]), float(target[1]), float(target[2]))
        self.moving = self.target != self.value

    def advance(self, now: float) -> Vector3:
        dt = 0.0 if self._last is None else min(max(now - self._last, 0.0), MAX_STEP_TIME)
        self._last = now
        if self.moving:
            self.value = step_toward(self.value, self.target, self.rates[0] * dt, self.rates[1] * dt)
            self.moving = self.value != self.target
        return self.value


class Coalescer:
    """Streamed messages wait here until the control loop has a moment, at most one validation per topic
    every `interval` seconds (each holds the control thread for a parameter check's time, so a 1 kHz
    stream must not run one per message).

    `offer(topic, msg)` (the subscription callback) only stores the message: a message still waiting is
    replaced by the newer one and counted as superseded. `ready(now)` says whether `take(now)` would
    return anything (cheap: the node asks after every cycle); `take(now)` returns the waiting messages to
    validate now. The node takes them right after a cycle's setpoint is published, so a validation runs in
    the cycle's slack and never between a limb state and its answer, and from a timer while no cycle runs.
    """

    def __init__(self, topics: Sequence[str], interval: float) -> None:
        self.interval = float(interval)
        self._held: dict[str, object] = {}
        self._last = dict.fromkeys(topics, -math.inf)
        self.superseded = dict.fromkeys(topics, 0)

    @property
    def waiting(self) -> bool:
        return bool(self._held)

    def offer(self, topic: str, msg) -> None:
        if topic in self._held:
            self.superseded[topic] += 1
        self._held[topic] = msg

    def ready(self, now: float) -> bool:
        return any(now - self._last[t] >= self.interval for t in self._held)

    def take(self, now: float) -> list[tuple[str, object]]:
        ready = [(t, m) for t, m in self._held.items() if now - self._last[t] >= self.interval]
        for topic, _ in ready:
            del self._held[topic]
            self._last[topic] = now
        return ready
