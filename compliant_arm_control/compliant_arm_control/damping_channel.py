"""The stiffness controller's damping: `cartesian_damping` or `damping_ratio`, validated, ramped, applied.

The controller core calls three things: `check(candidate, changes)` after K passed its own check,
`accept(now, ramp_time)` once the update is applied, and, only while `active`, `apply(r, lengths,
stamp_ns, now)` in its cycle: the velocity filter and one 3x3 matrix-vector product
(impedance.DampingTerm). With zero damping `active` is False and the cycle is exactly the K-only one.
The joint damping, scaled by K_act^-1, is ramped linearly like K (RowsRamp: plain floats, since a
stream of target poses keeps it ramping in every cycle).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .arm_config import ArmConfig
from .controller_parameters import STIFFNESS_CONTROLLER_PARAMETERS, spec_table
from .damping import check_damping_request, check_damping_values, damping_from_ratio, effective_mass
from .damping_fast import FastDampingCheck
from .impedance import DampingTerm
from .stiffness import limb_forces_for_wrench
from .transmission import force_transmission_matrix

# Parameters whose change can change D (damping_ratio depends on K and home) or its limit.
TRIGGERS = frozenset({
    "cartesian_damping", "damping_ratio", "cartesian_stiffness", "home_pose", "preload_wrench",
    "stiffness_envelope", "symmetry_tolerance", "mode",
})
DAMPED_MODES = ("cartesian_stiffness", "force")
Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
MAX_SAMPLE_GAP = 0.05  # s: a longer gap between limb states restarts the velocity filter
_SPECS = spec_table(STIFFNESS_CONTROLLER_PARAMETERS)


def requested_damping(candidate: Mapping[str, Any], config: ArmConfig) -> tuple[list[float] | None, str]:
    """The D a parameter set asks for (from cartesian_damping or damping_ratio, 9 floats row-major), or why
    it is ambiguous."""
    ratio = [float(v) for v in candidate.get("damping_ratio", _SPECS["damping_ratio"].default)]
    D = [float(v) for v in candidate.get("cartesian_damping", _SPECS["cartesian_damping"].default)]
    used = [v >= 0.0 for v in ratio]
    if not any(used):
        return D, ""
    if not all(used):
        return None, (f"damping_ratio = {ratio} mixes set (>= 0) and unset (< 0) axes; give three ratios >= 0 "
                      "(x, y, theta), or [-1, -1, -1] to use cartesian_damping instead")
    if any(D):
        return None, (f"cartesian_damping = {D} and damping_ratio = {ratio} are both set; D would "
                      "be ambiguous: set cartesian_damping to zeros to use damping_ratio, or damping_ratio to "
                      "[-1, -1, -1] to use cartesian_damping")
    K = np.reshape(candidate["cartesian_stiffness"], (3, 3))
    return damping_from_ratio(ratio, K, effective_mass(config, candidate["home_pose"])).ravel().tolist(), ""


def command_damping_changes(values: Sequence[float], params: Mapping[str, Any]) -> tuple[dict[str, list[float]], str]:
    """The parameter changes a stiffness_command's `damping` field asks for, or why it cannot be used.

    Empty: none (the D in force stays, as before the field existed). 9 values: cartesian_damping, plus
    damping_ratio unset when a ratio is in force (the message gives D itself); none when that D is
    already in force. Validation and the ramp are the parameters' own."""
    if len(values) == 0:
        return {}, ""
    if len(values) != 9:
        return {}, (f"damping has {len(values)} values; give 9 (D row-major in (x, y, theta), SI) or none to keep "
                    "the damping in force")
    D = [float(v) for v in values]
    changes: dict[str, list[float]] = {}
    if any(float(v) >= 0.0 for v in params["damping_ratio"]):
        changes["damping_ratio"] = [-1.0, -1.0, -1.0]
    if changes or D != [float(v) for v in params["cartesian_damping"]]:
        changes["cartesian_damping"] = D
    return changes, ""


class RowsRamp:
    """A 3x3 matrix interpolated linearly from its value when a target arrives to that target, in plain
    floats: `at(t)` is 9 multiply-adds (StiffnessRamp.rows costs about 15 us a cycle, and a stream of
    target poses with D in force retargets this one every 10 ms, so it runs in nearly every cycle)."""

    def __init__(self) -> None:
        self.target_rows: Rows = _rows((0.0,) * 9)
        self._from = self._delta = (0.0,) * 9
        self._t0, self._rate, self._t_end = 0.0, 0.0, -math.inf

    @property
    def target(self) -> np.ndarray:
        return np.array(self.target_rows)

    def retarget(self, matrix: Any, now: float, duration: float) -> None:
        """Start from the value at `now` toward `matrix` (3x3, rows or array) over `duration` seconds
        (at once when <= 0)."""
        start = tuple(v for row in self.at(now) for v in row)
        end = tuple(float(v) for row in matrix for v in row)
        self.target_rows = _rows(end)
        self._from, self._delta = start, tuple(b - a for a, b in zip(start, end, strict=True))
        self._t0 = now
        self._rate = 1.0 / duration if duration > 0.0 else 0.0
        self._t_end = now + duration if duration > 0.0 else -math.inf

    def done(self, now: float) -> bool:
        return now >= self._t_end

    def at(self, now: float) -> Rows:
        """The rows at `now` (the target's own tuple once the ramp is over)."""
        if now >= self._t_end:
            return self.target_rows
        s = (now - self._t0) * self._rate
        s = s if s > 0.0 else 0.0
        f, d = self._from, self._delta
        return ((f[0] + s * d[0], f[1] + s * d[1], f[2] + s * d[2]), (f[3] + s * d[3], f[4] + s * d[4], f[5] + s * d[5]),
                (f[6] + s * d[6], f[7] + s * d[7], f[8] + s * d[8]))


def _rows(flat: Sequence[float]) -> Rows:
    return (tuple(flat[0:3]), tuple(flat[3:6]), tuple(flat[6:9]))  # type: ignore[return-value]


def _verdict_inputs(candidate: Mapping[str, Any], D: Sequence[float]) -> tuple:
    """Everything the damping verdict on `candidate` depends on besides the arm: D, K, the pose it is
    mapped at (home_pose: the equilibrium), the envelope, the tolerance, the mode, and in force mode the
    preload wrench (the actuators' rest position). The cache key of the last verdict."""
    mode = candidate["mode"]
    return (tuple(D), tuple(float(v) for v in candidate["cartesian_stiffness"]),
            tuple(float(v) for v in candidate["home_pose"]), tuple(float(v) for v in candidate["stiffness_envelope"]),
            float(candidate["symmetry_tolerance"]), mode,
            tuple(float(v) for v in candidate["preload_wrench"]) if mode == "force" else None)


class DampingChannel:
    """D (target), its joint damping K_act^-1 c ramped like K (RowsRamp), and the per-sample term."""

    def __init__(self, config: ArmConfig) -> None:
        self.config = config
        self._kact = tuple(float(v) for v in config.limbs.spring_stiffness)
        self._term = DampingTerm(config.limbs.spring_stiffness)
        self._ramp = RowsRamp()
        self._fast = FastDampingCheck(config)
        self._pending: tuple[Rows, Rows] | None = None
        self._last_verdict: tuple[tuple, tuple[bool, str], tuple[Rows, Rows] | None] | None = None
        self._target_zero = True
        self._ramping = False
        self._last_stamp: int | None = None
        self._last_time = math.nan
        self._D: Rows = _rows((0.0,) * 9)  # Cartesian damping in force (the ramp's target) [SI]
        self.active = False

    def share_kinematics(self, kinematics) -> None:
        """Ask `kinematics` (lengths / transmission_rows of the arm, e.g. the update path's memo) for B."""
        self._fast.kinematics = kinematics

    @property
    def D(self) -> np.ndarray:
        """The Cartesian damping in force (the ramp's target) [SI], 3x3."""
        return np.array(self._D)

    def damping_values(self) -> list[float]:
        """D as 9 floats, row-major (the status reports it at 50 Hz: no array)."""
        return [v for row in self._D for v in row]

    def check(self, candidate: Mapping[str, Any], changes: Mapping[str, Any]) -> tuple[bool, str]:
        """Validate the damping of `candidate` (K already accepted); remember it for accept().

        Never raises: a value the checks cannot handle is a refusal that says so."""
        self._pending = None
        try:
            return self._check(candidate, changes)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            return False, f"cartesian_damping / damping_ratio could not be checked ({exc}); nothing changed"

    def _check(self, candidate: Mapping[str, Any], changes: Mapping[str, Any]) -> tuple[bool, str]:
        if TRIGGERS.isdisjoint(changes):
            return True, ""
        D, reason = requested_damping(candidate, self.config)
        if D is None:
            return False, reason
        if not any(D) and self._target_zero and not self.active:
            return True, ""  # K-only: nothing to check, nothing to ramp
        source = "damping_ratio" if any(v >= 0.0 for v in candidate["damping_ratio"]) else "cartesian_damping"
        # a D that changed nothing itself is refused for what the update would make of it
        by = "" if source in changes else f"{', '.join(sorted(changes))}: with the {source} in force, "
        key = _verdict_inputs(candidate, D)
        last = self._last_verdict
        if last is not None and last[0] == key:  # nothing the verdict depends on changed (the wording may)
            ok, note = last[1]
            if not ok:
                return False, f"{by}{source}: {note}"
            self._pending = last[2]
            return True, note
        (ok, note), pending = self._verdict(candidate, D)
        self._last_verdict = (key, (ok, note), pending)
        if not ok:
            return False, f"{by}{source}: {note}"
        self._pending = pending
        return True, note

    def _verdict(self, candidate: Mapping[str, Any], D: list[float]) -> tuple[tuple[bool, str], tuple[Rows, Rows] | None]:
        """((accepted, refusal reason or notes), (D, c) to apply) for D beside candidate's K at its home_pose:
        the plain-float FastDampingCheck when it is sure, check_damping_request otherwise (it words refusals)."""
        tolerance = float(candidate["symmetry_tolerance"])
        zero = _rows((0.0,) * 9)
        if candidate["mode"] not in DAMPED_MODES:  # passive / single_limb: D is kept, not applied
            reason = check_damping_values(D, tolerance)
            return (not reason, reason), (None if reason else (_rows(D), zero))
        force = candidate["mode"] == "force"
        c = self._fast.joint_damping_if_accepted(
            D, [float(v) for v in candidate["cartesian_stiffness"]], [float(v) for v in candidate["home_pose"]],
            candidate["stiffness_envelope"], [float(v) for v in candidate["preload_wrench"]] if force else None,
            tolerance)
        if c is not None:
            return (True, ""), (_rows(D), c)
        check = check_damping_request(
            D, self.config, np.reshape(candidate["cartesian_stiffness"], (3, 3)), candidate["home_pose"],
            envelope=candidate["stiffness_envelope"],
            preload=self._preload(candidate) if force else None,
            symmetry_tolerance=tolerance,
        )
        if not check.ok:
            return (False, f"{check.reason} (docs/damping.md)"), None
        return (True, "; ".join(check.notes)), (_rows(D), tuple(map(tuple, check.joint_damping.tolist())))

    def _preload(self, candidate: Mapping[str, Any]) -> np.ndarray:
        """Force mode's joint preload f_des = B^-1 w at home (as the core computes it, eq 47)."""
        B = force_transmission_matrix(self.config.geometry, candidate["home_pose"])
        return limb_forces_for_wrench(B, candidate["preload_wrench"])

    def accept(self, now: float, ramp_time: float) -> None:
        """Ramp to the damping of the last successful check from sample time `now` (nothing when there was none)."""
        if self._pending is None:
            return
        D, c = self._pending
        self._pending = None
        kact = self._kact
        scaled = tuple(tuple(v / kact[i] for v in c[i]) for i in range(3))  # the setpoint offset is -K_act^-1 c l'
        if scaled == self._ramp.target_rows and D == self._D:
            return  # nothing changes (a streamed target that leaves c as it is): no ramp to run
        if not self.active:
            self._term.reset()
            self._last_stamp = None
        self._D = D
        self._target_zero = not any(v for row in scaled for v in row)
        self._ramp.retarget(scaled, now, ramp_time)
        self._term.rows = self._ramp.at(now)
        self._ramping = not self._ramp.done(now)
        self.active = self._ramping or not self._target_zero

    def apply(self, setpoints: Sequence[float], lengths: Sequence[float], stamp_ns: int, now: float,
              t: float) -> list[float]:
        """setpoints - K_act^-1 c l'_f for this sample (call only while `active`).

        The velocity is differenced over the true stamp step (a capped step would overstate it after
        lost samples); the ramp runs on the controller's sample clock `t`, as K's does."""
        # Sugar & Kumar 2002, eq 47 with f_des gaining -B^-1 D X' = -c l'
        last = self._last_stamp
        dt = (stamp_ns - last) * 1e-9 if last is not None else math.nan
        if not dt > 0.0:  # unstamped input: the arrival clock
            dt = now - self._last_time
        if not dt <= MAX_SAMPLE_GAP:
            dt = math.nan  # a restart, not a velocity
        self._last_stamp, self._last_time = stamp_ns, now
        if self._ramping:  # rows only change during a ramp
            self._term.rows = self._ramp.at(t)
            if self._ramp.done(t):
                self._ramping = False
                self.active = not self._target_zero
        off = self._term.update(lengths, dt)
        return [setpoints[0] + off[0], setpoints[1] + off[1], setpoints[2] + off[2]]

