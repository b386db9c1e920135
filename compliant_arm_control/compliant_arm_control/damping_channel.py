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
from .impedance import DampingTerm
from .stiffness import limb_forces_for_wrench
from .transmission import force_transmission_matrix

# Parameters whose change can change D (damping_ratio depends on K and home) or its limit.
TRIGGERS = frozenset({
    "cartesian_damping", "damping_ratio", "cartesian_stiffness", "home_pose", "preload_wrench",
    "stiffness_envelope", "symmetry_tolerance", "mode",
})
DAMPED_MODES = ("cartesian_stiffness", "force")
MAX_SAMPLE_GAP = 0.05  # s: a longer gap between limb states restarts the velocity filter
_SPECS = spec_table(STIFFNESS_CONTROLLER_PARAMETERS)


def requested_damping(candidate: Mapping[str, Any], config: ArmConfig) -> tuple[np.ndarray | None, str]:
    """The D a parameter set asks for (from cartesian_damping or damping_ratio), or why it is ambiguous."""
    ratio = [float(v) for v in candidate.get("damping_ratio", _SPECS["damping_ratio"].default)]
    D = np.reshape([float(v) for v in candidate.get("cartesian_damping", _SPECS["cartesian_damping"].default)],
                   (3, 3))
    used = [v >= 0.0 for v in ratio]
    if not any(used):
        return D, ""
    if not all(used):
        return None, (f"damping_ratio = {ratio} mixes set (>= 0) and unset (< 0) axes; give three ratios >= 0 "
                      "(x, y, theta), or [-1, -1, -1] to use cartesian_damping instead")
    if np.any(D):
        return None, (f"cartesian_damping = {D.ravel().tolist()} and damping_ratio = {ratio} are both set; D would "
                      "be ambiguous: set cartesian_damping to zeros to use damping_ratio, or damping_ratio to "
                      "[-1, -1, -1] to use cartesian_damping")
    K = np.reshape(candidate["cartesian_stiffness"], (3, 3))
    return damping_from_ratio(ratio, K, effective_mass(config, candidate["home_pose"])), ""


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
        self.target = np.zeros((3, 3))
        self._target_rows = _rows(self._flat(self.target))
        self._from = self._delta = (0.0,) * 9
        self._t0, self._rate, self._t_end = 0.0, 0.0, -math.inf

    @staticmethod
    def _flat(matrix: np.ndarray) -> tuple[float, ...]:
        return tuple(float(v) for v in np.ravel(matrix))

    def retarget(self, matrix: np.ndarray, now: float, duration: float) -> None:
        """Start from the value at `now` toward `matrix` over `duration` seconds (at once when <= 0)."""
        start = tuple(v for row in self.at(now) for v in row)
        self.target = np.array(matrix, dtype=float).reshape(3, 3)
        end = self._flat(self.target)
        self._target_rows = _rows(end)
        self._from, self._delta = start, tuple(b - a for a, b in zip(start, end, strict=True))
        self._t0 = now
        self._rate = 1.0 / duration if duration > 0.0 else 0.0
        self._t_end = now + duration if duration > 0.0 else -math.inf

    def done(self, now: float) -> bool:
        return now >= self._t_end

    def at(self, now: float) -> tuple[tuple[float, float, float], ...]:
        """The rows at `now` (the target's own tuple once the ramp is over)."""
        if now >= self._t_end:
            return self._target_rows
        s = (now - self._t0) * self._rate
        s = s if s > 0.0 else 0.0
        f, d = self._from, self._delta
        return ((f[0] + s * d[0], f[1] + s * d[1], f[2] + s * d[2]), (f[3] + s * d[3], f[4] + s * d[4], f[5] + s * d[5]),
                (f[6] + s * d[6], f[7] + s * d[7], f[8] + s * d[8]))


def _rows(flat: Sequence[float]) -> tuple[tuple[float, float, float], ...]:
    return (tuple(flat[0:3]), tuple(flat[3:6]), tuple(flat[6:9]))  # type: ignore[return-value]


class DampingChannel:
    """D (target), its joint damping K_act^-1 c ramped like K (RowsRamp), and the per-sample term."""

    def __init__(self, config: ArmConfig) -> None:
        self.config = config
        self._kact = np.asarray(config.limbs.spring_stiffness, dtype=float)
        self._term = DampingTerm(config.limbs.spring_stiffness)
        self._ramp = RowsRamp()
        self._pending: tuple[np.ndarray, np.ndarray] | None = None
        self._target_zero = True
        self._ramping = False
        self._last_stamp: int | None = None
        self._last_time = math.nan
        self.D = np.zeros((3, 3))  # Cartesian damping in force (the ramp's target) [SI]
        self.active = False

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
        if not np.any(D) and self._target_zero and not self.active:
            return True, ""  # K-only: nothing to check, nothing to ramp
        source = "damping_ratio" if any(v >= 0.0 for v in candidate["damping_ratio"]) else "cartesian_damping"
        # a D that changed nothing itself is refused for what the update would make of it
        by = "" if source in changes else f"{', '.join(sorted(changes))}: with the {source} in force, "
        tolerance = float(candidate["symmetry_tolerance"])
        if candidate["mode"] not in DAMPED_MODES:  # passive / single_limb: D is kept, not applied
            reason = check_damping_values(D, tolerance)
            if reason:
                return False, f"{by}{source}: {reason}"
            self._pending = (D, np.zeros((3, 3)))
            return True, ""
        check = check_damping_request(
            D, self.config, np.reshape(candidate["cartesian_stiffness"], (3, 3)), candidate["home_pose"],
            envelope=candidate["stiffness_envelope"],
            preload=self._preload(candidate) if candidate["mode"] == "force" else None,
            symmetry_tolerance=tolerance,
        )
        if not check.ok:
            return False, f"{by}{source}: {check.reason} (docs/damping.md)"
        self._pending = (D, check.joint_damping)
        return True, "; ".join(check.notes)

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
        scaled = c / self._kact[:, None]  # the setpoint offset is -K_act^-1 c l'
        if np.array_equal(scaled, self._ramp.target) and np.array_equal(D, self.D):
            return  # nothing changes (a streamed target that leaves c as it is): no ramp to run
        if not self.active:
            self._term.reset()
            self._last_stamp = None
        self.D = D
        self._target_zero = not np.any(scaled)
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
