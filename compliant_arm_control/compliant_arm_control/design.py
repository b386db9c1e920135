"""Design analysis: transmission determinant optimisation (Sugar & Kumar 2002, sec 2.3-2.4),
the Fig 5 candidates, and workspace maps of det B and cond B.

Fig 6 parameters per limb i: alpha_i, the limb direction; a_i and theta_i, the polar coordinates of its
moving pivot about the reference point (end-effector frame).  Then column i of B is
[cos alpha_i, sin alpha_i, a_i sin(alpha_i - theta_i)] (eq 6).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .arm_config import SQUARE_SIDE, ArmConfig, ArmGeometry
from .kinematics import shared_moving_pivot
from .transmission import DEFAULT_MAX_CONDITION, force_transmission_matrix, transmission_determinant


def transmission_matrix_from_angles(
    alphas: Sequence[float], radii: Sequence[float], thetas: Sequence[float]
) -> np.ndarray:
    """B of the general planar mechanism from limb angles and moving-pivot polar coordinates."""
    # Sugar & Kumar 2002, eq 6
    al, a, th = (np.asarray(v, dtype=float) for v in (alphas, radii, thetas))
    return np.vstack([np.cos(al), np.sin(al), a * np.sin(al - th)])


def general_determinant(alphas: Sequence[float], radii: Sequence[float], thetas: Sequence[float]) -> float:
    """|B| of eq 6 in closed form: sum over limbs of a_i sin(alpha_i - theta_i) x sine of the other two.

    As printed, eq 7 pairs a_1 with the theta_3 factor (and so on round the indices); that is the same
    number when the radii are equal, as everywhere the paper uses it (eq 12, eq 16–18), but not otherwise.
    Here each radius stays with its own limb, which is what expanding eq 6 gives.
    """
    # Sugar & Kumar 2002, eq 7 (expansion of eq 6 along its moment row)
    (a1, a2, a3), (r1, r2, r3), (t1, t2, t3) = alphas, radii, thetas
    return (
        r3 * math.sin(a2 - a1) * math.sin(a3 - t3)
        + r1 * math.sin(a3 - a2) * math.sin(a1 - t1)
        + r2 * math.sin(a1 - a3) * math.sin(a2 - t2)
    )


def optimal_thetas(alphas: Sequence[float]) -> np.ndarray:
    """Pivot angles theta_i that make every sin(alpha - theta) factor of eq 7 equal +-1 in its favour."""
    # Sugar & Kumar 2002, eq 8–10
    a1, a2, a3 = alphas
    half = math.pi / 2
    t3 = a3 - math.copysign(half, math.sin(a2 - a1))  # eq 8
    t1 = a1 - math.copysign(half, math.sin(a3 - a2))  # eq 9
    t2 = a2 - math.copysign(half, math.sin(a1 - a3))  # eq 10
    return np.array([t1, t2, t3])


def reduced_determinant(alphas: Sequence[float], radii: Sequence[float]) -> float:
    """|B| by eq 7 once eq 8–10 fix the thetas: a_3 sin(a2 - a1) + a_1 sin(a3 - a2) + a_2 sin(a1 - a3).

    The paper prints a_1 sin(a2 - a1) + a_2 sin(a3 - a2) + a_3 sin(a1 - a3), inheriting eq 7's index
    slip; identical for equal radii (the case it solves).
    """
    # Sugar & Kumar 2002, eq 11 (radii kept with their own limbs, see general_determinant)
    (a1, a2, a3), (r1, r2, r3) = alphas, radii
    return r3 * math.sin(a2 - a1) + r1 * math.sin(a3 - a2) + r2 * math.sin(a1 - a3)


def straight_effector_determinant(alphas: Sequence[float]) -> float:
    """|B| by eq 7 with a_i = 1, theta = (0, 180, 180) deg: a straight end effector, limbs 2 and 3 at one pivot."""
    # Sugar & Kumar 2002, eq 12
    a1, a2, a3 = alphas
    return (
        math.sin(a1 - a2) * math.sin(a3) + math.sin(a3 - a2) * math.sin(a1) + math.sin(a3 - a1) * math.sin(a2)
    )


@dataclass(frozen=True)
class DeterminantOptimum:
    """Best limb angles found [rad] (first limb's direction and multiples of 2 pi are arbitrary)."""

    alphas: np.ndarray
    thetas: np.ndarray
    determinant: float


def _multistart(objective, starts: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    best, best_value = None, math.inf
    for start in rng.uniform(0.0, 2.0 * math.pi, size=(starts, 3)):
        result = minimize(lambda a: -objective(a), start, method="BFGS")
        if result.fun < best_value:
            best, best_value = result.x, result.fun
    return np.mod(best, 2.0 * math.pi)


def maximise_determinant(radii: Sequence[float] = (1.0, 1.0, 1.0), starts: int = 20, seed: int = 0) -> DeterminantOptimum:
    """Limb angles maximising eq 11 for given radii (equal radii: 120 deg apart, det = 3 sqrt(3)/2 a)."""
    # Sugar & Kumar 2002, eq 8–11
    radii = tuple(float(r) for r in radii)
    alphas = _multistart(lambda a: reduced_determinant(a, radii), starts, seed)
    thetas = optimal_thetas(alphas)
    return DeterminantOptimum(alphas, thetas, general_determinant(alphas, radii, thetas))


def maximise_straight_effector_determinant(starts: int = 20, seed: int = 0) -> DeterminantOptimum:
    """Limb angles maximising eq 12; the optimum value is 2, reached at (90, 225, 315) deg (eq 13–15).

    With alpha_1 = 90 deg eq 12 reduces to 2 sin(alpha_3 - alpha_2), so every pair with
    alpha_3 - alpha_2 = 90 deg is optimal too: (90, 225, 315) is one point of a family of optima.
    """
    # Sugar & Kumar 2002, eq 12–15
    alphas = _multistart(straight_effector_determinant, starts, seed)
    return DeterminantOptimum(alphas, np.array([0.0, math.pi, math.pi]), straight_effector_determinant(alphas))


def geometry_from_design(
    alphas: Sequence[float],
    radii: Sequence[float],
    thetas: Sequence[float],
    limb_lengths: float | Sequence[float],
    home_pose: Sequence[float] = (0.0, 0.0, 0.0),
) -> ArmGeometry:
    """ArmGeometry whose B at home_pose is eq 6 of these parameters (angles relative to the effector)."""
    # Sugar & Kumar 2002, eq 6 (Fig 6)
    al, a, th = (np.asarray(v, dtype=float) for v in (alphas, radii, thetas))
    lengths = np.broadcast_to(np.asarray(limb_lengths, dtype=float), (3,))
    body = a[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    body = np.where(np.abs(body) < 1e-15, 0.0, body)  # exact zeros so shared pivots compare equal
    home = np.asarray(home_pose, dtype=float)
    c, s = math.cos(home[2]), math.sin(home[2])
    rot = np.array([[c, -s], [s, c]])
    directions = np.column_stack([np.cos(al + home[2]), np.sin(al + home[2])])
    ground = home[:2] + body @ rot.T - lengths[:, None] * directions
    return ArmGeometry(ground, body, home)


def equilateral_geometry(side: float = SQUARE_SIDE, limb_length: float = SQUARE_SIDE) -> ArmGeometry:
    """The optimum of eq 11: moving equilateral triangle of this side, limbs normal to the radii, 120 deg apart."""
    # Sugar & Kumar 2002, eq 8–11, Fig 6
    thetas = np.radians([90.0, 210.0, 330.0])
    return geometry_from_design(thetas + math.pi / 2, [side / math.sqrt(3.0)] * 3, thetas, limb_length)


def straight_effector_geometry(
    side: float = SQUARE_SIDE, limb_length: float = SQUARE_SIDE, alphas_deg: Sequence[float] = (90.0, 45.0, 135.0)
) -> ArmGeometry:
    """The optimum of eq 12 with a straight moving link of this length (Fig 7, Fig 5 right).

    The default (90, 45, 135) deg reverses limbs 2 and 3 of the paper's (90, 225, 315) deg so every
    ground pivot lies below the link; reversing a limb only flips the sign of its column of B.
    """
    # Sugar & Kumar 2002, eq 13–15
    return geometry_from_design(np.radians(alphas_deg), [side / 2] * 3, [0.0, math.pi, math.pi], limb_length)


@dataclass(frozen=True)
class Fig5Comparison:
    """|det B| [m] of the built square arm and of the optimal candidates with the same moving-link side."""

    built: float
    equilateral: float  # eq 11 optimum, equilateral moving triangle of the same side
    straight: float  # eq 12 optimum, straight moving link of the same length
    equilateral_same_radius: float  # eq 11 optimum with the built arm's pivot radius a/2

    @property
    def equilateral_ratio(self) -> float:
        """3/sqrt(2) = 2.121: the paper's "determinant 2.12 times as large" (sec 2.3)."""
        return self.equilateral / self.built

    @property
    def straight_ratio(self) -> float:
        """sqrt(2): Fig 5 right (the eq 12 optimum) over the built arm."""
        return self.straight / self.built


def fig5_comparison(side: float = SQUARE_SIDE) -> Fig5Comparison:
    """Compare |det B| at home of the built arm with the optimal designs of equal size.

    Normalising by the moving-link side a: built |det| = a/sqrt(2), equilateral optimum of side a
    (circumradius a/sqrt(3)) 3a/2, hence the paper's ratio 2.12 = 3/sqrt(2).  With equal pivot radii a/2
    instead the ratio would be 3 sqrt(3)/(2 sqrt(2)) = 1.84; the straight-link optimum gives sqrt(2).
    The paper's "1.7 times as large" depends on limb lengths it does not give and is not derived here.
    """
    # Sugar & Kumar 2002, sec 2.3, eq 11–16
    built = ArmGeometry.square(side)

    def det_at_home(geometry: ArmGeometry) -> float:
        return abs(transmission_determinant(force_transmission_matrix(geometry, geometry.home_pose)))

    thetas = np.radians([90.0, 210.0, 330.0])
    same_radius = geometry_from_design(thetas + math.pi / 2, [side / 2] * 3, thetas, side)
    return Fig5Comparison(
        built=det_at_home(built),
        equilateral=det_at_home(equilateral_geometry(side)),
        straight=det_at_home(straight_effector_geometry(side)),
        equilateral_same_radius=det_at_home(same_radius),
    )


def workspace_map(
    config: ArmConfig,
    xs: Sequence[float],
    ys: Sequence[float],
    theta: float,
    max_condition: float = DEFAULT_MAX_CONDITION,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """det B, cond B and a reachable mask on the grid (shape (len(ys), len(xs)), rows = y) at angle theta.

    Reachable: every limb's actuator position with unloaded springs, r = l - d, lies within the stroke;
    the pose is on the home assembly branch (the mechanism cannot fold over); cond B <= max_condition.
    """
    # Sugar & Kumar 2002, eq 6, eq 7 and eq 16–22 on a grid
    geometry, limbs = config.geometry, config.limbs
    gx, gy = np.meshgrid(np.asarray(xs, dtype=float), np.asarray(ys, dtype=float))
    c, s = math.cos(theta), math.sin(theta)
    body = geometry.moving_pivots
    px = gx[..., None] + c * body[:, 0] - s * body[:, 1]  # (ny, nx, 3)
    py = gy[..., None] + s * body[:, 0] + c * body[:, 1]
    dx, dy = px - geometry.ground_pivots[:, 0], py - geometry.ground_pivots[:, 1]
    lengths = np.hypot(dx, dy)
    with np.errstate(invalid="ignore", divide="ignore"):
        ux, uy = dx / lengths, dy / lengths
        moment = (px - gx[..., None]) * uy - (py - gy[..., None]) * ux
        B = np.stack([ux, uy, moment], axis=-2)  # (ny, nx, 3 rows, 3 limbs)
    finite = np.all(np.isfinite(B), axis=(-2, -1))
    B = np.where(finite[..., None, None], B, 0.0)
    det = np.where(finite, np.linalg.det(B), np.nan)
    sv = np.linalg.svd(B, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(finite & (sv[..., -1] > 0.0), sv[..., 0] / sv[..., -1], np.inf)
    stroke = lengths - limbs.free_length
    reachable = np.all((stroke >= limbs.stroke_min) & (stroke <= limbs.stroke_max), axis=-1)
    reachable &= cond <= max_condition
    plan = shared_moving_pivot(geometry)
    if plan is not None:
        reachable &= _same_branch_as_home(geometry, plan, px, py)
    return det, cond, reachable


def _same_branch_as_home(geometry: ArmGeometry, plan: tuple[int, int, int], px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Grid mask: both circle-intersection triangles have the orientation they have at home."""
    i, j, k = plan
    g = geometry.ground_pivots

    def signs(pix, piy, pkx, pky):
        first = (g[j, 0] - g[i, 0]) * (piy - g[i, 1]) - (g[j, 1] - g[i, 1]) * (pix - g[i, 0])
        second = (g[k, 0] - pix) * (pky - piy) - (g[k, 1] - piy) * (pkx - pix)
        return np.where(first < 0, -1, 1), np.where(second < 0, -1, 1)

    home = geometry.home_pose
    c, s = math.cos(home[2]), math.sin(home[2])
    hp = home[:2] + geometry.moving_pivots @ np.array([[c, -s], [s, c]]).T
    h1, h2 = signs(hp[i, 0], hp[i, 1], hp[k, 0], hp[k, 1])
    s1, s2 = signs(px[..., i], py[..., i], px[..., k], py[..., k])
    return (s1 == h1) & (s2 == h2)
