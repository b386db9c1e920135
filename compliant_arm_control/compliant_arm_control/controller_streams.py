"""Streamed targets of the stiffness controller core: target_pose and target_wrench, checked and ramped.

A mixin of controller_core.StiffnessControllerCore (it uses the core's parameters, validation and
kinematics): each accepted target_pose moves the equilibrium pose X_o (l_o of Sugar & Kumar 2002, eq 47)
toward it at max_target_speed, each accepted target_wrench moves the force-mode wrench toward it at
max_wrench_rate; a set home_pose / preload_wrench parameter replaces the streamed value. Pure: no ROS.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import matrix3, safety, target_streams
from .kinematics import KinematicsError, inverse_3x3
from .transmission import condition_number
from .update_checks import HomeTerms

_NO_PRELOAD = (0.0, 0.0, 0.0)


def _preload(B: Sequence[Sequence[float]], wrench: Sequence[float]) -> tuple[float, float, float]:
    """f_des = B^-1 w (Sugar & Kumar 2002, eq 41 inverted)."""
    inv = inverse_3x3(B)
    return tuple(row[0] * wrench[0] + row[1] * wrench[1] + row[2] * wrench[2] for row in inv)  # type: ignore[return-value]


@dataclass
class StreamResult:
    """Outcome of one streamed message: a refused one carries the reason (also counted per stream)."""

    successful: bool
    reason: str = ""


class StreamedTargets:
    """target_pose / target_wrench handling of the controller core (see the module docstring)."""

    # provided by StiffnessControllerCore
    params: dict[str, Any]
    _fk: Any
    _home_checker: Any  # update_checks.HomePoseChecker
    _d: tuple[float, ...]
    _k_act: tuple[float, ...]
    _stroke: tuple[float, float]
    _home_lengths: tuple[float, ...]
    _joint_preload: tuple[float, ...]
    _damping: Any  # damping_channel.DampingChannel (issue 18)
    _mode: str
    _t: float
    _ramp_time: float
    _update_version: int
    # and _validate(candidate, changes) -> UpdateResult, the parameters' validation

    def _init_streams(self) -> None:
        """Rate-limited equilibrium X_o and preload wrench, starting at the parameters' values."""
        self._equilibrium = target_streams.RateLimitedTarget(self.params["home_pose"], self.params["max_target_speed"])
        self._wrench = target_streams.RateLimitedTarget(self.params["preload_wrench"], self.params["max_wrench_rate"])
        self._streams_moving = False
        self.streams = {name: target_streams.StreamCounters() for name in target_streams.STREAMS}
        self._damping.share_kinematics(self._home_checker.kinematics)  # lengths and B at a target, computed once

    def _streams_follow_parameters(self, changes: Mapping[str, Any]) -> None:
        """A set home_pose / preload_wrench replaces the streamed target (the parameter's blend applies)."""
        if "home_pose" in changes:
            self._equilibrium.reset(self.params["home_pose"])
        if "preload_wrench" in changes:
            self._wrench.reset(self.params["preload_wrench"])
        if "home_pose" in changes or "preload_wrench" in changes or "mode" in changes:  # l_o, f_des now in effect
            self._home_lengths = self._fk.lengths(*self._equilibrium.value)
            self._joint_preload = self._preload_at(self._equilibrium.value, self._wrench.value)
        if "max_target_speed" in changes:
            self._equilibrium.rates = tuple(self.params["max_target_speed"])
        if "max_wrench_rate" in changes:
            self._wrench.rates = tuple(self.params["max_wrench_rate"])
        self._streams_moving = self._equilibrium.moving or self._wrench.moving

    def _advance_streams(self, now: float) -> None:
        """One cycle of the ramps: l_o = IK(X_o) and f_des = B(X_o)^-1 w for the law (eq 47)."""
        pose = self._equilibrium.advance(now)
        wrench = self._wrench.advance(now)
        self._home_lengths = self._fk.lengths(*pose)
        # f_des only matters in force mode, and is zero for a zero wrench (a target_pose stream in K mode)
        self._joint_preload = self._preload_at(pose, wrench) if self._mode == "force" or any(wrench) else _NO_PRELOAD
        self._streams_moving = self._equilibrium.moving or self._wrench.moving

    def _preload_at(self, pose: Sequence[float], wrench: Sequence[float]) -> tuple[float, float, float]:
        """Limb preload f_des = B^-1 w with B at the equilibrium pose (Sugar & Kumar 2002, eq 41 inverted)."""
        return _preload(self._fk.transmission_rows(*pose), wrench)

    def request_target_pose(
        self, frame_id: str, position: Sequence[float], orientation: Sequence[float], stamp_ns: int
    ) -> StreamResult:
        """A target_pose message: validated like home_pose, then the equilibrium heads for it."""
        return self._request_target(
            "target_pose", self._equilibrium, frame_id, stamp_ns, lambda: target_streams.planar_pose(position, orientation),
            lambda pose: self._check_equilibrium(pose, self._wrench.target, {"home_pose": list(pose)}))

    def request_target_wrench(
        self, frame_id: str, force: Sequence[float], torque: Sequence[float], stamp_ns: int
    ) -> StreamResult:
        """A target_wrench message: validated like preload_wrench at the equilibrium target, then ramped to."""
        return self._request_target(
            "target_wrench", self._wrench, frame_id, stamp_ns, lambda: target_streams.planar_wrench(force, torque),
            lambda wrench: self._check_equilibrium(self._equilibrium.target, wrench, {"preload_wrench": list(wrench)}))

    def _request_target(self, topic: str, ramp: target_streams.RateLimitedTarget, frame_id: str, stamp_ns: int,
                        parse, check) -> StreamResult:
        """One streamed target: frame, value (`parse()`), stamp order, then `check(value)` unless the value is
        the target in force already (a steady stream repeats it: validated already); counted either way.
        Accepted, `ramp` heads for it and the damping in force follows to the new equilibrium (issue 18)."""
        counters = self.streams[topic]
        try:
            target_streams.check_frame(frame_id)
            value = parse()
            counters.check_stamp(stamp_ns)
            if value != ramp.target:
                check(value)
        except target_streams.StreamRefused as exc:
            counters.refuse(str(exc))
            return StreamResult(False, str(exc))
        counters.accept(stamp_ns)
        self._update_version += 1  # a prevalidated update was checked about the old target: stale now
        self._damping.accept(self._t, self._ramp_time)  # c = B^-1 D B^-T at the new equilibrium, ramped (if checked)
        ramp.retarget(value)
        self._streams_moving = self._equilibrium.moving or self._wrench.moving
        return StreamResult(True)

    def _check_equilibrium(self, pose: Sequence[float], wrench: Sequence[float], changes: dict[str, Any]) -> None:
        """Raise StreamRefused unless the actuators can hold X_o = pose with preload wrench `wrench` within
        their stroke, B there is not near-singular, and the parameters' own validation (_validate, as for
        home_pose / preload_wrench) accepts it. The plain-float geometric checks come first: they are
        cheap, and they keep absurd poses away from the numpy path."""
        kinematics = self._home_checker.kinematics  # (remembers lengths and B at pose for the checks below)
        try:
            lengths = kinematics.lengths(*pose)
            B = kinematics.transmission_rows(*pose)
            preload = _preload(B, wrench) if self.params["mode"] == "force" else (0.0, 0.0, 0.0)
        except (KinematicsError, ZeroDivisionError, OverflowError) as exc:
            raise target_streams.StreamRefused("unreachable", f"pose {list(pose)} is not a pose of this arm: {exc}") from exc
        reason = target_streams.stroke_reason(lengths, self._d, preload, self._k_act, self._stroke)
        if reason:
            raise target_streams.StreamRefused("stroke", f"pose {list(pose)}, wrench {list(wrench)}: {reason}")
        limit = float(self.params["max_condition_number"])
        if not matrix3.condition_within(B, limit):  # not certainly within (closed form): the SVD decides, words it
            cond = condition_number(np.array(B))
            if safety.is_near_singular(cond, limit):
                raise target_streams.StreamRefused(
                    "near_singular",
                    f"pose {list(pose)} is near-singular: cond(B) = {cond:.4g} > max_condition_number {limit:.4g}",
                )
        candidate = dict(self.params, home_pose=list(pose), preload_wrench=list(wrench))
        try:
            result = self._validate(candidate, changes, HomeTerms(lengths, preload))  # (preload: force mode's only)
        except (ValueError, ArithmeticError) as exc:  # numpy's LinAlgError is a ValueError
            raise target_streams.StreamRefused("invalid", f"could not be validated: {exc}") from exc
        if not result.successful:
            raise target_streams.StreamRefused("invalid", result.reason)
        # issue 18: the damping in force must stay achievable at the new equilibrium (K's pose, preload)
        damping_ok, damping_reason = self._damping.check(candidate, changes)
        if not damping_ok:
            raise target_streams.StreamRefused("invalid", damping_reason)

    def _at_streamed_targets(self, candidate: Mapping[str, Any], changes: Mapping[str, Any]) -> dict[str, Any]:
        """`candidate` with the streamed equilibrium and wrench targets in force where `changes` does not set
        home_pose / preload_wrench (the damping is evaluated about the equilibrium the arm holds)."""
        out = dict(candidate)
        if "home_pose" not in changes:
            out["home_pose"] = list(self._equilibrium.target)
        if "preload_wrench" not in changes:
            out["preload_wrench"] = list(self._wrench.target)
        return out

    def stream_status(self) -> dict[str, Any]:
        """Equilibrium and wrench in effect and their targets, and each stream's counters."""
        return {
            "equilibrium_pose": list(self._equilibrium.value),
            "target_pose": list(self._equilibrium.target),
            "preload_wrench": list(self._wrench.value),
            "target_wrench": list(self._wrench.target),
            "streams": {name: (c.accepted, c.refused, c.last_refusal) for name, c in self.streams.items()},
        }
