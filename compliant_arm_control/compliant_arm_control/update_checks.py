"""Checks of a stiffness-controller update that need the arm's kinematics; plain floats, no ROS.

The update path validates everything it computes before it applies anything: a requested home pose
must be an assembly of the arm on the branch the loop's forward kinematics solves, with every actuator
inside its stroke and B far enough from singular for B^-1 (the preload f_des = B^-1 w of Sugar & Kumar
2002, eq 47) and for the loop itself. Each check returns None or a sentence naming the value, the limit
and what would be accepted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real
from typing import Any

import numpy as np

from .arm_config import ArmConfig
from .kinematics import ForwardKinematics, KinematicsError
from .transmission import singular_motion

# A pose is the one forward kinematics finds when they agree to this [m, m, rad].
ASSEMBLY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class HomeTerms:
    """What the loop needs from home_pose and preload_wrench: l_o and f_des of eq 47."""

    lengths: tuple[float, float, float]
    preload: tuple[float, float, float]


# A verdict is committed at most this many control cycles after it was reached: the checks ran at the pose
# of the cycle before (as the one-stage path's do), one cycle older at most.
VERDICT_MAX_CYCLES = 1


@dataclass(frozen=True)
class PrevalidatedUpdate:
    """An accepted verdict of the controller core for exactly `changes`, reached against the parameters'
    version `version`, after cycle `cycles`, with the streamed state `state`: what committing it needs
    (the candidate parameters, the loop's terms, the verdict with its notes)."""

    changes: dict[str, Any]
    candidate: dict[str, Any]
    terms: HomeTerms | None
    result: Any  # controller_core.UpdateResult
    version: int
    cycles: int
    state: tuple

    def holds_for(self, changes: dict[str, Any], version: int, cycles: int, state: tuple) -> bool:
        """Still the verdict of `changes` now: the same change set, no update or streamed target committed
        since, at most VERDICT_MAX_CYCLES cycles (poses) later, the streamed state unchanged."""
        return (version == self.version and 0 <= cycles - self.cycles <= VERDICT_MAX_CYCLES
                and changes == self.changes and state == self.state)


def _fmt(values: Sequence[float]) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def _det3(rows: Sequence[Sequence[float]]) -> float:
    (a, b, c), (d, e, f), (g, h, i) = rows
    return a * (e * i - f * h) + b * (f * g - d * i) + c * (d * h - e * g)


class RecentPoseKinematics:
    """A ForwardKinematics whose limb lengths and B are remembered for the last two poses asked: a streamed
    target asks for both at its pose in four checks, and for B at the arm's pose between them."""

    def __init__(self, fk: ForwardKinematics) -> None:
        self.fk = fk
        self._lengths: dict[tuple[float, float, float], tuple[float, float, float]] = {}
        self._rows: dict[tuple[float, float, float], tuple[tuple[float, float, float], ...]] = {}

    def __call__(self, *args, **kwargs):
        return self.fk(*args, **kwargs)

    def solve(self, l1: float, l2: float, l3: float):
        return self.fk.solve(l1, l2, l3)

    def lengths(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        return _recall(self._lengths, (x, y, theta), self.fk.lengths)

    def transmission_rows(self, x: float, y: float, theta: float) -> tuple[tuple[float, float, float], ...]:
        return _recall(self._rows, (x, y, theta), self.fk.transmission_rows)


def _recall(memo: dict, pose: tuple[float, float, float], compute):
    value = memo.get(pose)
    if value is None:
        value = compute(*pose)  # (an exception is not remembered)
        if len(memo) >= 2:
            del memo[next(iter(memo))]
        memo[pose] = value
    return value


class HomePoseChecker:
    """Validates requested home poses of one arm against the limits the control loop works within."""

    def __init__(self, config: ArmConfig, fk: ForwardKinematics, min_determinant: float) -> None:
        self.kinematics = self._fk = RecentPoseKinematics(fk)  # shared by the update path's other checks
        limbs = config.limbs
        self._d = tuple(float(v) for v in limbs.free_length)
        self._stroke = (float(limbs.stroke_min), float(limbs.stroke_max))
        self._min_det = float(min_determinant)
        self._default = tuple(float(v) for v in config.geometry.home_pose)
        self._default_det = abs(_det3(fk.transmission_rows(*self._default)))

    def check(self, pose: Sequence[float]) -> str | None:
        """Why `pose` (3 finite numbers) cannot be the home pose, or None; every failed rule is named."""
        x, y, theta = (float(v) for v in pose)
        lengths = self._fk.lengths(x, y, theta)  # Sugar & Kumar 2002, eq 3–5 inverted
        problems = [
            p for p in (
                self._singularity(x, y, theta, lengths),
                self._assembly(x, y, theta, lengths),
                self._stroke_problem(lengths),
            ) if p
        ]
        if not problems:
            return None
        return (f"home_pose {_fmt(pose)} (m, m, rad) is refused: " + "; ".join(problems)
                + f". The default home_pose {_fmt(self._default)} is accepted.")

    def terms(self, pose: Sequence[float], wrench: Sequence[float]) -> HomeTerms:
        """l_o and f_des = B^-1 w at a home pose that passed check()."""
        x, y, theta = (float(v) for v in pose)
        B = np.array(self._fk.transmission_rows(x, y, theta))
        preload = np.linalg.solve(B, np.asarray(wrench, dtype=float))  # Sugar & Kumar 2002, eq 41 inverted
        return HomeTerms(self._fk.lengths(x, y, theta), tuple(float(v) for v in preload))  # type: ignore[arg-type]

    def _singularity(self, x: float, y: float, theta: float, lengths) -> str | None:
        """Singular where the loop cannot run: |det B| below the limit at which it drops limb states.

        (A pose merely past max_condition_number is the loop's own rule, at the pose the arm is at.)"""
        short = min(range(3), key=lambda i: lengths[i])
        if lengths[short] <= 1e-9:
            return f"limb {short + 1} would have zero length there, so its direction is undefined"
        rows = self._fk.transmission_rows(x, y, theta)  # Sugar & Kumar 2002, eq 6
        det = abs(_det3(rows))
        # (with |det B| >= the limit and B finite, cond(B) is finite: no SVD on the way to an acceptance)
        if not det >= self._min_det or not all(math.isfinite(v) for row in rows for v in row):
            _, why = singular_motion(np.array(rows))
            return (f"it is a singular pose (|det B| = {det:.3g} m, below the {self._min_det:.3g} m at which the "
                    f"loop drops limb states as singular; {self._default_det:.3g} m at the default home): {why}")
        return None

    def _assembly(self, x: float, y: float, theta: float, lengths) -> str | None:
        try:
            # the branch the loop solves, from home (no warm start moved: Sugar & Kumar 2002, eq 1–5)
            found = [float(v) for v in self._fk(lengths)]
        except KinematicsError as exc:
            return f"no assembly of the arm reaches it ({exc})"
        dtheta = math.remainder(found[2] - theta, 2.0 * math.pi)
        if max(abs(found[0] - x), abs(found[1] - y), abs(dtheta)) > ASSEMBLY_TOLERANCE:
            return (f"it is on another assembly branch: the limb lengths {_fmt(lengths)} m assemble at "
                    f"{_fmt(found)} on the branch the controller works on")
        return None

    def _stroke_problem(self, lengths) -> str | None:
        low, high = self._stroke
        for i, (length, d) in enumerate(zip(lengths, self._d, strict=True)):
            r = length - d  # Sugar & Kumar 2002, eq 47 at l = l_o without preload
            if not low <= r <= high:
                return (f"limb {i + 1} would be {length:.6g} m long, so its actuator would sit at r = l - d = "
                        f"{r:.4g} m, outside its stroke [{low:.4g}, {high:.4g}] m; a home pose needs limb "
                        f"{i + 1} between {d + low:.6g} and {d + high:.6g} m")
        return None


def plain_value(value: Any, *, keep_integers: bool = False) -> Any:
    """A parameter value as plain Python: numeric sequences (list, tuple, array.array, ndarray) -> list, each
    real number in it a float; anything else is returned as it is for check_value to name (never raises).

    The controller core's checks and arithmetic want floats (the default). keep_integers=True keeps the ints
    (and bools) of a sequence as they came, as rclpy typed them: what a start-up type check and its refusal
    must show (ros.parameters: "write each value with a decimal point")."""
    if type(value) is list and all(type(v) is float for v in value):
        return value.copy()  # the common case (a K of a stream): what the general loop below gives
    if isinstance(value, (str, bytes, bytearray, bool, int, float)) or value is None:
        return value
    if isinstance(value, Real) and not isinstance(value, np.bool_):  # a numpy scalar
        return float(value)
    if isinstance(value, np.ndarray) or type(value).__name__ == "array" or isinstance(value, (list, tuple)):
        try:
            items = list(value)
        except TypeError:  # a 0-d array
            return value
        return [_plain_number(v, keep_integers) for v in items]
    return value


def _plain_number(v: Any, keep_integers: bool) -> Any:
    """float(v) for a real number (not a bool; not an int with keep_integers), v itself otherwise (also
    when it overflows a float)."""
    if type(v) is float:  # the common case, before the abstract-class checks
        return v
    if isinstance(v, Real) and not isinstance(v, (bool, np.bool_)) and not (keep_integers and isinstance(v, int)):
        try:
            return float(v)
        except OverflowError:
            return v
    return v
