"""Inverse and forward kinematics of the planar 3-limb parallel arm (Sugar & Kumar 2002, sec 2.2).

Pose X = (x, y, theta): reference point in `arm_base` and direction of the moving link.  Limb length
l_i = |P_i - G_i| with P_i = c + R(theta) p_i.  Forward kinematics is closed form (eq 1–5, two circle
intersections) when two limbs share a moving pivot, and Newton on the inverse kinematics otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .arm_config import ArmGeometry

# Two pivots are the same pivot when their coordinates agree to this [m].
PIVOT_TOLERANCE = 1e-9
# A triangle inequality may be violated by rounding up to this before it counts [m].
TRIANGLE_TOLERANCE = 1e-9


class KinematicsError(ValueError):
    """No assembly of the mechanism has these limb lengths, or a pose/length is malformed."""


def as_pose(pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """pose as a (3,) float array, or KinematicsError naming what is wrong."""
    array = np.asarray(pose, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise KinematicsError(f"pose must be 3 finite numbers (x [m], y [m], theta [rad]), got {pose!r}")
    return array


def as_lengths(lengths: Sequence[float] | np.ndarray) -> np.ndarray:
    """Limb lengths as a (3,) float array of positive numbers, or KinematicsError naming the limb."""
    array = np.asarray(lengths, dtype=float)
    if array.shape != (3,):
        raise KinematicsError(f"need 3 limb lengths [m], got {lengths!r}")
    for i, value in enumerate(array):
        if not (math.isfinite(value) and value > 0.0):
            raise KinematicsError(f"limb {i + 1} length must be a finite positive number of metres, got {value}")
    return array


def rotation(theta: float) -> np.ndarray:
    """Planar rotation matrix R(theta)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def moving_pivot_positions(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """Moving pivots in arm_base, P_i = c + R(theta) p_i, shape (3, 2)."""
    x = as_pose(pose)
    return x[:2] + geometry.moving_pivots @ rotation(x[2]).T


def inverse_kinematics(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """Limb lengths l_i = |P_i - G_i| [m] at pose X (the inverse of eq 1–5)."""
    # Sugar & Kumar 2002, eq 3–5 inverted
    return np.linalg.norm(moving_pivot_positions(geometry, pose) - geometry.ground_pivots, axis=1)


def limb_unit_vectors(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """Unit vectors u_i = (cos alpha_i, sin alpha_i) from ground pivot to moving pivot, shape (3, 2)."""
    delta = moving_pivot_positions(geometry, pose) - geometry.ground_pivots
    norms = np.linalg.norm(delta, axis=1)
    if np.any(norms <= PIVOT_TOLERANCE):
        i = int(np.argmin(norms))
        raise KinematicsError(f"limb {i + 1} has zero length at pose {list(pose)}: its direction is undefined")
    return delta / norms[:, None]


def _same_point(p: Sequence[float], q: Sequence[float]) -> bool:
    return abs(p[0] - q[0]) <= PIVOT_TOLERANCE and abs(p[1] - q[1]) <= PIVOT_TOLERANCE


def pivot_labels(geometry: ArmGeometry) -> tuple[list[str], list[str]]:
    """Names of each limb's ground and moving pivot: G<n>/P<n> after the first limb using that point."""

    def labels(points: np.ndarray, prefix: str) -> list[str]:
        pts = points.tolist()
        return [f"{prefix}{next(j for j in range(i + 1) if _same_point(pts[j], p)) + 1}" for i, p in enumerate(pts)]

    return labels(geometry.ground_pivots, "G"), labels(geometry.moving_pivots, "P")


def shared_moving_pivot(geometry: ArmGeometry) -> tuple[int, int, int] | None:
    """(i, j, k): limbs i and j share a moving pivot and k is the other limb, or None (Fig 6 case)."""
    pts = geometry.moving_pivots.tolist()
    for i, j, k in ((0, 1, 2), (0, 2, 1), (1, 2, 0)):
        if _same_point(pts[i], pts[j]):
            return i, j, k
    return None


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


def _sign(value: float) -> float:
    return -1.0 if value < 0.0 else 1.0


def _wrap_near(angle: float, reference: float) -> float:
    """angle + 2 pi n closest to reference."""
    return reference + math.remainder(angle - reference, 2.0 * math.pi)


def inverse_3x3(m: Sequence[Sequence[float]]) -> tuple[tuple[float, float, float], ...]:
    """Closed-form inverse of a 3x3 matrix of plain floats (adjugate / determinant)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * c00 + b * c01 + c * c02
    if det == 0.0 or not math.isfinite(det):
        raise ZeroDivisionError("singular 3x3 matrix")
    r = 1.0 / det
    return (
        (c00 * r, (c * h - b * i) * r, (b * f - c * e) * r),
        (c01 * r, (a * i - c * g) * r, (c * d - a * f) * r),
        (c02 * r, (b * g - a * h) * r, (a * e - b * d) * r),
    )


class ForwardKinematics:
    """Precomputed forward kinematics of one geometry; plain-float arithmetic for the 1 kHz loop.

    `fk(lengths, guess=None) -> pose` (ndarray) validates its input; `fk.solve(l1, l2, l3)` is the
    fast scalar path (home assembly branch) returning a tuple.  Closed form when two limbs share a
    moving pivot, Newton on the inverse kinematics otherwise (started from the last solution).
    """

    def __init__(self, geometry: ArmGeometry, max_iterations: int = 50, tolerance: float = 1e-12) -> None:
        self.geometry = geometry
        self.max_iterations = max_iterations
        self.tolerance = tolerance
        self._ground = tuple((float(p[0]), float(p[1])) for p in geometry.ground_pivots)
        self._body = tuple((float(p[0]), float(p[1])) for p in geometry.moving_pivots)
        self._ground_names, self._moving_names = pivot_labels(geometry)
        self._plan = shared_moving_pivot(geometry)
        self._home = tuple(float(v) for v in geometry.home_pose)
        self._last = self._home
        if self._plan is not None:
            i, j, k = self._plan
            (gix, giy), (gjx, gjy) = self._ground[i], self._ground[j]
            self._base_distance = math.hypot(gjx - gix, gjy - giy)
            if self._base_distance <= PIVOT_TOLERANCE:
                raise KinematicsError(
                    f"limbs {i + 1} and {j + 1} share both pivots; the moving pivot {self._moving_names[i]} "
                    "is not located by their lengths"
                )
            (sx, sy), (kx, ky) = self._body[i], self._body[k]
            self._link = math.hypot(kx - sx, ky - sy)  # |S P_k| on the end effector
            self._link_angle = math.atan2(ky - sy, kx - sx)
            self._home_branch = self.branch(self._home)
            self.solve = self._closed_form_solver()  # the 1 kHz path: constants in closure cells

    @property
    def closed_form(self) -> bool:
        """Two limbs share a moving pivot: solve() is the closed form, a pure function of the lengths."""
        return self._plan is not None

    # ---- scalar pieces ------------------------------------------------------------------------
    def pivots(self, x: float, y: float, theta: float) -> tuple[tuple[float, float], ...]:
        """Moving pivots in arm_base for pose (x, y, theta), plain floats."""
        c, s = math.cos(theta), math.sin(theta)
        return tuple((x + c * px - s * py, y + s * px + c * py) for px, py in self._body)

    def lengths(self, x: float, y: float, theta: float) -> tuple[float, float, float]:
        """Inverse kinematics with plain floats (same as inverse_kinematics): |P_i - G_i|.

        Unrolled, the pivots' arithmetic as pivots() does it (the same floats): a moving equilibrium asks
        this every cycle of the 1 kHz loop."""
        # Sugar & Kumar 2002, eq 3–5 inverted
        c, s = math.cos(theta), math.sin(theta)
        (b0x, b0y), (b1x, b1y), (b2x, b2y) = self._body
        (g0x, g0y), (g1x, g1y), (g2x, g2y) = self._ground
        return (
            math.hypot(x + c * b0x - s * b0y - g0x, y + s * b0x + c * b0y - g0y),
            math.hypot(x + c * b1x - s * b1y - g1x, y + s * b1x + c * b1y - g1y),
            math.hypot(x + c * b2x - s * b2y - g2x, y + s * b2x + c * b2y - g2y),
        )

    def transmission_rows(self, x: float, y: float, theta: float) -> tuple[tuple[float, float, float], ...]:
        """B at pose as rows of plain floats: column i = [u_i; (P_i - c) x u_i] (unrolled for speed)."""
        # Sugar & Kumar 2002, eq 6 (eq 35–40 for the built arm)
        c, s = math.cos(theta), math.sin(theta)
        (b0x, b0y), (b1x, b1y), (b2x, b2y) = self._body
        (g0x, g0y), (g1x, g1y), (g2x, g2y) = self._ground
        a0x, a0y = c * b0x - s * b0y, s * b0x + c * b0y  # P_i - c
        a1x, a1y = c * b1x - s * b1y, s * b1x + c * b1y
        a2x, a2y = c * b2x - s * b2y, s * b2x + c * b2y
        d0x, d0y = x + a0x - g0x, y + a0y - g0y
        d1x, d1y = x + a1x - g1x, y + a1y - g1y
        d2x, d2y = x + a2x - g2x, y + a2y - g2y
        n0, n1, n2 = math.hypot(d0x, d0y), math.hypot(d1x, d1y), math.hypot(d2x, d2y)
        u0x, u0y, u1x, u1y, u2x, u2y = d0x / n0, d0y / n0, d1x / n1, d1y / n1, d2x / n2, d2y / n2
        return (
            (u0x, u1x, u2x),
            (u0y, u1y, u2y),
            (a0x * u0y - a0y * u0x, a1x * u1y - a1y * u1x, a2x * u2y - a2y * u2x),
        )

    def branch(self, pose: Sequence[float]) -> tuple[float, float] | None:
        """Assembly branch: sides (+1/-1) of the two circle-intersection triangles at pose, or None."""
        if self._plan is None:
            return None
        i, j, k = self._plan
        pivots = self.pivots(*pose)
        (px, py), (qx, qy) = pivots[i], pivots[k]
        (gix, giy), (gjx, gjy), (gkx, gky) = self._ground[i], self._ground[j], self._ground[k]
        return (
            _sign(_cross(gjx - gix, gjy - giy, px - gix, py - giy)),
            _sign(_cross(gkx - px, gky - py, qx - px, qy - py)),
        )

    @staticmethod
    def _intersect(
        ax: float, ay: float, ra: float, bx: float, by: float, rb: float, side: float
    ) -> tuple[float, float] | None:
        """Point at distance ra from A and rb from B on the given side of A->B, None if none exists."""
        # Sugar & Kumar 2002, eq 1–4 (inside angles by the law of cosines, any quadrant)
        dx, dy = bx - ax, by - ay
        d = math.hypot(dx, dy)
        if ra + rb < d - TRIANGLE_TOLERANCE or abs(ra - rb) > d + TRIANGLE_TOLERANCE:
            return None
        ex, ey = dx / d, dy / d
        t = (ra * ra - rb * rb + d * d) / (2.0 * d)
        h = side * math.sqrt(max(ra * ra - t * t, 0.0))
        return ax + t * ex - h * ey, ay + t * ey + h * ex

    def _triangle_error(self, lengths: Sequence[float], p: tuple[float, float] | None) -> KinematicsError:
        """Name the triangle inequality the lengths violate (p: the shared pivot, if it was found)."""
        i, j, k = self._plan
        gn, mn = self._ground_names, self._moving_names
        listed = [float(v) for v in lengths]
        if p is None:
            li, lj = lengths[i], lengths[j]
            d = self._base_distance
            expr, value, op = (
                (f"l{i + 1} + l{j + 1}", li + lj, "<") if li + lj < d else (f"|l{i + 1} - l{j + 1}|", abs(li - lj), ">")
            )
            return KinematicsError(
                f"limbs {i + 1} and {j + 1} cannot meet: {expr} = {value:.6g} m {op} "
                f"|{gn[i]} {gn[j]}| = {d:.6g} m (lengths {listed})"
            )
        lk, link = lengths[k], self._link
        gkx, gky = self._ground[k]
        d = math.hypot(gkx - p[0], gky - p[1])
        arm = f"|{mn[i]} {mn[k]}|"
        expr, value, op = (
            (f"l{k + 1} + {arm}", lk + link, "<") if lk + link < d else (f"|l{k + 1} - {arm}|", abs(lk - link), ">")
        )
        return KinematicsError(
            f"limb {k + 1} cannot reach {mn[k]} while limbs {i + 1} and {j + 1} meet at {mn[i]}: "
            f"{expr} = {value:.6g} m {op} |{gn[k]} {mn[i]}| = {d:.6g} m (lengths {listed})"
        )

    def _closed_form(
        self, lengths: Sequence[float], branch: tuple[float, float], theta_ref: float
    ) -> tuple[float, float, float]:
        # Sugar & Kumar 2002, eq 1–5 generalised to any pivots and quadrant
        i, j, k = self._plan
        (gix, giy), (gjx, gjy), (gkx, gky) = self._ground[i], self._ground[j], self._ground[k]
        p = self._intersect(gix, giy, lengths[i], gjx, gjy, lengths[j], branch[0])
        if p is None:
            raise self._triangle_error(lengths, None)
        px, py = p
        q = self._intersect(px, py, self._link, gkx, gky, lengths[k], branch[1])
        if q is None:
            raise self._triangle_error(lengths, p)
        qx, qy = q
        # Sugar & Kumar 2002, eq 5 (theta = direction of the moving link; reference point from P)
        theta = _wrap_near(math.atan2(qy - py, qx - px) - self._link_angle, theta_ref)
        c, s = math.cos(theta), math.sin(theta)
        sx, sy = self._body[i]
        return px - (c * sx - s * sy), py - (s * sx + c * sy), theta

    def _closed_form_solver(self):
        """solve() for the closed form on the home branch: _closed_form and both _intersect calls written
        out with this geometry's constants (the same operations in the same order, so the same floats)."""
        i, j, k = self._plan
        (gix, giy), (gjx, gjy), (gkx, gky) = self._ground[i], self._ground[j], self._ground[k]
        dx, dy = gjx - gix, gjy - giy
        d = math.hypot(dx, dy)
        ex, ey = dx / d, dy / d
        dd, d2 = d * d, 2.0 * d
        side_p, side_q = self._home_branch
        link, link_angle, theta_ref = self._link, self._link_angle, self._home[2]
        sx, sy = self._body[i]
        tol = TRIANGLE_TOLERANCE
        hypot, sqrt, atan2, remainder, cos, sin = math.hypot, math.sqrt, math.atan2, math.remainder, math.cos, math.sin
        two_pi = 2.0 * math.pi

        def solve(l1: float, l2: float, l3: float) -> tuple[float, float, float]:
            """Fast path: pose (x, y, theta) from three lengths, home assembly branch, plain floats."""
            # Sugar & Kumar 2002, eq 1–5 generalised to any pivots and quadrant
            if not (l1 > 0.0 and l2 > 0.0 and l3 > 0.0):
                as_lengths((l1, l2, l3))  # raises the precise error (also catches NaN)
            lengths = (l1, l2, l3)
            ra, rb = lengths[i], lengths[j]
            if ra + rb < d - tol or abs(ra - rb) > d + tol:
                raise self._triangle_error(lengths, None)
            t = (ra * ra - rb * rb + dd) / d2
            h = side_p * sqrt(max(ra * ra - t * t, 0.0))
            px, py = gix + t * ex - h * ey, giy + t * ey + h * ex
            # limb k from G_k to the other moving pivot, the link from P (eq 1–4 again)
            qdx, qdy = gkx - px, gky - py
            qd = hypot(qdx, qdy)
            rb = lengths[k]
            if link + rb < qd - tol or abs(link - rb) > qd + tol:
                raise self._triangle_error(lengths, (px, py))
            qex, qey = qdx / qd, qdy / qd
            t = (link * link - rb * rb + qd * qd) / (2.0 * qd)
            h = side_q * sqrt(max(link * link - t * t, 0.0))
            qx, qy = px + t * qex - h * qey, py + t * qey + h * qex
            # Sugar & Kumar 2002, eq 5 (theta = direction of the moving link; reference point from P)
            theta = theta_ref + remainder(atan2(qy - py, qx - px) - link_angle - theta_ref, two_pi)
            c, s = cos(theta), sin(theta)
            return px - (c * sx - s * sy), py - (s * sx + c * sy), theta

        return solve

    def _newton(self, lengths: Sequence[float], start: Sequence[float]) -> tuple[float, float, float]:
        """Solve inverse_kinematics(X) = l by Newton steps dX = -B^-T (l(X) - l) (eq 44)."""
        x, y, th = start
        residual = math.inf
        for _ in range(self.max_iterations):
            current = self.lengths(x, y, th)
            e = [current[n] - lengths[n] for n in range(3)]
            residual = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
            if residual < self.tolerance:
                return x, y, th
            b = self.transmission_rows(x, y, th)
            try:
                binv = inverse_3x3(b)
            except ZeroDivisionError:
                break
            # dX = -(B^-1)^T e   (Delta l = B^T Delta X)
            dx = -(binv[0][0] * e[0] + binv[1][0] * e[1] + binv[2][0] * e[2])
            dy = -(binv[0][1] * e[0] + binv[1][1] * e[1] + binv[2][1] * e[2])
            dt = -(binv[0][2] * e[0] + binv[1][2] * e[1] + binv[2][2] * e[2])
            step = 1.0
            while step > 1e-4:  # backtrack so the residual never grows (keeps the start's branch)
                trial = self.lengths(x + step * dx, y + step * dy, th + step * dt)
                if math.dist(trial, lengths) < residual:
                    break
                step *= 0.5
            x, y, th = x + step * dx, y + step * dy, th + step * dt
        raise KinematicsError(
            f"no assembly with limb lengths {[float(v) for v in lengths]} found near pose "
            f"{[float(v) for v in start]}: residual {residual:.3g} m after Newton steps; the lengths "
            "are unreachable for this geometry or the assembly is on another branch (give a guess)"
        )

    # ---- public calls -----------------------------------------------------------------------
    def solve(self, l1: float, l2: float, l3: float) -> tuple[float, float, float]:
        """Fast path: pose (x, y, theta) from three lengths, home assembly branch, plain floats."""
        if not (l1 > 0.0 and l2 > 0.0 and l3 > 0.0):
            as_lengths((l1, l2, l3))  # raises the precise error (also catches NaN)
        if self._plan is not None:
            return self._closed_form((l1, l2, l3), self._home_branch, self._home[2])
        pose = self._newton((l1, l2, l3), self._last)
        self._last = pose
        return pose

    def __call__(
        self, lengths: Sequence[float] | np.ndarray, guess: Sequence[float] | np.ndarray | None = None
    ) -> np.ndarray:
        """Pose X (3,) from limb lengths; the assembly branch of `guess` (default: home pose)."""
        values = tuple(float(v) for v in as_lengths(lengths))
        start = self._home if guess is None else tuple(float(v) for v in as_pose(guess))
        if self._plan is not None:
            branch = self._home_branch if guess is None else self.branch(start)
            return np.array(self._closed_form(values, branch, start[2]))
        return np.array(self._newton(values, start))


_SOLVERS: dict[int, tuple[ArmGeometry, ForwardKinematics]] = {}


def _solver(geometry: ArmGeometry) -> ForwardKinematics:
    """A cached ForwardKinematics per geometry object (a few recent ones; the geometry is immutable)."""
    entry = _SOLVERS.get(id(geometry))
    if entry is not None and entry[0] is geometry:
        return entry[1]
    if len(_SOLVERS) >= 16:
        _SOLVERS.pop(next(iter(_SOLVERS)))
    solver = ForwardKinematics(geometry)
    _SOLVERS[id(geometry)] = (geometry, solver)
    return solver


def forward_kinematics(
    geometry: ArmGeometry, lengths: Sequence[float] | np.ndarray, guess: Sequence[float] | np.ndarray | None = None
) -> np.ndarray:
    """Pose X = (x, y, theta) from limb lengths, on the assembly branch of guess (default home)."""
    # Sugar & Kumar 2002, eq 1–5
    return _solver(geometry)(lengths, guess)


def assembly_branch(geometry: ArmGeometry, pose: Sequence[float] | np.ndarray) -> tuple[float, float] | None:
    """Signs (+1/-1) of the two triangles FK solves at pose, or None without a shared moving pivot."""
    return _solver(geometry).branch(tuple(float(v) for v in as_pose(pose)))


# limb states a process keeps solved: wrench_estimator works off its batch 10 ms after the controller
SHARED_SAMPLES = 256


class SolvedSamples:
    """`solved(l1, l2, l3) -> (pose, B rows)`: forward kinematics and B (eq 1–5, eq 6) of a limb state,
    remembered for the other nodes of this process.

    stiffness_controller and wrench_estimator solve every limb state alike, from the same floats decoded
    from the same bytes; in one process (arm_container) the second finds the first's result here instead
    of solving it again. Keyed on the exact floats, and shared only for the closed form (a pure function
    of the lengths), so a hit is what solving would give. Nothing is stored until a second user
    registers: a node alone in its process pays one test."""

    def __init__(self, fk: ForwardKinematics, capacity: int = SHARED_SAMPLES) -> None:
        self._fk = fk
        self._solved: dict[tuple[float, float, float], tuple] = {}
        self._capacity = capacity
        self.users = 0

    def __call__(self, l1: float, l2: float, l3: float) -> tuple[tuple[float, float, float], tuple]:
        if self.users < 2:
            pose = self._fk.solve(l1, l2, l3)
            return pose, self._fk.transmission_rows(*pose)
        key = (l1, l2, l3)
        solved = self._solved.get(key)
        if solved is None:
            pose = self._fk.solve(l1, l2, l3)  # (raises for lengths without an assembly: nothing stored)
            solved = (pose, self._fk.transmission_rows(*pose))
            if len(self._solved) >= self._capacity:
                del self._solved[next(iter(self._solved))]  # the oldest
            self._solved[key] = solved
        return solved


_SHARED: dict[tuple[float, ...], SolvedSamples] = {}


def shared_solutions(geometry: ArmGeometry) -> SolvedSamples:
    """This process's SolvedSamples for `geometry`, with one more user; a private one when the geometry
    has no closed form (Newton's result depends on where it starts, so it is not shared)."""
    fk = ForwardKinematics(geometry)
    if not fk.closed_form:
        solved = SolvedSamples(fk)
        solved.users = 1
        return solved
    key = tuple(float(v) for v in (*np.ravel(geometry.ground_pivots), *np.ravel(geometry.moving_pivots),
                                   *np.ravel(geometry.home_pose)))
    solved = _SHARED.setdefault(key, SolvedSamples(fk))
    solved.users += 1
    return solved
