"""Pure Cartesian stiffness controller: control law per mode, runtime updates, ramps, bumpless start, safety.

No ROS here: the node feeds `step()` with each limb state and `check_input()` from a timer, and passes
parameter changes to `request_update()`, which validates them as a whole and refuses with a reason.
The hot path (`step`) uses plain floats: stiffness_law.StiffnessLaw (forward kinematics, B, k = B^-1 K B^-T
of eq 34 and r_des of eq 47), then the bumpless blend and the stroke and speed clamps.

Ramps, blends and the speed clamp are timed by the samples they act on: each accepted limb state
advances the controller's sample clock by its stamp's step from the previous one (the wall clock only
for unstamped input), so a controller that stalls and then works off its queue moves as if it had not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import matrix3, safety, stiffness, stiffness_law
from .arm_config import ArmConfig
from .controller_parameters import (
    FROM_ARM,
    STIFFNESS_CONTROLLER_PARAMETERS,
    check_value,
    spec_table,
)
from .controller_results import ControllerSnapshot, ControlOutput, UpdateResult
from .controller_streams import StreamedTargets
from .damping_channel import DampingChannel  # issue 18
from .kinematics import KinematicsError
from .stiffness_ramp import Rows, StiffnessRamp
from .transmission import (
    SingularityError,
    condition_number_of_rows,
    force_transmission_matrix,
)
from .update_checks import HomePoseChecker, HomeTerms, PrevalidatedUpdate, plain_value

_SPECS = spec_table(STIFFNESS_CONTROLLER_PARAMETERS)
# A stamp gap advances the sample clock by at most this many sample periods (see _sample_step).
GAP_PERIODS = 2.0
PERIOD_GROWTH = 1.01
# After a stall, the actuators count as still at the held setpoint when every measured r is this close
# to it: above the servos' tracking error while moving (0.1-0.3 mm measured in the soak's 200 ms pause),
# below where a restarted driver's actuators come back (its own start-up position).
RESUME_FROM_HOLD_TOLERANCE = 1e-3  # m
__all__ = ["StiffnessControllerCore", "StiffnessRamp", "default_parameters", "joint_preload"]


def default_parameters(config: ArmConfig) -> dict[str, Any]:
    """Every controller parameter's default, with the arm-derived ones computed from `config`."""
    home = config.geometry.home_pose
    B = force_transmission_matrix(config.geometry, home)
    derived = {
        "cartesian_stiffness": stiffness.passive_stiffness(B, config.limbs.spring_stiffness).ravel().tolist(),
        "home_pose": [float(v) for v in home],
        "joint_stiffness": [float(v) for v in config.limbs.spring_stiffness],
    }
    return {s.name: (derived[s.name] if s.default == FROM_ARM else s.default) for s in STIFFNESS_CONTROLLER_PARAMETERS}


def joint_preload(config: ArmConfig, home_pose: Sequence[float], wrench: Sequence[float]) -> tuple[float, ...]:
    """Limb preload f_des = B^-1 w with B at the home pose (constant, as eq 47 takes it)."""
    # Sugar & Kumar 2002, eq 41 inverted; eq 47
    B = force_transmission_matrix(config.geometry, home_pose)
    return tuple(float(v) for v in stiffness.limb_forces_for_wrench(B, wrench))


class StiffnessControllerCore(StreamedTargets):
    """The controller of Sugar & Kumar 2002, sec 3.2 with the safety layer around it."""

    def __init__(self, config: ArmConfig, parameters: Mapping[str, Any] | None = None) -> None:
        self.config = config
        limbs = config.limbs
        self._k_act = tuple(float(v) for v in limbs.spring_stiffness)
        self._d = tuple(float(v) for v in limbs.free_length)
        self._stroke = (limbs.stroke_min, limbs.stroke_max)
        self._max_speed = limbs.max_speed
        self._stiffness_law = stiffness_law.StiffnessLaw(config)
        self._fk = self._stiffness_law.fk
        self._home_checker = HomePoseChecker(config, self._fk, self._stiffness_law.min_determinant)
        self._home_tuple = tuple(float(v) for v in config.geometry.home_pose)

        params = default_parameters(config)
        params.update({name: plain_value(value) for name, value in (parameters or {}).items()})
        self.params: dict[str, Any] = {}
        self._pose: tuple[float, float, float] = self._home_tuple
        self._cond_pose: tuple[float, float, float] | None = None
        self._cond = math.inf
        result, terms = self._check_update(params, params)
        if not result.successful:
            raise ValueError(result.reason)
        self._t = 0.0  # sample clock [s]: advanced by each accepted limb state (see step)
        self._ramp = StiffnessRamp(params["cartesian_stiffness"])
        self._commit(params, params, terms)
        # ---- issue 18: Cartesian damping beside K (damping_channel.py) ----
        self._damping = DampingChannel(config)
        damping_ok, damping_reason = self._damping.check(self.params, self.params)
        if not damping_ok:
            raise ValueError(damping_reason)
        self._damping.accept(0.0, 0.0)
        # ---- end issue 18 ----

        self._drops = dict.fromkeys(safety.DROP_REASONS, 0)
        self.cycles = 0
        self._restart = True  # next valid sample starts bumplessly from the measured state
        self._holding = False
        self._last_input_time: float | None = None
        self._last_stamp: int | None = None
        self._period: float | None = None  # sample period of the input, from its stamps [s]
        self._prev: list[float] | None = None
        self._blend_from: list[float] | None = None
        self._blend_t0 = 0.0
        self._lengths: tuple[float, float, float] = (math.nan,) * 3
        self._forces: tuple[float, float, float] = (math.nan,) * 3
        self._k: Rows = ((math.nan,) * 3,) * 3  # type: ignore[assignment]
        self._stroke_hit = [False, False, False]
        self._speed_hit = [False, False, False]
        self._update_version = 0  # +1 by every committed update or streamed target (PrevalidatedUpdate)
        self._prevalidated: PrevalidatedUpdate | None = None
        self._init_streams()

    # ---- parameters -------------------------------------------------------------------------
    def _commit(self, params: dict[str, Any], changes: Mapping[str, Any], terms: HomeTerms | None) -> None:
        """Make a validated parameter set current: assignments of values computed beforehand only."""
        law_changed = bool(self.params) and any(
            name in changes and changes[name] != self.params[name]
            for name in ("mode", "home_pose", "preload_wrench", "joint_stiffness")
        )
        self.params = params
        self._mode = params["mode"]
        if terms is not None:
            self._home_lengths, self._joint_preload = terms.lengths, terms.preload
        self._zero_preload = (0.0, 0.0, 0.0)
        self._limb_k = tuple(float(v) for v in params["joint_stiffness"])
        self._ramp_time = float(params["stiffness_ramp_time"])
        self._timeout = float(params["input_timeout"])
        if "cartesian_stiffness" in changes:
            self._ramp.retarget(params["cartesian_stiffness"], self._t, self._ramp_time)
        if law_changed and self._prev is not None:
            self._start_blend(list(self._prev), self._t)

    def current_condition_number(self) -> float:
        """cond(B) at the last measured pose (home before any input), cached per pose."""
        if self._cond_pose != self._pose:
            try:
                rows = self._fk.transmission_rows(*self._pose)  # scalar B: the status asks at 50 Hz
                self._cond = condition_number_of_rows(rows)
            except (KinematicsError, ZeroDivisionError):
                self._cond = math.inf
            self._cond_pose = self._pose
        return self._cond

    def _condition_certainly_within(self, limit: float) -> bool:
        """cond(B) at the measured pose certainly within `limit` (closed form; the SVD of
        current_condition_number only when it may not be: a moving arm is at a new pose every cycle)."""
        if self._cond_pose == self._pose:  # computed at this pose already
            return not safety.is_near_singular(self._cond, limit)
        try:
            return bool(matrix3.condition_within(self._home_checker.kinematics.transmission_rows(*self._pose), limit))
        except (KinematicsError, ZeroDivisionError):
            return False

    def _validate(self, candidate: Mapping[str, Any], changes: Mapping[str, Any],
                  terms: HomeTerms | None = None) -> UpdateResult:
        """The verdict of _check_update alone (the streamed targets validate with it, their terms computed)."""
        return self._check_update(candidate, changes, terms)[0]

    def _check_update(
        self, candidate: Mapping[str, Any], changes: Mapping[str, Any], terms: HomeTerms | None = None
    ) -> tuple[UpdateResult, HomeTerms | None]:
        """Check a candidate parameter set; `changes` names what differs from the current one.

        Returns the verdict and, when home_pose or preload_wrench changed, the loop's terms computed
        from them (so that applying the update computes nothing that could fail)."""
        for name, value in changes.items():
            if name not in _SPECS:
                return UpdateResult(False, f"{name} is not a parameter of the stiffness controller."), None
            reason = check_value(_SPECS[name], value)
            if reason:
                return UpdateResult(False, reason), None
        if "home_pose" in changes:
            reason = self._home_checker.check(candidate["home_pose"])
            if reason:
                return UpdateResult(False, reason), None
        if terms is None and ("home_pose" in changes or "preload_wrench" in changes):
            terms = self._home_checker.terms(candidate["home_pose"], candidate["preload_wrench"])
        if "joint_stiffness" in changes:
            for i, (k, k_act) in enumerate(zip(candidate["joint_stiffness"], self._k_act, strict=True)):
                if not 0.0 < k <= k_act:
                    return UpdateResult(
                        False,
                        f"joint_stiffness[{i}] = {k} N/m must be in (0, {k_act}] N/m: a series-elastic limb "
                        "cannot be stiffer than its spring (Sugar & Kumar 2002, eq 25).",
                    ), None
        # K is mapped at the pose the arm is at, its stroke envelope taken about the equilibrium X_o it acts
        # about (Sugar & Kumar 2002, eq 47): a new home_pose (or streamed target) re-checks it
        rechecks = ("cartesian_stiffness", "mode", "preload_wrench", "stiffness_envelope", "home_pose")
        if candidate["mode"] in ("cartesian_stiffness", "force") and any(name in changes for name in rechecks):
            preload = terms.preload if terms is not None else self._joint_preload  # terms at construction
            return self._validate_stiffness(
                candidate["cartesian_stiffness"], candidate,  # 9 floats (check_value, plain_value): no array
                preload if candidate["mode"] == "force" else None, self._equilibrium_for(candidate, changes),
            ), terms
        return UpdateResult(True), terms

    def _equilibrium_for(self, candidate: Mapping[str, Any], changes: Mapping[str, Any]) -> Sequence[float]:
        """X_o a candidate K acts about: a home_pose being set, else the streamed target in force, if any."""
        streamed = getattr(self, "_equilibrium", None)  # (not yet at construction)
        return candidate["home_pose"] if "home_pose" in changes or streamed is None else streamed.target

    def _validate_stiffness(
        self, K: Sequence[float], candidate: Mapping[str, Any], preload: Sequence[float] | None,
        equilibrium: Sequence[float],
    ) -> UpdateResult:
        """K must pass the arm's achievability check at the current pose (its stroke envelope about the
        equilibrium) and not stiffen a near-singular arm."""
        # Near-singular poses follow this controller's own rule (refuse only stiffening, below): no condition limit here.
        check = stiffness.check_stiffness_request(
            K,
            self.config,
            self._pose,
            home_pose=equilibrium,
            envelope=candidate["stiffness_envelope"],
            preload=preload,
            symmetry_tolerance=float(candidate["symmetry_tolerance"]),
            max_condition=math.inf,
            kinematics=self._home_checker.kinematics,
        )
        if not check.ok:
            return UpdateResult(False, check.reason)
        limit = float(candidate["max_condition_number"])
        if self.params and not self._condition_certainly_within(limit):  # (else: compare with the K in force)
            cond = self.current_condition_number()
            if safety.is_near_singular(cond, limit) and safety.raises_stiffness(np.reshape(K, (3, 3)),
                                                                                self._ramp.target):
                return UpdateResult(
                    False,
                    f"the arm is near a singular pose (cond(B) = {cond:.4g} > max_condition_number {limit:.4g}); "
                    "only updates that do not stiffen it are accepted until it moves away.",
                )
        # Accepted, perhaps with a caveat (e.g. not passive in every direction) the caller should see.
        return UpdateResult(True, "; ".join(check.notes))

    def request_update(self, changes: Mapping[str, Any], now: float) -> UpdateResult:
        """Validate `changes` (name -> value) as a whole; apply them all or nothing.

        Never raises: explicit checks refuse every value they know to be bad, and a last-line guard
        turns anything unforeseen into a refusal naming the exception (`internal_error`, a bug), with
        the state restored. `now` (wall clock) is not needed: ramps start at the sample clock.
        Exactly the changes of a still-fresh prevalidate() verdict are committed without checking twice."""
        return self._guarded(self._request_update, changes)

    def prevalidate(self, changes: Mapping[str, Any]) -> UpdateResult:
        """The verdict request_update would give `changes` now, changing nothing the loop uses: kept (when
        accepted) for a request_update of exactly these changes while the state it was reached against
        holds (update_checks.PrevalidatedUpdate), so a stream can split checking and committing between
        two cycles' slack. Never raises (the same last-line guard)."""
        return self._guarded(self._prevalidate, changes)

    def _guarded(self, step, changes: Mapping[str, Any]) -> UpdateResult:
        saved, saved_ramp = dict(self.__dict__), dict(self._ramp.__dict__)
        try:
            return step(changes)
        except Exception as exc:  # noqa: BLE001 - the last line of defence of the update path
            self.__dict__.clear()
            self.__dict__.update(saved)
            self._ramp.__dict__.clear()
            self._ramp.__dict__.update(saved_ramp)
            self._prevalidated = None
            error = f"{type(exc).__name__}: {exc}"
            names = ", ".join(sorted(str(n) for n in changes))
            return UpdateResult(
                False,
                f"internal error while checking {names}: {error}. Nothing was changed; this is a bug of the "
                "stiffness controller (please report it with the values sent).",
                error,
            )

    def _verdict_state(self) -> tuple:
        """What a verdict depends on besides the parameters' version: the streamed targets X_o and w the
        damping and K are checked about, and f_des (the preload K is checked with in force mode)."""
        return (self._equilibrium.target, self._wrench.target, self._joint_preload)

    def _prevalidate(self, changes: Mapping[str, Any]) -> UpdateResult:
        self._prevalidated = None
        changes, candidate, result, terms = self._full_verdict(changes)
        if result.successful:
            self._prevalidated = PrevalidatedUpdate(changes, candidate, terms, result, self._update_version,
                                                    self.cycles, self._verdict_state())
        return result

    def _full_verdict(self, changes: Mapping[str, Any]) -> tuple[dict, dict, UpdateResult, HomeTerms | None]:
        """Every check of an update: (plain changes, candidate parameters, verdict, the loop's terms)."""
        changes = {name: plain_value(value) for name, value in changes.items()}
        candidate = dict(self.params)
        candidate.update(changes)
        result, terms = self._check_update(candidate, changes)
        if result.successful:
            # issue 18: D checked at the equilibrium in force (a streamed target_pose moves it)
            damping_ok, damping_note = self._damping.check(self._at_streamed_targets(candidate, changes), changes)
            if not damping_ok:
                return changes, candidate, UpdateResult(False, damping_note), terms
            if damping_note:
                result = UpdateResult(True, "; ".join(r for r in (result.reason, damping_note) if r))
        return changes, candidate, result, terms

    def _request_update(self, changes: Mapping[str, Any]) -> UpdateResult:
        token, self._prevalidated = getattr(self, "_prevalidated", None), None
        plain = {name: plain_value(value) for name, value in changes.items()}
        if token is not None and token.holds_for(plain, self._update_version, self.cycles, self._verdict_state()):
            changes, candidate, result, terms = token.changes, dict(token.candidate), token.result, token.terms
            # the damping verdict is remembered per input (cheap again): it arms the D that accept() applies
            damping_ok, _ = self._damping.check(self._at_streamed_targets(candidate, changes), changes)
            if not damping_ok:  # (cannot differ for the same inputs: the full path decides if it does)
                changes, candidate, result, terms = self._full_verdict(plain)
        else:
            changes, candidate, result, terms = self._full_verdict(plain)
        if result.successful:
            self._commit(candidate, changes, terms)
            self._streams_follow_parameters(changes)  # streamed targets: a parameter set overrides them
            self._damping.accept(self._t, self._ramp_time)  # issue 18: ramped like K, on the sample clock
            self._update_version += 1
        return result

    # ---- control cycle ----------------------------------------------------------------------
    def drop(self, kind: str) -> None:
        """Count an input that was not used."""
        self._drops[kind] = self._drops.get(kind, 0) + 1

    def _start_blend(self, start: list[float], t: float) -> None:
        self._blend_from = start
        self._blend_t0 = t

    def _sample_step(self, stamp_ns: int, now: float) -> float:
        """Sample-clock step [s] of a sample: its stamp's step from the last accepted one, but a gap
        (samples lost, or skipped by a source that fell behind) counts as at most GAP_PERIODS sample
        periods, so it never makes a blend or ramp jump; the wall clock's step when the stamp repeats
        (unstamped input); 0 after a (re)start; at most input_timeout. Updates the period estimate
        (also from a sample then dropped for its kinematics: its stamp is as good)."""
        last = self._last_stamp
        if last is None:
            return 0.0
        dt = (stamp_ns - last) * 1e-9
        if dt > 0.0:
            # the sample period: the smallest recent stamp step, let grow 1 % a sample (a slower source)
            period = self._period
            period = dt if period is None or dt < period * PERIOD_GROWTH else period * PERIOD_GROWTH
            self._period = period
            if dt > GAP_PERIODS * period:
                dt = GAP_PERIODS * period
        elif self._last_input_time is not None:
            dt = now - self._last_input_time
        return 0.0 if dt < 0.0 else self._timeout if dt > self._timeout else dt

    def step(
        self, lengths: Sequence[float], forces: Sequence[float], stamp_ns: int, now: float
    ) -> ControlOutput | None:
        """One cycle: setpoints for a validated limb state (None when it was dropped and counted).

        `stamp_ns` times the ramps, blends and speed clamp; `now` (wall clock) the stale-input check."""
        last = self._last_stamp
        if last is not None and stamp_ns < last:  # safety.is_out_of_order, written out (1 kHz)
            self.drop("out_of_order")
            return None
        dt = self._sample_step(stamp_ns, now)
        t = self._t + dt
        if self._streams_moving:  # streamed targets: equilibrium and preload ramp toward them
            self._advance_streams(t)  # by the sample clock, as every ramp here
        try:
            law, pose = self._law(lengths, t)
        except SingularityError:
            self.drop("singular")
            return None
        except KinematicsError:
            self.drop("no_assembly")
            return None
        if self._damping.active and (self._mode == "cartesian_stiffness" or self._mode == "force"):  # issue 18
            law = self._damping.apply(law, lengths, stamp_ns, now, t)
        self._t = t
        self._pose = pose
        self._last_stamp = stamp_ns
        self._last_input_time = now
        self._lengths = (lengths[0], lengths[1], lengths[2])
        self._forces = (forces[0], forces[1], forces[2])
        if self._restart:
            self._start_blend(self._restart_point(lengths, forces), t)
            self._restart = self._holding = False
        if self._blend_from is not None:
            s = (t - self._blend_t0) / self._ramp_time if self._ramp_time > 0.0 else 1.0
            if s >= 1.0:
                self._blend_from = None
            else:
                law = safety.blend_setpoints(self._blend_from, law, s)
        lo, hi = self._stroke
        r, self._stroke_hit, self._speed_hit = safety.clamp_and_limit(law, self._prev, lo, hi, self._max_speed * dt)
        self._prev = r
        self.cycles += 1
        return ControlOutput(r, self._stroke_hit, self._speed_hit)

    def _restart_point(self, lengths: Sequence[float], forces: Sequence[float]) -> list[float]:
        """Where a (re)start begins: the held setpoint when the actuators are still there, else the measured r.

        After a stall the servos have been tracking the held setpoint: starting from it keeps their command
        continuous (starting from the measured r would step it by their tracking error). A start-up, or a
        source that comes back with the actuators elsewhere (a restarted driver), starts from where they are.
        """
        present = list(safety.measured_actuator_positions(lengths, forces, self._k_act, self._d))
        held = self._prev if self._holding else None
        if held is not None and all(abs(present[i] - held[i]) <= RESUME_FROM_HOLD_TOLERANCE for i in range(3)):
            present = list(held)
        self._prev = present
        return present

    def _law(self, lengths: Sequence[float], t: float) -> tuple[Sequence[float], tuple[float, float, float]]:
        """Unclamped r_des of the current mode at sample time `t` and the pose (forward kinematics)."""
        mode = self._mode
        if mode == "cartesian_stiffness" or mode == "force":
            preload = self._joint_preload if mode == "force" else self._zero_preload
            r, self._k, _, pose = self._stiffness_law.setpoints_from_rows(
                lengths, self._ramp.rows(t), preload, self._home_lengths
            )
            return r, pose
        pose = self._fk.solve(lengths[0], lengths[1], lengths[2])
        if mode == "passive":
            return [0.0, 0.0, 0.0], pose
        k, home, k_act, d = self._limb_k, self._home_lengths, self._k_act, self._d
        return [stiffness.single_limb_setpoint(lengths[i], k[i], k_act[i], d[i], 0.0, home[i]) for i in range(3)], pose

    def check_input(self, now: float) -> bool:
        """Stale-input watchdog: True while limb_states are stale; entering it holds the actuators."""
        if not safety.is_stale(self._last_input_time, now, self._timeout):
            return False
        if not self._holding and self._prev is not None:
            self._holding = True
        self._restart = True
        self._last_stamp = None  # a restarted source may start its stamps again
        self._blend_from = None
        return True

    @property
    def holding(self) -> bool:
        return self._holding

    def hold_setpoints(self) -> list[float] | None:
        """Where the actuators are held while the input is stale (the last setpoint sent)."""
        return list(self._prev) if self._holding and self._prev is not None else None

    # ---- status -----------------------------------------------------------------------------
    @property
    def dropped_inputs(self) -> int:
        return sum(self._drops.values())

    def snapshot(self, now: float) -> ControllerSnapshot:
        """Status of the controller at `now`."""
        stale = safety.is_stale(self._last_input_time, now, self._timeout)
        cond = self.current_condition_number()
        fault, level = "", 0
        if self._last_input_time is None:
            fault, level = "waiting for limb_states: no valid sample received yet", 1
        elif stale:
            age = now - self._last_input_time
            fault, level = (
                f"limb_states stale: last valid sample {age:.3f} s ago > input_timeout {self._timeout} s; "
                "actuators held where they are",
                2,
            )
        elif safety.is_near_singular(cond, float(self.params["max_condition_number"])):
            fault, level = (
                f"near-singular pose: cond(B) = {cond:.4g} > max_condition_number "
                f"{self.params['max_condition_number']}; stiffer updates are refused",
                1,
            )
        return ControllerSnapshot(
            mode="hold" if self._holding else self._mode,
            # rows of plain floats flattened: the status asks at 50 Hz, arrays cost more than the rest
            target_stiffness=[v for row in self._ramp.target_rows for v in row],
            applied_stiffness=[v for row in self._ramp.rows(self._t) for v in row],
            joint_stiffness=[float(v) for row in self._k for v in row],
            actuator_setpoints=list(self._prev) if self._prev is not None else [math.nan] * 3,
            limb_lengths=list(self._lengths),
            limb_forces=list(self._forces),
            condition_number=cond,
            stroke_saturated=list(self._stroke_hit),
            speed_saturated=list(self._speed_hit),
            input_stale=stale,
            cycles=self.cycles,
            dropped_inputs=self.dropped_inputs,
            fault=fault,
            level=level,
            drops=dict(self._drops),
            target_damping=self._damping.damping_values(),
        )
