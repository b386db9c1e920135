"""A plain-float test that damping.check_damping_request would accept D: the controller thread's fast path.

check_damping_request (numpy, about 0.6 ms) runs for every streamed target while a D is in force. Its
verdict is "accepted" exactly when (a) every limb's joint damping c_ii is within its passive limit,
(b) the whole c keeps the limbs passive at every frequency where the stiffness alone is, and (c) stroke
and actuator speed leave room for it. For the paper's arm (equal springs, so the stiffness law's
frequency terms are scalars a0(f), ak(f) and z_c(f)) and a K that is passive at every frequency, (a) and
(b) are one condition per checked frequency f where Re z_c < 0 (n = -Re z_c > 0):
    u(f) I + w(f) k - c >= 0,  u = a0 / n,  w = ak / n      (Sugar & Kumar 2002, eq 28, eq 30–31, eq 47)
with k, c the symmetric parts (the diagonal of it is (a)). The set of (u, w) where it holds is convex and,
k being positive definite, closed upward in u and w, so it holds at every checked frequency exactly when
it holds at the vertices of the lower-left convex chain of the points (u(f), w(f)): about 20 of 300,
computed once. Each is tested by a Gershgorin bound, then Sylvester's criterion.

`joint_damping_if_accepted` answers only "certainly accepted, and c is ..." (every comparison with a
relative margin of MARGIN) or None, "ask check_damping_request", which also words every refusal. So the
verdicts are check_damping_request's by construction; test_damping_fast_properties pins that.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

from . import matrix3
from .arm_config import ArmConfig
from .damping import (
    DEFAULT_ACCELERATION_ENVELOPE,
    DEFAULT_LOOP_DELAY,
    DEFAULT_SAMPLE_PERIOD,
    DEFAULT_SPEED_ENVELOPE,
    FREQUENCIES_HZ,
    MAX_DAMPING,
    _frequency_terms,
)
from .kinematics import ForwardKinematics, KinematicsError, inverse_3x3
from .refusal_advice import first_asymmetry
from .velocity_filter import DEFAULT_CUTOFF_HZ

Rows = matrix3.Rows
MARGIN = 1e-9  # relative margin of every fast comparison: far above rounding, far below any real limit
STROKE_MARGIN = 1e-12  # [m, m/s] absolute margin of the stroke and speed room


def lower_left_chain(points: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Vertices of conv(points) + the positive quadrant, from the least u to the least w."""
    pts = sorted(set(points))
    hull: list[tuple[float, float]] = []
    for p in pts:  # lower convex hull (Andrew's monotone chain)
        while len(hull) >= 2 and ((hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1])
                                  - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0])) <= 0.0:
            hull.pop()
        hull.append(p)
    lowest = min(range(len(hull)), key=lambda i: hull[i][1]) if hull else -1
    return hull[:lowest + 1]


def _gershgorin_top(a: Rows) -> float:
    """An upper bound of the largest eigenvalue of symmetric a (largest absolute row sum)."""
    return max(abs(r[0]) + abs(r[1]) + abs(r[2]) for r in a)


def _positive_definite(a: Rows) -> bool:
    """Sylvester's criterion on symmetric a (leading principal minors > 0)."""
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a
    if not a00 > 0.0:
        return False
    m2 = a00 * a11 - a01 * a01
    if not m2 > 0.0:
        return False
    return a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02) > 0.0


def _combination(u: float, w: float, k: Rows, c: Rows) -> Rows:
    """u I + w k - c."""
    return tuple(tuple((u if i == j else 0.0) + w * k[i][j] - c[i][j] for j in range(3))  # type: ignore[return-value]
                 for i in range(3))


class FastDampingCheck:
    """The fast acceptance test for one arm (see the module docstring); `usable` False: always None."""

    def __init__(self, config: ArmConfig, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                 sample_period: float = DEFAULT_SAMPLE_PERIOD, loop_delay: float = DEFAULT_LOOP_DELAY) -> None:
        limbs = config.limbs
        self.kinematics = ForwardKinematics(config.geometry)  # (or anything with its lengths, transmission_rows)
        self._kact = tuple(float(v) for v in limbs.spring_stiffness)
        self._d = tuple(float(v) for v in limbs.free_length)
        self._stroke = (float(limbs.stroke_min), float(limbs.stroke_max))
        self._max_speed = float(limbs.max_speed)
        spring, Ge, zc = _frequency_terms(limbs, FREQUENCIES_HZ, cutoff_hz, sample_period, loop_delay)
        kact = self._kact[0]
        a0 = (spring[:, 0] * (1.0 - Ge)).real.tolist()
        ak = ((spring[:, 0] * Ge).real / kact).tolist()
        n = (-zc[:, 0].real).tolist()
        self.usable = all(v == kact for v in self._kact) and not any(b == 0.0 and a <= 0.0 for a, b in zip(a0, ak, strict=True))
        # Herm Z_k = a0 I + ak k > 0 at every frequency: every eigenvalue of k in (lam_low, lam_high)
        self._lam_high = min((a / -b for a, b in zip(a0, ak, strict=True) if b < 0.0), default=math.inf)
        self._lam_low = max((-a / b for a, b in zip(a0, ak, strict=True) if b > 0.0), default=-math.inf)
        self._passive: tuple[tuple, tuple | None] | None = None  # the last _passive_terms, by its inputs
        self._chain = lower_left_chain([(a / m, b / m) for a, b, m in zip(a0, ak, n, strict=True) if m > 0.0])

    def joint_damping_if_accepted(
        self, D: Sequence[float], K: Sequence[float], pose: Sequence[float], envelope: Sequence[float],
        wrench: Sequence[float] | None, symmetry_tolerance: float,
        speed: float = DEFAULT_SPEED_ENVELOPE, acceleration: float = DEFAULT_ACCELERATION_ENVELOPE,
    ) -> Rows | None:
        """c = B^-1 D B^-T at `pose` when check_damping_request(D, config, K, pose, envelope=envelope,
        preload=B^-1 wrench (force mode; None otherwise), symmetry_tolerance=...) certainly accepts D
        without a note; None when it may not (then ask it). D, K: 9 floats row-major; K accepted."""
        if not self.usable:
            return None
        key = (tuple(D), tuple(K), tuple(pose), symmetry_tolerance)
        if self._passive is None or self._passive[0] != key:  # a target_wrench stream keeps D, K and the pose
            self._passive = (key, self._passive_terms(D, K, pose, symmetry_tolerance))
        terms = self._passive[1]
        if terms is None:
            return None
        B, inv, lengths, k, c = terms
        if not any(D):
            return c
        preload = None if wrench is None else [sum(inv[i][j] * wrench[j] for j in range(3)) for i in range(3)]
        if not self._room_for(c, k, B, lengths, preload, envelope, speed, acceleration):
            return None
        return c

    def _passive_terms(self, D: Sequence[float], K: Sequence[float], pose: Sequence[float],
                       symmetry_tolerance: float) -> tuple[Rows, Rows, Sequence[float], Rows, Rows] | None:
        """(B, B^-1, limb lengths, k, c) at pose when D passes its value checks and the limbs' passivity with
        K certainly, else None: everything but the stroke room, which alone depends on the preload."""
        Ds = _damping_rows(tuple(D), symmetry_tolerance)
        if Ds is None:
            return None
        try:
            B = self.kinematics.transmission_rows(*pose)
            inv = inverse_3x3(B)
            lengths = self.kinematics.lengths(*pose)
        except (KinematicsError, ZeroDivisionError, OverflowError, ValueError):
            return None
        Kr = ((K[0], K[1], K[2]), (K[3], K[4], K[5]), (K[6], K[7], K[8]))
        k = matrix3.congruence(inv, Kr)  # Sugar & Kumar 2002, eq 34
        c = matrix3.congruence(inv, Ds)  # its damping analogue: c = B^-1 D B^-T
        if not all(math.isfinite(v) for row in k for v in row) or not all(math.isfinite(v) for row in c for v in row):
            return None
        if any(v for row in Ds for v in row):
            ks = matrix3.symmetrized(k)
            if not (self._passive_everywhere(ks) and self._limbs_passive(ks, matrix3.symmetrized(c))):
                return None
        return B, inv, lengths, k, c

    def _passive_everywhere(self, ks: Rows) -> bool:
        """Every eigenvalue of symmetric k inside (lam_low, lam_high) with margin: no note, no skipped frequency."""
        top = _gershgorin_top(ks)
        if not top < self._lam_high * (1.0 - MARGIN):
            (_, _, top), error = matrix3.symmetric_eigenvalues(ks)
            if not top + error < self._lam_high * (1.0 - MARGIN):
                return False
        if self._lam_low >= 0.0:  # never for a physical servo; ask the full check
            return False
        return True  # k is positive definite (K is), above any negative lam_low

    def _limbs_passive(self, ks: Rows, cs: Rows) -> bool:
        """u I + w k - c >= 0 (margin) at every vertex of the chain (k, c symmetric): conditions (a) and (b)."""
        top_k, top_c = _gershgorin_top(ks), _gershgorin_top(cs)
        for u, w in self._chain:
            size = abs(u) + abs(w) * top_k + top_c
            bound = u + (w * top_k if w < 0.0 else 0.0) - top_c  # Weyl: lambda_min(u I + w k - c) >= this
            if bound > MARGIN * size:
                continue
            if not _positive_definite(_combination(u - MARGIN * size, w, ks, cs)):
                return False
        return True

    def _room_for(self, c: Rows, k: Rows, B: Rows, lengths, preload, envelope, speed: float,
                  acceleration: float) -> bool:
        """Stroke and actuator speed have room for c over the envelopes (damping._saturation_scale >= 1)."""
        low, high = self._stroke
        e0, e1, e2 = (float(v) for v in envelope)
        for i in range(3):
            kact = self._kact[i]
            m = [(1.0 if i == j else 0.0) - k[i][j] / kact for j in range(3)]  # row i of I - K_act^-1 k
            # row i of (I - K_act^-1 k) B^T, times the envelope (eq 47 for K)
            reach = sum(abs(m[0] * B[r][0] + m[1] * B[r][1] + m[2] * B[r][2]) * e for r, e in ((0, e0), (1, e1), (2, e2)))
            row = (abs(c[i][0]) + abs(c[i][1]) + abs(c[i][2])) / kact
            if not row > 0.0:
                return False  # (only for a D at the float limit's bottom): ask the full check
            r0 = lengths[i] - self._d[i] + (preload[i] / kact if preload is not None else 0.0)
            room = min(high - r0 - reach, r0 - reach - low)
            headroom = self._max_speed - speed * (abs(m[0]) + abs(m[1]) + abs(m[2]))
            if not room > row * speed * (1.0 + MARGIN) + STROKE_MARGIN:
                return False
            if not headroom > row * acceleration * (1.0 + MARGIN) + STROKE_MARGIN:
                return False
        return True


@functools.lru_cache(maxsize=1)  # the last value: a stream repeats the one in force
def _damping_rows(D: tuple[float, ...], symmetry_tolerance: float) -> Rows | None:
    """Symmetrised D when check_damping_request's value checks certainly pass it (finite, within
    MAX_DAMPING, symmetric, positive semi-definite), else None."""
    if len(D) != 9:
        return None
    d = [float(v) for v in D]
    if not all(abs(v) <= MAX_DAMPING for v in d):  # also refuses NaN
        return None
    given = ((d[0], d[1], d[2]), (d[3], d[4], d[5]), (d[6], d[7], d[8]))
    if first_asymmetry(given, symmetry_tolerance) is not None:
        return None
    rows = matrix3.symmetrized(given)
    top = max(rows[0][0], rows[1][1], rows[2][2])  # <= the largest eigenvalue
    if not any(v for row in rows for v in row):
        return rows
    if not top > 0.0:
        return None
    # eigenvalue >= -1e-9 of the largest is what the full check accepts: D + (half that) I must be definite
    negated = tuple(tuple(-v for v in row) for row in rows)
    return rows if _positive_definite(_combination(0.5e-9 * top, 0.0, rows, negated)) else None  # type: ignore[arg-type]
