"""Dynamics of the planar parallel mechanism with its three series-elastic limbs, exact kinematics.

Generalised coordinates: the end-effector pose X = (x, y, theta) in arm_base. Modelling choices:
- The end effector is a rigid body of mass effector_mass with its centre of mass at the reference point
  and inertia effector_inertia about it (not in the paper; config assumptions).
- Each limb's end mass m1 is a point mass at its moving pivot P_i = c + R(theta) p_i. It moves with the
  pivot in the plane (slightly over-estimating the inertia across the limb, which on the hardware is the
  slider turning about the ground pivot); along the limb it is the m1 of eq 28. Limbs sharing a pivot
  each carry their own m1 there.
- The force of limb i on its moving pivot is eq 28's left side, -K_act (l - q) - b1 (l' - q'), along u_i;
  the limbs' wrench on the end effector is B f (eq 41) with B from the exact pose (eq 35–40, eq 6).
  The servo does not feel it (eq 30's assumption), see servo.py. No gravity: the arm works in a
  horizontal plane.
Equations of motion: M(theta) X'' = B f + W_ext + W_env + m1 theta'^2 sum_i R p_i, where
M = diag(m_e, m_e, I_e) + sum_i m1 J_i^T J_i, J_i = dP_i/dX (the last term is the centripetal force of
the point masses). Lengths l_i = |P_i - G_i| and B columns [u_i; (P_i - c) x u_i] are evaluated with
scalar math for speed; tests check them against compliant_arm_control's inverse_kinematics and
force_transmission_matrix.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import limb_forces
from compliant_arm_control.transmission import force_transmission_matrix


class StaticSolveError(RuntimeError):
    """Newton's method found no static equilibrium (the wrench is too large for the springs or stroke)."""


class Mechanism:
    """Scalar-math model of the arm's mechanism (1 kHz inner loop); build once from an ArmConfig."""

    def __init__(self, config: ArmConfig):
        self.config = config
        g = config.geometry
        lp = config.limbs
        self.limbs = tuple(
            (float(g.ground_pivots[i, 0]), float(g.ground_pivots[i, 1]),
             float(g.moving_pivots[i, 0]), float(g.moving_pivots[i, 1]),
             float(lp.spring_stiffness[i]), float(lp.free_length[i]))
            for i in range(3)
        )
        self.end_mass = lp.end_mass
        self.bearing_damping = lp.bearing_damping
        self.total_mass = config.effector_mass + 3.0 * lp.end_mass
        # sum of the moving-pivot offsets (rotates with theta) and of their squared radii (invariant)
        self._sum_px = float(np.sum(g.moving_pivots[:, 0]))
        self._sum_py = float(np.sum(g.moving_pivots[:, 1]))
        self.rotational_inertia = config.effector_inertia + lp.end_mass * float(np.sum(g.moving_pivots**2))
        # the same as accelerations() without the method call, for the integrator's inner loop
        self.fast_accelerations = self._build_accelerations()
        self.fast_limb_lengths = self._build_limb_lengths()

    def limb_lengths(self, x: float, y: float, th: float) -> tuple[float, float, float]:
        """l_i = |P_i - G_i| [m] (exact inverse kinematics)."""
        # Sugar & Kumar 2002, eq 3–5 inverted
        c, s = math.cos(th), math.sin(th)
        out = []
        for gx, gy, mx, my, _, _ in self.limbs:
            out.append(math.hypot(x + c * mx - s * my - gx, y + s * mx + c * my - gy))
        return out[0], out[1], out[2]

    def limb_rates(self, x, y, th, vx, vy, w) -> tuple[float, float, float]:
        """l_i' = u_i . P_i' = (B^T X')_i [m/s]."""
        # Sugar & Kumar 2002, eq 42, eq 44
        c, s = math.cos(th), math.sin(th)
        out = []
        for gx, gy, mx, my, _, _ in self.limbs:
            rx, ry = c * mx - s * my, s * mx + c * my
            dx, dy = x + rx - gx, y + ry - gy
            length = math.hypot(dx, dy)
            out.append((dx * (vx - w * ry) + dy * (vy + w * rx)) / length)
        return out[0], out[1], out[2]

    def limb_forces(self, x, y, th, vx, vy, w, r, rd) -> tuple[list[float], tuple[float, float, float]]:
        """Force of each limb on its moving pivot (eq 28 left side) and their wrench B f on the end effector."""
        # Sugar & Kumar 2002, eq 28 and eq 41
        c, s = math.cos(th), math.sin(th)
        b1 = self.bearing_damping
        fx = fy = mz = 0.0
        forces = [0.0, 0.0, 0.0]
        for i, (gx, gy, mx, my, k, d) in enumerate(self.limbs):
            rx, ry = c * mx - s * my, s * mx + c * my
            dx, dy = x + rx - gx, y + ry - gy
            length = math.sqrt(dx * dx + dy * dy)
            ux, uy = dx / length, dy / length
            rate = ux * (vx - w * ry) + uy * (vy + w * rx)
            f = -k * (length - r[i] - d) - b1 * (rate - rd[i])
            forces[i] = f
            fx += f * ux
            fy += f * uy
            mz += f * (rx * uy - ry * ux)
        return forces, (fx, fy, mz)

    def accelerations(self, x, y, th, vx, vy, w, r, rd, ex, ey, em) -> tuple[float, float, float]:
        """X'' from M(theta) X'' = B f + (ex, ey, em) + centripetal terms; (ex, ey, em) = other wrenches."""
        # Sugar & Kumar 2002, eq 28 and eq 41 in the mechanism's equations of motion
        return self.fast_accelerations(x, y, th, vx, vy, w, r, rd, ex, ey, em)

    def _build_limb_lengths(self):
        """limb_lengths unrolled with the pivots in closure cells (the simulator's sensors, every step)."""
        (g1x, g1y, p1x, p1y, _, _), (g2x, g2y, p2x, p2y, _, _), (g3x, g3y, p3x, p3y, _, _) = self.limbs
        cos, sin, hypot = math.cos, math.sin, math.hypot

        def limb_lengths(x: float, y: float, th: float) -> tuple[float, float, float]:
            # Sugar & Kumar 2002, eq 3–5 inverted
            c, s = cos(th), sin(th)
            return (hypot(x + c * p1x - s * p1y - g1x, y + s * p1x + c * p1y - g1y),
                    hypot(x + c * p2x - s * p2y - g2x, y + s * p2x + c * p2y - g2y),
                    hypot(x + c * p3x - s * p3y - g3x, y + s * p3x + c * p3y - g3y))

        return limb_lengths

    def _build_accelerations(self):
        """The hot function of the simulator, unrolled over the three limbs with constants in closure cells
        (a helper call per limb would cost a tenth of the simulator's step)."""
        (g1x, g1y, p1x, p1y, k1, d1), (g2x, g2y, p2x, p2y, k2, d2), (g3x, g3y, p3x, p3y, k3, d3) = self.limbs
        b1, m1, mt, inertia = self.bearing_damping, self.end_mass, self.total_mass, self.rotational_inertia
        spx, spy = self._sum_px, self._sum_py
        cos, sin, sqrt = math.cos, math.sin, math.sqrt

        def accelerations(x, y, th, vx, vy, w, r, rd, qx, qy, qm):
            # Sugar & Kumar 2002, eq 28 (limb force) and eq 41 (B f) for each limb: the pivot offset R p_i,
            # the limb vector, its length and direction, the force along it, its wrench on the end effector
            c = cos(th)
            s = sin(th)
            rx, ry = c * p1x - s * p1y, s * p1x + c * p1y  # limb 1
            dx, dy = x + rx - g1x, y + ry - g1y
            ln = sqrt(dx * dx + dy * dy)
            ux, uy = dx / ln, dy / ln
            f = -k1 * (ln - r[0] - d1) - b1 * (ux * (vx - w * ry) + uy * (vy + w * rx) - rd[0])
            qx, qy, qm = qx + f * ux, qy + f * uy, qm + f * (rx * uy - ry * ux)
            rx, ry = c * p2x - s * p2y, s * p2x + c * p2y  # limb 2
            dx, dy = x + rx - g2x, y + ry - g2y
            ln = sqrt(dx * dx + dy * dy)
            ux, uy = dx / ln, dy / ln
            f = -k2 * (ln - r[1] - d2) - b1 * (ux * (vx - w * ry) + uy * (vy + w * rx) - rd[1])
            qx, qy, qm = qx + f * ux, qy + f * uy, qm + f * (rx * uy - ry * ux)
            rx, ry = c * p3x - s * p3y, s * p3x + c * p3y  # limb 3
            dx, dy = x + rx - g3x, y + ry - g3y
            ln = sqrt(dx * dx + dy * dy)
            ux, uy = dx / ln, dy / ln
            f = -k3 * (ln - r[2] - d3) - b1 * (ux * (vx - w * ry) + uy * (vy + w * rx) - rd[2])
            qx, qy, qm = qx + f * ux, qy + f * uy, qm + f * (rx * uy - ry * ux)
            # centripetal force of the point masses m1, then M = [[mt, 0, m13], [0, mt, m23], [m13, m23, I]]
            sx, sy = c * spx - s * spy, s * spx + c * spy
            w2 = m1 * w * w
            qx, qy = qx + w2 * sx, qy + w2 * sy
            m13, m23 = -m1 * sy, m1 * sx
            alpha = (qm - (m13 * qx + m23 * qy) / mt) / (inertia - (m13 * m13 + m23 * m23) / mt)
            return (qx - m13 * alpha) / mt, (qy - m23 * alpha) / mt, alpha

        return accelerations

    def mass_matrix(self, th: float) -> np.ndarray:
        """M(theta) = diag(m_e, m_e, I_e) + sum_i m1 J_i^T J_i (3, 3)."""
        c, s = math.cos(th), math.sin(th)
        m1 = self.end_mass
        sx = c * self._sum_px - s * self._sum_py
        sy = s * self._sum_px + c * self._sum_py
        mt = self.total_mass
        return np.array([[mt, 0.0, -m1 * sy], [0.0, mt, m1 * sx], [-m1 * sy, m1 * sx, self.rotational_inertia]])

    def kinetic_energy(self, th: float, vx: float, vy: float, w: float) -> float:
        """X'^T M X' / 2 of the end effector and the three end masses [J]."""
        v = np.array([vx, vy, w])
        return 0.5 * float(v @ self.mass_matrix(th) @ v)

    def spring_energy(self, x: float, y: float, th: float, r: Sequence[float]) -> float:
        """Sum of K_act (l - r - d)^2 / 2 over the limbs [J]."""
        # Sugar & Kumar 2002, eq 23 integrated
        lengths = self.limb_lengths(x, y, th)
        return sum(0.5 * k * (lengths[i] - r[i] - d) ** 2 for i, (_, _, _, _, k, d) in enumerate(self.limbs))


def static_residual(config: ArmConfig, pose, actuator_positions, wrench) -> np.ndarray:
    """B(X) F(X, r) + W: net wrench on the end effector at rest (zero at equilibrium)."""
    # Sugar & Kumar 2002, eq 23 and eq 41
    lengths = inverse_kinematics(config.geometry, pose)
    forces = limb_forces(lengths, actuator_positions, config.limbs.spring_stiffness, config.limbs.free_length)
    return force_transmission_matrix(config.geometry, pose) @ forces + np.asarray(wrench, dtype=float)


def static_equilibrium(config: ArmConfig, actuator_positions, wrench, guess=None, tol: float = 1e-11,
                       max_iterations: int = 50) -> np.ndarray:
    """Pose X where the limb springs balance the external wrench W at rest: B F + W = 0 (Newton)."""
    # Sugar & Kumar 2002, eq 23, eq 41 with the exact kinematics
    pose = np.array(config.geometry.home_pose if guess is None else guess, dtype=float)
    scale = np.array([1.0, 1.0, 1.0])
    h = 1e-7
    for _ in range(max_iterations):
        residual = static_residual(config, pose, actuator_positions, wrench)
        if np.max(np.abs(residual) * scale) < tol * max(1.0, float(np.max(np.abs(wrench)))):
            return pose
        jac = np.empty((3, 3))
        for j in range(3):
            step = np.zeros(3)
            step[j] = h
            jac[:, j] = (static_residual(config, pose + step, actuator_positions, wrench)
                         - static_residual(config, pose - step, actuator_positions, wrench)) / (2.0 * h)
        pose = pose - np.linalg.solve(jac, residual)
    raise StaticSolveError(
        f"no static equilibrium found for wrench {list(np.asarray(wrench, dtype=float))} N, N, N m with actuators "
        f"at {list(np.asarray(actuator_positions, dtype=float))} m after {max_iterations} Newton steps")
