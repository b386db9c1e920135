"""Force transmission matrix B of the arm, its Jacobian, determinant, conditioning and singularities.

Column i of B is the unit wrench of limb i on the end effector about the reference point c,
[u_i; (P_i - c) x u_i], so the limbs' wrench is B F (Sugar & Kumar 2002, eq 41), limb length rates
are B^T times the end-effector twist, and the Jacobian is J = B^-T (eq 44).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .arm_config import ArmGeometry
from .kinematics import KinematicsError, as_pose, limb_unit_vectors, moving_pivot_positions

# Default margin: poses with cond(B) above this count as singular.
DEFAULT_MAX_CONDITION = 100.0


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
