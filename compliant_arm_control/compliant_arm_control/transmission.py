"""Force transmission matrix B of the arm, its Jacobian, determinant, conditioning and singularities.

Column i of B is the unit wrench of limb i on the end effector about the reference point c,
[u_i; (P_i - c) x u_i], so the limbs' wrench is B F (Sugar & Kumar 2002, eq 41), limb length rates
are B^T times the end-effector twist, and the Jacobian is J = B^-T (eq 44).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .arm_config import ArmGeometry
from .kinematics import KinematicsError, as_pose, limb_unit_vectors, moving_pivot_positions

# Default margin: poses with cond(B) above this count as singular.
DEFAULT_MAX_CONDITION = 100.0
# condition_number_of_rows gives the closed form's value up to this cond(B), the SVD's above it. The
# closed form agrees with the SVD to 1e-7 relative there (the acos loses half the digits where the two
# largest eigenvalues meet), so a decision against max_condition_number moves only within 1e-7 of the
# limit.
CLOSED_FORM_MAX_CONDITION = 1e3


class SingularityError(KinematicsError):
    """B is (nearly) singular: some end-effector motion changes no limb length."""


def force_transmission_matrix(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """B (3, 3): column i = [cos a_i, sin a_i, (P_i - c) x u_i]; limbs' wrench = B @ F."""
    # Sugar & Kumar 2002, eq 6 (eq 35–40 for the built arm)
    x = as_pose(pose)
    u = limb_unit_vectors(geometry, x)
    arm = moving_pivot_positions(geometry, x) - x[:2]
    moment = arm[:, 0] * u[:, 1] - arm[:, 1] * u[:, 0]
    return np.vstack([u[:, 0], u[:, 1], moment])


def limbs_wrench(B: np.ndarray, forces: Sequence[float] | np.ndarray) -> np.ndarray:
    """Wrench (Fx, Fy, M about c) the limbs exert on the end effector: B @ F."""
    # Sugar & Kumar 2002, eq 41
    return np.asarray(B, dtype=float) @ np.asarray(forces, dtype=float)


def jacobian(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray, max_condition: float = 1e12) -> np.ndarray:
    """J with (vx, vy, omega) = J dl/dt, J = B^-T; SingularityError above max_condition."""
    # Sugar & Kumar 2002, eq 42 and eq 44
    B = force_transmission_matrix(geometry, pose)
    check_singularity(B, max_condition)
    return np.linalg.inv(B).T


def transmission_determinant(B: np.ndarray) -> float:
    """det B, the transmission quality index (units of m for the paper's B)."""
    # Sugar & Kumar 2002, eq 7 (eq 16 for the built arm)
    return float(np.linalg.det(np.asarray(B, dtype=float)))


def condition_number(B: np.ndarray, length_scale: float = 1.0) -> float:
    """2-norm condition number of B with the moment row divided by length_scale [m] (inf if singular).

    The moment row of B is in metres while the force rows are dimensionless, so the number depends on
    the length unit; length_scale = 1 m (SI) unless a characteristic length is given.
    """
    scaled = np.array(B, dtype=float)
    scaled[2] /= length_scale
    if not np.all(np.isfinite(scaled)):
        return float("inf")
    s = np.linalg.svd(scaled, compute_uv=False)
    return float("inf") if s[-1] <= 0.0 else float(s[0] / s[-1])


def condition_number_of_rows(rows: Sequence[Sequence[float]]) -> float:
    """condition_number of a 3x3 B given as rows of floats, in plain floats where that is accurate.

    With singular values s1 >= s2 >= s3: s1^2 is the largest eigenvalue of B^T B, (s1 s2)^2 the largest of
    adj(B) adj(B)^T, and s1 s2 s3 = |det B|, so cond(B) = s1 / s3 = s1 (s1 s2) / |det B|. Only largest
    eigenvalues are needed, which the closed form of a symmetric 3x3 gives to about 1e-8 everywhere, and
    the adjugate keeps the small singular values' digits. The status reports cond(B) at the arm's pose at
    50 Hz, a new pose each time the arm moves, and numpy's SVD of a 3x3 costs ten times this in call
    overhead. Above CLOSED_FORM_MAX_CONDITION, or for input the closed form cannot take, the SVD decides."""
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = rows
    # the adjugate's rows: the cofactors of B's columns
    g00, g01, g02 = b11 * b22 - b12 * b21, b02 * b21 - b01 * b22, b01 * b12 - b02 * b11
    g10, g11, g12 = b12 * b20 - b10 * b22, b00 * b22 - b02 * b20, b02 * b10 - b00 * b12
    g20, g21, g22 = b10 * b21 - b11 * b20, b01 * b20 - b00 * b21, b00 * b11 - b01 * b10
    det_b = b00 * g00 + b01 * g10 + b02 * g20
    s1_squared = _largest_eigenvalue(
        b00 * b00 + b10 * b10 + b20 * b20, b01 * b01 + b11 * b11 + b21 * b21, b02 * b02 + b12 * b12 + b22 * b22,
        b00 * b01 + b10 * b11 + b20 * b21, b00 * b02 + b10 * b12 + b20 * b22, b01 * b02 + b11 * b12 + b21 * b22)
    s1s2_squared = _largest_eigenvalue(
        g00 * g00 + g01 * g01 + g02 * g02, g10 * g10 + g11 * g11 + g12 * g12, g20 * g20 + g21 * g21 + g22 * g22,
        g00 * g10 + g01 * g11 + g02 * g12, g00 * g20 + g01 * g21 + g02 * g22, g10 * g20 + g11 * g21 + g12 * g22)
    cond = math.sqrt(s1_squared) * math.sqrt(s1s2_squared) / abs(det_b) if det_b != 0.0 else math.inf
    # near-singular, non-finite input, overflow, or underflow (cond(B) >= 1 always: below it, the products of
    # tiny entries rounded to 0, e.g. s1 s2 of a B with a 1e-219 entry)
    if not 1.0 <= cond <= CLOSED_FORM_MAX_CONDITION:
        return condition_number(np.array(rows, dtype=float))
    return cond


def _largest_eigenvalue(a00: float, a11: float, a22: float, a01: float, a02: float, a12: float) -> float:
    """The largest eigenvalue of the symmetric 3x3 [[a00 a01 a02] [a01 a11 a12] [a02 a12 a22]] (Smith 1961)."""
    q = (a00 + a11 + a22) / 3.0
    p = math.sqrt(((a00 - q) ** 2 + (a11 - q) ** 2 + (a22 - q) ** 2
                   + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) / 6.0)
    if not p > 0.0:
        return q  # a multiple of the identity (or NaN, which the caller's comparison refuses)
    c00, c11, c22, c01, c02, c12 = (a00 - q) / p, (a11 - q) / p, (a22 - q) / p, a01 / p, a02 / p, a12 / p
    half_det = (c00 * (c11 * c22 - c12 * c12) - c01 * (c01 * c22 - c12 * c02) + c02 * (c01 * c12 - c11 * c02)) / 2.0
    return q + 2.0 * p * math.cos(math.acos(min(1.0, max(-1.0, half_det))) / 3.0)


def singular_motion(B: np.ndarray) -> tuple[np.ndarray, str]:
    """The end-effector twist B^T leaves (closest to) unchanged, and what it means geometrically."""
    # Sugar & Kumar 2002, eq 19–22: all limbs parallel (eq 20) or limb lines through one point
    # (eq 21: limb 1 along the moving link, through P2 where limbs 2 and 3 meet; eq 22: limbs 2, 3 aligned)
    _, _, vt = np.linalg.svd(np.asarray(B, dtype=float).T)
    twist = vt[-1]
    vx, vy, omega = twist
    if abs(omega) < 1e-9 * max(1.0, abs(vx), abs(vy)):
        return twist, (
            "all limbs are (nearly) parallel: the end effector can slide across them without changing any "
            "limb length (eq 20)"
        )
    cx, cy = -vy / omega, vx / omega  # point of the end effector that stays still: v + w z x r = 0
    return twist, (
        f"the three limb lines (nearly) meet at ({cx:.4g} m, {cy:.4g} m) from the reference point: the end "
        "effector can turn about it without changing any limb length (eq 21–22)"
    )


def check_singularity(B: np.ndarray, max_condition: float = DEFAULT_MAX_CONDITION) -> float:
    """Return cond(B); raise SingularityError naming the degenerate motion when it exceeds max_condition."""
    # Sugar & Kumar 2002, eq 19–22
    B = np.asarray(B, dtype=float)
    if B.shape != (3, 3):
        raise ValueError(f"B must be 3x3, got shape {B.shape}")
    if not np.all(np.isfinite(B)):
        raise SingularityError("B contains non-finite entries (a limb of zero length?)")
    cond = condition_number(B)
    if not cond <= max_condition:
        _, why = singular_motion(B)
        raise SingularityError(
            f"pose is {'singular' if np.isinf(cond) else 'too close to a singularity'}: "
            f"cond(B) = {cond:.4g} > {max_condition:.4g}; {why}. Move the end effector away from this pose."
        )
    return cond


def is_singular(B: np.ndarray, max_condition: float = DEFAULT_MAX_CONDITION) -> bool:
    """True when cond(B) exceeds max_condition (the singularity margin)."""
    return not condition_number(B) <= max_condition
