"""The stiffness controller's per-cycle control law in plain floats (no numpy on the 1 kHz path):
forward kinematics, B, the joint stiffness k = B^-1 K B^-T and the actuator setpoints r_des
(Sugar & Kumar 2002, eq 1–5, eq 6, eq 34, eq 47). The closed forms it follows, with numpy, and the
validation of a requested K are in stiffness.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .arm_config import ArmConfig
from .kinematics import ForwardKinematics, shared_solutions
from .stiffness import _fmt
from .transmission import SingularityError


def _as_rows(K: Any) -> tuple[tuple[float, float, float], ...]:
    """K (3x3 or 9 row-major, sequence or ndarray) as three rows of plain floats."""
    if hasattr(K, "tolist"):
        K = K.tolist()
    flat = list(map(float, K)) if len(K) == 9 else [float(v) for row in K for v in row]
    if len(flat) != 9:
        raise ValueError(f"K must be 3x3 or 9 values row-major, got {len(flat)} values")
    return (tuple(flat[0:3]), tuple(flat[3:6]), tuple(flat[6:9]))


class StiffnessLaw:
    """The per-cycle control math in plain floats: FK, B, k = B^-1 K B^-T, r_des (eq 1–5, eq 6, eq 34, eq 47).

    `setpoints(lengths, K, f_des, l_home) -> (r_des, k, B, pose)` with r_des and pose 3-tuples and
    k, B tuples of 3 rows.  K is 3x3 or 9 row-major values (any sequence or ndarray).  Raises
    KinematicsError when the lengths have no assembly and SingularityError when |det B| falls below
    min_determinant (default 1e-3 of its home value).
    """

    def __init__(self, config: ArmConfig, min_determinant: float | None = None) -> None:
        self.config = config
        self.fk = ForwardKinematics(config.geometry)
        self._solved = shared_solutions(config.geometry)  # FK and B, shared with wrench_estimator in one process
        self._kact = tuple(float(v) for v in config.limbs.spring_stiffness)
        self._d = tuple(float(v) for v in config.limbs.free_length)
        if min_determinant is None:
            home_b = np.array(self.fk.transmission_rows(*config.geometry.home_pose))
            min_determinant = 1e-3 * abs(float(np.linalg.det(home_b)))
        self.min_determinant = float(min_determinant)

    def setpoints(
        self, lengths: Sequence[float], K: Any, f_des: Sequence[float], l_home: Sequence[float]
    ) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...], tuple[float, ...]]:
        """Actuator setpoints r_des for limb lengths under Cartesian stiffness K about l_home."""
        return self.setpoints_from_rows(lengths, _as_rows(K), f_des, l_home)

    def setpoints_from_rows(
        self, lengths: Sequence[float], K: tuple[tuple[float, float, float], ...], f_des: Sequence[float],
        l_home: Sequence[float],
    ) -> tuple[tuple[float, ...], tuple[tuple[float, ...], ...], tuple[tuple[float, ...], ...], tuple[float, ...]]:
        """setpoints() with K given as three rows of three plain floats (the controller's ramp keeps it so)."""
        # Sugar & Kumar 2002, eq 34 and eq 47
        l1, l2, l3 = float(lengths[0]), float(lengths[1]), float(lengths[2])
        pose, B = self._solved(l1, l2, l3)
        (a, b, c), (d, e, f), (g, h, i) = B
        c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * c00 + b * c01 + c * c02
        if not abs(det) >= self.min_determinant:
            raise SingularityError(
                f"|det B| = {abs(det):.3g} m below {self.min_determinant:.3g} m at pose {_fmt(pose)}: "
                "too close to a singularity to map stiffness"
            )
        r = 1.0 / det
        # B^-1 = adjugate / det, written out: the loop runs this at 1 kHz in plain Python
        p00, p01, p02 = c00 * r, (c * h - b * i) * r, (b * f - c * e) * r
        p10, p11, p12 = c01 * r, (a * i - c * g) * r, (c * d - a * f) * r
        p20, p21, p22 = c02 * r, (b * g - a * h) * r, (a * e - b * d) * r
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = K
        # m = B^-1 K
        m00 = p00 * k00 + p01 * k10 + p02 * k20
        m01 = p00 * k01 + p01 * k11 + p02 * k21
        m02 = p00 * k02 + p01 * k12 + p02 * k22
        m10 = p10 * k00 + p11 * k10 + p12 * k20
        m11 = p10 * k01 + p11 * k11 + p12 * k21
        m12 = p10 * k02 + p11 * k12 + p12 * k22
        m20 = p20 * k00 + p21 * k10 + p22 * k20
        m21 = p20 * k01 + p21 * k11 + p22 * k21
        m22 = p20 * k02 + p21 * k12 + p22 * k22
        # k = m B^-T (all nine entries: K need not be exactly symmetric here)
        j00 = m00 * p00 + m01 * p01 + m02 * p02
        j01 = m00 * p10 + m01 * p11 + m02 * p12
        j02 = m00 * p20 + m01 * p21 + m02 * p22
        j10 = m10 * p00 + m11 * p01 + m12 * p02
        j11 = m10 * p10 + m11 * p11 + m12 * p12
        j12 = m10 * p20 + m11 * p21 + m12 * p22
        j20 = m20 * p00 + m21 * p01 + m22 * p02
        j21 = m20 * p10 + m21 * p11 + m22 * p12
        j22 = m20 * p20 + m21 * p21 + m22 * p22
        k = ((j00, j01, j02), (j10, j11, j12), (j20, j21, j22))
        # eq 47: r = l - d + (f_des - k (l - l_o)) / K_act
        e0, e1, e2 = l1 - float(l_home[0]), l2 - float(l_home[1]), l3 - float(l_home[2])
        (ka0, ka1, ka2), (d0, d1, d2) = self._kact, self._d
        r_des = (
            l1 - d0 + (float(f_des[0]) - (j00 * e0 + j01 * e1 + j02 * e2)) / ka0,
            l2 - d1 + (float(f_des[1]) - (j10 * e0 + j11 * e1 + j12 * e2)) / ka1,
            l3 - d2 + (float(f_des[2]) - (j20 * e0 + j21 * e1 + j22 * e2)) / ka2,
        )
        return r_des, k, B, pose
