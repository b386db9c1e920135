"""Stiffness mapping and the stiffness control law of the arm (Sugar & Kumar 2002, sec 3.1-3.2).

Conventions: Delta W_ext = K Delta X, Delta l = B^T Delta X, limb forces F = -K_act (l - r - d) (eq 23,
positive when the spring is compressed), at rest W_ext = -B F; so with the motors still
K = B diag(K_act) B^T, and a joint stiffness k (Delta F = -k Delta l) gives K = B k B^T (eq 34).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import matrix3
from .arm_config import ArmConfig
from .kinematics import ForwardKinematics, KinematicsError, inverse_kinematics
from .refusal_advice import first_asymmetry, first_of_equals, matrix_values, passing_scale, scale_advice
from .transmission import (
    DEFAULT_MAX_CONDITION,
    check_singularity,
    force_transmission_matrix,
)

# Displacement envelope over which a requested K must be holdable within the stroke [m, m, rad].
DEFAULT_ENVELOPE = (0.01, 0.01, 0.05)
# Relative asymmetry |K_ij - K_ji| / sqrt(K_ii K_jj) tolerated in a stiffness request.
DEFAULT_SYMMETRY_TOLERANCE = 1e-6
AXES = ("x", "y", "theta")
# A limb's joint stiffness may exceed its spring's by this fraction before K is refused. The motors-still
# stiffness (the controller's default) is exactly at the limit at home, and an arm at rest sits a few
# encoder steps off it, where k_ii differs from K_act in the 5th digit: such a K is the springs' own.
JOINT_STIFFNESS_MARGIN = 1e-3
# Largest eigenvalue of K_act^-1/2 k K_act^-1/2 above which the arm is not passive in every direction.
PASSIVE_LIMIT = 1.0 + 1e-9
Rows3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _matrix(value: Any, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.size == 9:
        array = array.reshape(3, 3)
    if array.shape != (3, 3):
        raise ValueError(f"{name} must be 3x3 (or 9 values row-major), got shape {np.shape(value)}")
    return array


def _vector(value: Any, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (3,):
        raise ValueError(f"{name} must have 3 values (one per limb), got shape {array.shape}")
    return array


def joint_stiffness(B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Joint stiffness k = B^-1 K B^-T [N/m] realising Cartesian stiffness K."""
    # Sugar & Kumar 2002, eq 34
    B, K = _matrix(B, "B"), _matrix(K, "K")
    left = np.linalg.solve(B, K)  # B^-1 K
    return np.linalg.solve(B, left.T).T  # (B^-1 (B^-1 K)^T)^T = B^-1 K B^-T


def cartesian_stiffness(B: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Cartesian stiffness K = B k B^T of joint stiffness k."""
    # Sugar & Kumar 2002, eq 34 and eq 43–44 (K = J^-T k J^-1 with J = B^-T)
    B, k = _matrix(B, "B"), _matrix(k, "k")
    return B @ k @ B.T


def passive_stiffness(B: np.ndarray, spring_stiffness: Sequence[float] | np.ndarray) -> np.ndarray:
    """Stiffness with the motors still: K = B diag(K_act) B^T.

    For the square arm at home this gives Kxx 875.5 N/m, Kyy 4377.5 N/m, Kxy -875.5 N/m and
    Ktt 282.42 N m/rad, four of the paper's six nominal entries to 4 digits.  It gives
    Kxt = +222.4 N/rad and Kyt = -222.4 N/rad where the paper prints -222.4 and 1112 N/rad; the
    paper's matrix has a negative eigenvalue, so no mechanism produces it (a typo in the paper).
    """
    # Sugar & Kumar 2002, eq 34 with k = diag(K_act); sec 3.3 nominal stiffness table
    B = _matrix(B, "B")
    return (B * _vector(spring_stiffness, "spring_stiffness")) @ B.T


def limb_forces(
    lengths: Sequence[float] | np.ndarray,
    actuator_positions: Sequence[float] | np.ndarray,
    spring_stiffness: Sequence[float] | np.ndarray,
    free_length: Sequence[float] | np.ndarray,
) -> np.ndarray:
    """Limb forces F = -K_act (l - r - d) [N], positive when the spring is compressed."""
    # Sugar & Kumar 2002, eq 23 and eq 45
    return -np.asarray(spring_stiffness, dtype=float) * (
        np.asarray(lengths, dtype=float) - np.asarray(actuator_positions, dtype=float) - np.asarray(free_length, dtype=float)
    )


def single_limb_setpoint(
    l: float,  # noqa: E741 - the paper's symbol for the limb length
    k_des: float,
    k_act: float,
    d: float,
    f_des: float = 0.0,
    l_o: float = 0.0,
) -> float:
    """Actuator position r_des giving one limb the law F = -k_des (l - l_o) + f_des."""
    # Sugar & Kumar 2002, eq 25
    return (f_des + k_des * l_o + l * (k_act - k_des) - k_act * d) / k_act


def actuator_setpoints(
    k: np.ndarray,
    lengths: Sequence[float] | np.ndarray,
    spring_stiffness: Sequence[float] | np.ndarray,
    free_length: Sequence[float] | np.ndarray,
    f_des: Sequence[float] | np.ndarray,
    l_home: Sequence[float] | np.ndarray,
) -> np.ndarray:
    """r_des = K_act^-1 (f_des + (K_act - k) l + k l_o - K_act d), so that F - f_des = -k (l - l_o)."""
    # Sugar & Kumar 2002, eq 47 (from eq 45–46)
    k = _matrix(k, "k")
    length, kact = np.asarray(lengths, dtype=float), _vector(spring_stiffness, "spring_stiffness")
    d, f, lo = np.asarray(free_length, dtype=float), np.asarray(f_des, dtype=float), np.asarray(l_home, dtype=float)
    return (f + kact * length - k @ length + k @ lo - kact * d) / kact


def external_wrench(B: np.ndarray, F: Sequence[float] | np.ndarray) -> np.ndarray:
    """External wrench on the end effector at rest, W_ext = -B F (what a F/T sensor would read)."""
    # Sugar & Kumar 2002, eq 41 (the environment balances the limbs' wrench B F)
    return -_matrix(B, "B") @ np.asarray(F, dtype=float)


def limb_forces_for_wrench(B: np.ndarray, wrench_on_effector: Sequence[float] | np.ndarray) -> np.ndarray:
    """Limb forces F whose combined wrench on the end effector is the given one: F = B^-1 W."""
    # Sugar & Kumar 2002, eq 41 inverted
    return np.linalg.solve(_matrix(B, "B"), np.asarray(wrench_on_effector, dtype=float))


@dataclass(frozen=True)
class StiffnessCheck:
    """Verdict on a requested Cartesian stiffness: ok, a sentence saying why not, and k when computed."""

    ok: bool
    reason: str
    joint_stiffness: np.ndarray | None = None
    notes: tuple[str, ...] = field(default=())

    def __bool__(self) -> bool:
        return self.ok


def _fmt(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def check_stiffness_request(
    K: Any,
    config: ArmConfig,
    pose: Sequence[float] | np.ndarray | None = None,
    *,
    home_pose: Sequence[float] | np.ndarray | None = None,
    envelope: Sequence[float] = DEFAULT_ENVELOPE,
    preload: Sequence[float] | np.ndarray | None = None,
    symmetry_tolerance: float = DEFAULT_SYMMETRY_TOLERANCE,
    max_condition: float = DEFAULT_MAX_CONDITION,
    require_passive: bool = False,
    kinematics: ForwardKinematics | None = None,
) -> StiffnessCheck:
    """Can the arm hold Cartesian stiffness K (SI) at pose (default home)? Reasons are actionable.

    Checks: 9 finite values; symmetric within symmetry_tolerance (relative to sqrt(K_ii K_jj));
    positive definite; pose not singular; each limb's joint stiffness k_ii <= K_act_i at pose (a limb
    can only obtain force-deflection slopes below its spring's, Sugar & Kumar 2002, sec 3.1); and the
    actuator motion Delta r = (I - K_act^-1 k) B^T Delta X for every Delta X in the box +-envelope
    [m, m, rad] about home_pose, the equilibrium X_o that K acts about (l_o of eq 47; default: pose),
    with B and k there, plus the preload offset (limb forces `preload` [N]), stays within the stroke.
    Eigenvalues of K_act^-1/2 k K_act^-1/2 above 1 mean the arm is not passive in every direction;
    the paper's Table 1 experiments 2 and 3 are like that, so it is only a note unless require_passive.
    Plain floats (matrix3; `kinematics`, a ForwardKinematics of config.geometry, for B and the lengths):
    the controller runs this in its control thread per update and streamed target. numpy only words a
    refusal, or decides an eigenvalue too close to its limit to call in closed form.
    """
    # Sugar & Kumar 2002, eq 34 and eq 47
    rows, reason = _checked_stiffness(K, symmetry_tolerance)
    if rows is None:
        return StiffnessCheck(False, reason)
    geometry, limbs = config.geometry, config.limbs
    x = _as_pose(geometry, pose)
    mapped = _mapping_at(geometry, x, rows, kinematics, max_condition)
    if isinstance(mapped, str):
        return StiffnessCheck(False, mapped)
    B, k = mapped
    env = _envelope(envelope)
    x_o = x if home_pose is None else _as_pose(geometry, home_pose)
    about = mapped if isinstance(x, tuple) and x_o == x else _mapping_at(geometry, x_o, rows, kinematics, max_condition)
    if isinstance(about, str):
        return StiffnessCheck(False, about)
    kact = tuple(float(v) for v in limbs.spring_stiffness)
    stroke = _Stroke(_actuators_at_rest(geometry, limbs, x_o, kinematics, preload, kact), about[0], about[1], kact,
                     env, (float(limbs.stroke_min), float(limbs.stroke_max)))
    k_array = np.array(k)
    ratio = [k[i][i] / kact[i] for i in range(3)]
    if max(ratio) > 1.0 + JOINT_STIFFNESS_MARGIN:
        return StiffnessCheck(False, _too_stiff_reason(k, B, kact, ratio, stroke), k_array)
    notes: list[str] = []
    message = _not_passive_note(k, kact)
    if message and require_passive:
        return StiffnessCheck(False, message + "; lower the stiffness or its coupling terms", k_array)
    if message:
        notes.append(message)
    reason = stroke.reason()
    return StiffnessCheck(not reason, reason, k_array, tuple(notes))


def _checked_stiffness(K: Any, symmetry_tolerance: float) -> tuple[Rows3 | None, str]:
    """K's own checks (_stiffness_rows, _definiteness_reason): its symmetric rows, or None and why; cached for
    the last K of plain floats (they depend on K alone, and a stream re-checks the K in force per message)."""
    if isinstance(K, np.ndarray) and K.dtype == np.float64 and K.shape in ((9,), (3, 3)):
        K = K.ravel().tolist()
    if isinstance(K, (list, tuple)) and len(K) == 9 and all(type(v) is float for v in K):
        return _checked_plain_stiffness(tuple(K), symmetry_tolerance)
    return _own_checks(K, symmetry_tolerance)


@functools.lru_cache(maxsize=1)  # the last value: a stream repeats the one in force
def _checked_plain_stiffness(K: tuple[float, ...], symmetry_tolerance: float) -> tuple[Rows3 | None, str]:
    return _own_checks(list(K), symmetry_tolerance)


def _own_checks(K: Any, symmetry_tolerance: float) -> tuple[Rows3 | None, str]:
    rows = _plain_stiffness_rows(K, symmetry_tolerance) if type(K) is list else None
    reason = ""
    if rows is None:  # not 9 plain floats, or refused: the general code decides and words it
        rows, reason = _stiffness_rows(K, symmetry_tolerance)
    reason = reason or _definiteness_reason(rows)
    return (None, reason) if reason else (rows, "")


def _stiffness_rows(K: Any, symmetry_tolerance: float) -> tuple[Rows3 | None, str]:
    """K as three rows of plain floats, or None and why not: 9 finite numbers, symmetric, diagonal > 0."""
    values, reason = matrix_values(K, "K")
    if values is None:
        return None, reason
    rows = values.tolist()
    for i in range(3):
        for j in range(3):
            if not math.isfinite(rows[i][j]):
                return None, f"K[{i}][{j}] = {rows[i][j]} is not finite; give a finite stiffness"
    asymmetry = first_asymmetry(rows, symmetry_tolerance)
    if asymmetry is not None:
        i, j, scale = asymmetry
        return None, (
            f"K[{i}][{j}]={rows[i][j]:.6g} differs from K[{j}][{i}]={rows[j][i]:.6g} by more than "
            f"{symmetry_tolerance:.3g} x {scale:.4g}; a stiffness matrix must be symmetric, give equal "
            f"{AXES[i]}-{AXES[j]} coupling terms"
        )
    for i in range(3):
        if rows[i][i] <= 0.0:
            return None, f"K[{i}][{i}] = {rows[i][i]:.6g} must be > 0: the arm must resist motion along {AXES[i]}"
    # the symmetric part is what is mapped (as 0.5 (K + K^T), the same rounding as the array formulation)
    return tuple(tuple(0.5 * (rows[i][j] + rows[j][i]) for j in range(3)) for i in range(3)), ""  # type: ignore[return-value]


def _plain_stiffness_rows(K: list, symmetry_tolerance: float) -> Rows3 | None:
    """_stiffness_rows of 9 plain floats when it accepts them (the same rows, bit for bit, without numpy), else
    None: the general code then refuses them in its words (test_update_check_fast_paths.py pins it)."""
    if len(K) != 9:
        return None
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = K
    if not (type(a0) is float and type(a1) is float and type(a2) is float and type(a3) is float
            and type(a4) is float and type(a5) is float and type(a6) is float and type(a7) is float
            and type(a8) is float):
        return None
    given = ((a0, a1, a2), (a3, a4, a5), (a6, a7, a8))
    if not matrix3.all_finite(given) or first_asymmetry(given, symmetry_tolerance) is not None:
        return None
    if not (a0 > 0.0 and a4 > 0.0 and a8 > 0.0):
        return None
    # the symmetric part, as _stiffness_rows forms it (0.5 (K_ij + K_ji): the diagonal 0.5 (a + a))
    x01, x02, x12 = 0.5 * (a1 + a3), 0.5 * (a2 + a6), 0.5 * (a5 + a7)
    return ((0.5 * (a0 + a0), x01, x02), (0.5 * (a3 + a1), 0.5 * (a4 + a4), x12),
            (0.5 * (a6 + a2), 0.5 * (a7 + a5), 0.5 * (a8 + a8)))


def _definiteness_reason(K: Rows3) -> str:
    """Why symmetric K is not positive definite, or "" (closed form; numpy when too close to call or to word it)."""
    eigenvalues, error = matrix3.symmetric_eigenvalues(K)
    if eigenvalues[0] > error:
        return ""
    values, vectors = np.linalg.eigh(np.array(K))
    if values[0] <= 0.0:
        return (
            f"K is not positive definite: it has eigenvalue {values[0]:.4g} along direction "
            f"{_fmt(vectors[:, 0])} (x, y, theta); reduce the coupling terms so that every "
            "displacement is resisted"
        )
    return ""


def _not_passive_note(k: Rows3, kact: Sequence[float]) -> str:
    """Why k is not passive in every limb motion (top eigenvalue of K_act^-1/2 k K_act^-1/2 above 1), or ""."""
    eigenvalues, error = matrix3.symmetric_eigenvalues(matrix3.scaled_symmetric(k, [v ** -0.5 for v in kact]))
    if abs(eigenvalues[2] - PASSIVE_LIMIT) > error and eigenvalues[2] < PASSIVE_LIMIT:
        return ""
    root = np.sqrt(kact)  # beyond the limit (or too close to call): numpy words it, as it always did
    array = np.asarray(k) / root[:, None] / root[None, :]
    top = float(np.linalg.eigvalsh(0.5 * (array + array.T))[-1])
    if top > PASSIVE_LIMIT:
        return (
            f"k exceeds K_act in some combination of limb motions (largest eigenvalue of "
            f"K_act^-1/2 k K_act^-1/2 is {top:.3g} > 1): the actuators push back there and the arm is not "
            "passive in every direction"
        )
    return ""


def _as_pose(geometry, pose) -> Any:
    """pose (default home) as a tuple of 3 floats, or as the array it is when it is not 3 values."""
    if isinstance(pose, (tuple, list)) and len(pose) == 3 and all(type(v) is float for v in pose):
        return tuple(pose)  # (the update path's case, without numpy)
    x = np.asarray(geometry.home_pose if pose is None else pose, dtype=float)
    return tuple(x.tolist()) if x.shape == (3,) else x


def _mapping_at(geometry, x, K: Rows3, kinematics: ForwardKinematics | None, max_condition: float):
    """(B, k = B^-1 K B^-T) at pose x as rows of plain floats, or why K cannot be controlled there."""
    # Sugar & Kumar 2002, eq 6 and eq 34
    try:
        B = _transmission(geometry, x, kinematics)
        if not (max_condition == math.inf and matrix3.all_finite(B)):
            check_singularity(np.array(B), max_condition)  # cond(B) is only needed against a finite limit
        try:
            k = matrix3.joint_stiffness_rows(B, K)
        except ZeroDivisionError:  # exactly singular: numpy's solver names it, as it always did
            k = tuple(map(tuple, joint_stiffness(np.array(B), np.array(K)).tolist()))
    except (KinematicsError, np.linalg.LinAlgError) as exc:
        return f"cannot control stiffness at pose {_fmt(x)}: {exc}"
    if not matrix3.all_finite(k):
        return f"cannot control stiffness at pose {_fmt(x)}: B is singular there (k is not finite)"
    return B, k


def _transmission(geometry, pose, kinematics: ForwardKinematics | None) -> Rows3:
    """B at pose as rows of plain floats: from `kinematics` when given (KinematicsError either way)."""
    if kinematics is not None and isinstance(pose, tuple):
        try:
            return kinematics.transmission_rows(*pose)  # type: ignore[return-value]
        except ZeroDivisionError:  # a limb of zero length: let the array path say which
            pass
    return tuple(map(tuple, force_transmission_matrix(geometry, pose).tolist()))  # type: ignore[return-value]


def _envelope(envelope: Sequence[float]) -> tuple[float, float, float]:
    if isinstance(envelope, (tuple, list)) and len(envelope) == 3 and all(
            type(v) is float and math.isfinite(v) and v >= 0.0 for v in envelope):
        return tuple(envelope)  # type: ignore[return-value]
    env = np.asarray(envelope, dtype=float)
    if env.shape != (3,) or not all(math.isfinite(v) and v >= 0.0 for v in env.tolist()):
        raise ValueError(f"envelope must be 3 non-negative numbers (m, m, rad), got {envelope!r}")
    return tuple(env.tolist())  # type: ignore[return-value]


def _actuators_at_rest(geometry, limbs, x_o, kinematics, preload, kact) -> tuple[float, ...]:
    """Actuator positions r_o = l_o - d + K_act^-1 f_des holding the arm at rest at X_o [m]."""
    # Sugar & Kumar 2002, eq 47 at l = l_o
    if kinematics is not None and isinstance(x_o, tuple):
        l_o = kinematics.lengths(*x_o)
    else:
        l_o = inverse_kinematics(geometry, x_o).tolist()
    d = [float(v) for v in limbs.free_length]
    r0 = [l_o[i] - d[i] for i in range(3)]
    if preload is not None:
        f = list(preload) if len(preload) == 3 and all(type(v) is float for v in preload) else _vector(
            preload, "preload").tolist()
        r0 = [r0[i] + f[i] / kact[i] for i in range(3)]
    return tuple(r0)


def _too_stiff_reason(k: Rows3, B: Rows3, kact, ratio, stroke: _Stroke) -> str:
    """Why K needs a limb stiffer than its spring, and the largest multiple of K that would do."""
    worst = max(ratio)
    i = first_of_equals(ratio, worst)
    limit = (1.0 + JOINT_STIFFNESS_MARGIN) / worst
    reason = (
        f"limb {i + 1} would need joint stiffness k{i + 1}{i + 1} = {k[i][i]:.6g} N/m, more than its spring "
        f"K_act = {kact[i]:.6g} N/m (+{JOINT_STIFFNESS_MARGIN:.1%}); a series-elastic limb can only soften its spring. "
    )
    motors_still = _fmt([sum(B[m][j] * kact[j] * B[m][j] for j in range(3)) for m in range(3)])
    factor = passing_scale(limit)
    if stroke.excess(factor) is None:
        return reason + (f"{scale_advice('K', limit, capital=True)} or move it toward the motors-still stiffness "
                         f"diag {motors_still} (SI)")
    return reason + (f"Scaled by {factor:.3g} it would need more stroke than the actuators have over the envelope; "
                     f"move it toward the motors-still stiffness diag {motors_still} (SI)")


@dataclass(frozen=True)
class _Stroke:
    """The stroke check about X_o: actuators at rest there (r0), B and k there, K_act, envelope, stroke."""

    r0: tuple[float, ...]
    B: Rows3
    k: Rows3
    kact: tuple[float, ...]
    env: tuple[float, float, float]
    limits: tuple[float, float]

    def excess(self, scale: float):
        """(limb, low, high, usable fraction of env) of the first limb whose actuator would leave its stroke
        holding joint stiffness scale * k over +-env about r0, or None."""
        low_limit, high_limit = self.limits
        (b0, b1, b2), (b3, b4, b5), (b6, b7, b8) = self.B
        e0, e1, e2 = self.env
        bounds = []
        for i in range(3):
            # Delta r = (I - K_act^-1 k) B^T Delta X (eq 47), row i, reached at the envelope's worst corner
            k_i, kact_i = self.k[i], self.kact[i]
            m0, m1, m2 = -scale * k_i[0] / kact_i, -scale * k_i[1] / kact_i, -scale * k_i[2] / kact_i
            if i == 0:
                m0 += 1.0
            elif i == 1:
                m1 += 1.0
            else:
                m2 += 1.0
            reach = (abs(m0 * b0 + m1 * b1 + m2 * b2) * e0 + abs(m0 * b3 + m1 * b4 + m2 * b5) * e1
                     + abs(m0 * b6 + m1 * b7 + m2 * b8) * e2)
            bounds.append((self.r0[i] - reach, self.r0[i] + reach, reach))
        if all(low >= low_limit - 1e-12 and high <= high_limit + 1e-12 for low, high, _ in bounds):
            return None
        shrink = [min(high_limit - r, r - low_limit) / reach if reach > 0.0 else math.inf
                  for r, (_, _, reach) in zip(self.r0, bounds, strict=True)]
        i = first_of_equals(shrink, min(shrink))
        return i, bounds[i][0], bounds[i][1], max(shrink[i], 0.0)

    def reason(self) -> str:
        """Why K (scale 1) cannot be held over the envelope within the stroke, or ""."""
        beyond = self.excess(1.0)
        if beyond is None:
            return ""
        i, low, high, fraction = beyond
        return (f"limb {i + 1}'s actuator would have to move over [{low:.4g}, {high:.4g}] m to hold K across "
                f"+-{_fmt(self.env)} (m, m, rad), beyond its stroke [{self.limits[0]:.4g}, {self.limits[1]:.4g}] m; "
                f"request a stiffness closer to the motors-still one or limit motion to {fraction:.0%} of that "
                "envelope")
