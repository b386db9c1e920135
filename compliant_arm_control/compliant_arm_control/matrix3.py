"""3x3 matrix algebra in plain floats: what the controller thread needs without numpy's per-call overhead.

A numpy call on a 3x3 array costs microseconds of dispatch for nanoseconds of arithmetic; the stiffness
controller validates every update (up to a 100 Hz stream) in its 1 kHz control thread, so the checks use
these closed forms. Matrices are tuples of three rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .kinematics import inverse_3x3

Rows = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def matmul(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]]) -> Rows:
    """a b (written out: a loop of generators costs several times the arithmetic)."""
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    (b0, b1, b2), (b3, b4, b5), (b6, b7, b8) = b
    return ((a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8),
            (a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8),
            (a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8))


def all_finite(a: Sequence[Sequence[float]]) -> bool:
    """Every entry of a finite (written out: a generator over the rows costs more than the test)."""
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    isfinite = math.isfinite
    return (isfinite(a0) and isfinite(a1) and isfinite(a2) and isfinite(a3) and isfinite(a4) and isfinite(a5)
            and isfinite(a6) and isfinite(a7) and isfinite(a8))


def transpose(a: Sequence[Sequence[float]]) -> Rows:
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    return ((a0, a3, a6), (a1, a4, a7), (a2, a5, a8))


def congruence(p: Sequence[Sequence[float]], k: Sequence[Sequence[float]]) -> Rows:
    """p k p^T."""
    return matmul(matmul(p, k), transpose(p))


def joint_stiffness_rows(B: Sequence[Sequence[float]], K: Sequence[Sequence[float]]) -> Rows:
    """k = B^-1 K B^-T; ZeroDivisionError when B is exactly singular or not finite."""
    # Sugar & Kumar 2002, eq 34
    return congruence(inverse_3x3(B), K)


def scaled_symmetric(a: Sequence[Sequence[float]], scale: Sequence[float]) -> Rows:
    """The symmetric part of D a D, D = diag(scale)."""
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    s0, s1, s2 = scale
    x01, x02, x12 = 0.5 * (a1 + a3) * s0 * s1, 0.5 * (a2 + a6) * s0 * s2, 0.5 * (a5 + a7) * s1 * s2
    return ((a0 * s0 * s0, x01, x02), (x01, a4 * s1 * s1, x12), (x02, x12, a8 * s2 * s2))


def symmetrized(a: Sequence[Sequence[float]]) -> Rows:
    """(a + a^T) / 2, as 0.5 a + 0.5 a^T (no overflow for entries near the float limit)."""
    (a0, a1, a2), (a3, a4, a5), (a6, a7, a8) = a
    x01, x02, x12 = 0.5 * a1 + 0.5 * a3, 0.5 * a2 + 0.5 * a6, 0.5 * a5 + 0.5 * a7
    return ((0.5 * a0 + 0.5 * a0, x01, x02), (x01, 0.5 * a4 + 0.5 * a4, x12), (x02, x12, 0.5 * a8 + 0.5 * a8))


def symmetric_eigenvalues(a: Sequence[Sequence[float]]) -> tuple[tuple[float, float, float], float]:
    """Eigenvalues of a symmetric 3x3 matrix, ascending, and a bound on their rounding error.

    The trigonometric closed form (Smith 1961) on the matrix scaled by its largest entry. Its error is a
    few ulps of the matrix size for well separated eigenvalues and up to ~sqrt(eps size spread) for a
    nearly double one (acos is ill-conditioned there); the bound returned covers both generously, so that a caller comparing an
    eigenvalue with a threshold knows when the comparison is too close to call in closed form.
    Non-finite input gives non-finite values and an infinite bound.
    """
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = a
    size = max(abs(a00), abs(a01), abs(a02), abs(a11), abs(a12), abs(a22))
    if not 0.0 < size < math.inf:
        if size == 0.0:
            return (0.0, 0.0, 0.0), 0.0
        return (math.nan, math.nan, math.nan), math.inf
    a00, a01, a02, a11, a12, a22 = a00 / size, a01 / size, a02 / size, a11 / size, a12 / size, a22 / size
    off = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    if p == 0.0:
        return (q * size,) * 3, 1e-13 * abs(q) * size  # type: ignore[return-value]
    det = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    r = max(-1.0, min(1.0, det / (2.0 * p * p * p)))
    phi = math.acos(r) / 3.0
    high = q + 2.0 * p * math.cos(phi)
    low = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    low, middle, high = sorted((low, 3.0 * q - high - low, high))  # the middle one can round past the others
    bound = (1e-12 * (abs(q) + p) + 1e-7 * math.sqrt((abs(q) + p) * p)) * size
    return (low * size, middle * size, high * size), bound


def condition_within(a: Sequence[Sequence[float]], limit: float) -> bool | None:
    """Whether the 2-norm condition number of a is at most `limit`: True or False when certain (a relative
    margin of 1e-9 on cond^2, far above rounding), None when too close to call or a is not finite (ask
    numpy's SVD, transmission.condition_number). From the eigenvalues of a^T a, the squared singular values."""
    if not all_finite(a):
        return None
    if limit == math.inf:
        return True
    (low, _, high), error = symmetric_eigenvalues(matmul(transpose(a), a))
    if not math.isfinite(error):
        return None
    squared = limit * limit
    if low - error > 0.0 and high + error <= squared * (low - error) * (1.0 - 1e-9):
        return True
    if high - error > squared * (low + error) * (1.0 + 1e-9):
        return False
    return None
