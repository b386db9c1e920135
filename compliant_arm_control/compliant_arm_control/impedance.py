"""The impedance law: eq 47's stiffness setpoints plus the damping term, f_des gaining -B^-1 D X'.

With X' = J l' = B^-T l' (eq 42, eq 44) the damping force in the limbs is -B^-1 D B^-T l' = -c l', and
eq 47 turns it into the setpoint offset Delta r = -K_act^-1 c l'. Like the preload f_des = B^-1 w of
eq 47, c is evaluated once at the home pose (the equilibrium the stiffness acts about), so the 1 kHz
cycle adds exactly the velocity filter and one 3x3 matrix-vector product; D holds exactly at home and
as B(X) c B(X)^T elsewhere (a few percent apart over the stiffness envelope, see docs/damping.md).
l' is the low-pass differentiated measured length (velocity_filter), not a driver's velocity field.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .arm_config import ArmConfig
from .damping import joint_damping
from .stiffness_law import StiffnessLaw
from .transmission import force_transmission_matrix
from .velocity_filter import DEFAULT_CUTOFF_HZ, LowPassDifferentiator


class DampingTerm:
    """Setpoint offsets -K_act^-1 c l'_f of the joint damping c, per sample, in plain floats."""

    def __init__(self, spring_stiffness: Sequence[float], cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> None:
        self._inv_kact = tuple(1.0 / float(v) for v in spring_stiffness)
        self.filter = LowPassDifferentiator(cutoff_hz, 3)
        self.offsets = [0.0, 0.0, 0.0]  # updated in place
        self.rows = ((0.0, 0.0, 0.0),) * 3  # K_act^-1 c, rows of plain floats
        self.set_joint_damping(np.zeros((3, 3)))

    def set_joint_damping(self, c: Any) -> None:
        """Use joint damping c [N s/m] (3x3) from the next sample on; rows scaled by 1/K_act once here."""
        c = np.asarray(c, dtype=float).reshape(3, 3)
        self.rows = tuple(tuple(float(v) * self._inv_kact[i] for v in c[i]) for i in range(3))

    def update(self, lengths: Sequence[float], dt: float) -> list[float]:
        """Feed the measured lengths dt after the last sample; return the offsets Delta r [m] (same list)."""
        # Sugar & Kumar 2002, eq 47 with f_des gaining -c l'
        v0, v1, v2 = self.filter.update(lengths, dt)
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = self.rows
        out = self.offsets
        out[0] = -(a0 * v0 + a1 * v1 + a2 * v2)
        out[1] = -(b0 * v0 + b1 * v1 + b2 * v2)
        out[2] = -(c0 * v0 + c1 * v1 + c2 * v2)
        return out

    def reset(self) -> None:
        self.filter.reset()
        self.offsets[:] = (0.0, 0.0, 0.0)


class ImpedanceLaw:
    """StiffnessLaw plus the damping term: r_des = eq 47 (K) - K_act^-1 c l'_f, c = B^-1 D B^-T at home.

    `setpoints(lengths, K, f_des, l_home, dt)` returns the same tuple as StiffnessLaw.setpoints with the
    damped r_des; dt is the time since the previous sample (the filter resets on dt <= 0).
    """

    def __init__(self, config: ArmConfig, D: Any = None, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 home_pose: Sequence[float] | None = None) -> None:
        self.config = config
        self.stiffness = StiffnessLaw(config)
        self.damping = DampingTerm(config.limbs.spring_stiffness, cutoff_hz)
        pose = config.geometry.home_pose if home_pose is None else np.asarray(home_pose, dtype=float)
        self._B_home = force_transmission_matrix(config.geometry, pose)
        self.D = np.zeros((3, 3))
        self.set_damping(np.zeros((3, 3)) if D is None else D)

    def set_damping(self, D: Any) -> None:
        """Cartesian damping D [N s/m, N s/rad, N m s/rad] from the next sample on (not validated here)."""
        self.D = np.asarray(D, dtype=float).reshape(3, 3)
        self.damping.set_joint_damping(joint_damping(self._B_home, self.D))

    def setpoints(self, lengths: Sequence[float], K: Any, f_des: Sequence[float], l_home: Sequence[float],
                  dt: float):
        r, k, B, pose = self.stiffness.setpoints(lengths, K, f_des, l_home)
        dr = self.damping.update(lengths, dt)
        return (r[0] + dr[0], r[1] + dr[1], r[2] + dr[2]), k, B, pose
