"""Online identification of the achieved Cartesian stiffness from measured pose and wrench (pure numpy).

Over a sliding window, regress the wrench change on the displacement about the window mean,
dW = K dX (+ D dXdot), by least squares per wrench component, as the paper's experiments estimate the
actual stiffness (Sugar & Kumar 2002, sec 3.3, Table 1). Standard errors are autocorrelation-robust:
residuals of 1 kHz samples are strongly correlated (the arm moves slowly against them), and the iid formula
sigma^2 (A^T A)^-1 claimed errors about 6 times smaller than the spread of estimates over disjoint windows.
They use the Newey-West (Bartlett-kernel) long-run variance with Andrews' AR(1) plug-in bandwidth, the
same estimator as offline identification. That error sees noise, not the systematic error of a window
under operator motion (which window of the operator's cycle it is), 4-16 times larger: stiffness_estimator
publishes the larger of it and the spread of recent disjoint windows (estimate_spread.py). A window whose
motion does not excite all three directions gives no number but a message naming the direction missing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

AXES = ("x", "y", "θ")
AXIS_UNITS = ("m", "m", "rad")


@dataclass
class StiffnessFit:
    """Result of one window fit; stiffness and stderr are NaN when valid is False."""

    stiffness: np.ndarray  # (3, 3) row-major K [N/m, N/rad; N, N m/rad]
    stderr: np.ndarray  # (3, 3) same units
    residual_rms: float  # RMS of the wrench residual, the three components stacked [N, N m]
    samples: int
    t_start: float
    t_end: float
    excitation: np.ndarray  # (3,) singular values of the centred displacement regressor / sqrt(n), SI
    valid: bool
    message: str
    damping: np.ndarray | None = None  # (3, 3) D when fitted [N s/m, ...]


def _invalid(samples: int, t0: float, t1: float, excitation: np.ndarray, message: str) -> StiffnessFit:
    nan = np.full((3, 3), np.nan)
    return StiffnessFit(nan, nan.copy(), math.nan, samples, t0, t1, excitation, False, message)


def excitation_singular_values(dX: np.ndarray) -> np.ndarray:
    """RMS motion along the principal directions of the centred displacements (SI, largest first)."""
    n = max(dX.shape[0], 1)
    s = np.linalg.svd(dX, compute_uv=False) / math.sqrt(n)
    return np.pad(s, (0, 3 - s.size))


def excitation_problem(dX: np.ndarray, min_motion: Sequence[float]) -> str | None:
    """Sentence naming the direction the window does not excite (None when all three are excited)."""
    rms = np.sqrt(np.mean(dX * dX, axis=0))
    for axis, unit, value, limit in zip(AXES, AXIS_UNITS, rms, min_motion, strict=True):
        if value < limit:
            return f"too little motion in {axis}: {value:.2g} {unit} rms < {limit:g}"
    # Each axis moves, but maybe only together: look for a combination (scaled by min_motion) that is still.
    scale = np.asarray(min_motion, dtype=float)
    scale = np.where(scale > 0.0, scale, 1.0)
    _, s, vt = np.linalg.svd(dX / scale, full_matrices=False)
    weakest = s[-1] / math.sqrt(dX.shape[0])
    if weakest < 1.0:
        v = vt[-1] / np.max(np.abs(vt[-1]))
        combo = " ".join(f"{c:+.2f}{axis}" for c, axis in zip(v, AXES, strict=True) if abs(c) >= 0.05)
        return (
            f"too little independent motion along {combo} (x, y in units of min_motion): "
            f"{weakest:.2g} x min_motion rms < 1; the directions move together"
        )
    return None


def fit_stiffness(
    t: np.ndarray,
    X: np.ndarray,
    W: np.ndarray,
    min_motion: Sequence[float] = (1e-3, 1e-3, 1e-3),
    min_samples: int = 50,
    fit_damping: bool = False,
) -> StiffnessFit:
    """Least-squares K (and D) from samples t (n,), X (n, 3) poses, W (n, 3) external wrenches."""
    # Sugar & Kumar 2002, eq 33 (dW = K dX), fitted as in sec 3.3
    t = np.asarray(t, dtype=float)
    X = np.asarray(X, dtype=float)
    W = np.asarray(W, dtype=float)
    n = t.size
    t0, t1 = (float(t.min()), float(t.max())) if n else (math.nan, math.nan)
    params = 6 if fit_damping else 3
    if n < max(min_samples, params + 2):
        return _invalid(n, t0, t1, np.zeros(3), f"too few samples: {n} < {max(min_samples, params + 2)}")
    dX = X - X.mean(axis=0)
    dW = W - W.mean(axis=0)
    excitation = excitation_singular_values(dX)
    problem = excitation_problem(dX, min_motion)
    if problem:
        return _invalid(n, t0, t1, excitation, problem)
    A = dX
    if fit_damping:
        order = np.argsort(t, kind="stable")
        ts, Xs = t[order], X[order]
        keep = np.concatenate(([True], np.diff(ts) > 0.0))
        ts, Xs = ts[keep], Xs[keep]
        if ts.size < 3:
            return _invalid(n, t0, t1, excitation, "cannot differentiate the pose: fewer than 3 distinct stamps")
        # Velocity by central differences on the distinct stamps, read back at every sample's time.
        V = np.column_stack([np.interp(t, ts, np.gradient(Xs[:, j], ts)) for j in range(3)])
        A = np.hstack([dX, V - V.mean(axis=0)])
    coef, _, rank, _ = np.linalg.lstsq(A, dW, rcond=None)
    if rank < A.shape[1]:
        return _invalid(n, t0, t1, excitation, f"regressor rank {rank} < {A.shape[1]}: motion too degenerate")
    residual = dW - A @ coef
    K = coef[:3].T
    order = np.argsort(t, kind="stable")
    stderr = newey_west_stderr(A[order], residual[order])[:, :3]
    damping = coef[3:].T if fit_damping else None
    return StiffnessFit(
        stiffness=K,
        stderr=stderr,
        residual_rms=float(np.sqrt(np.mean(residual * residual))),
        samples=n,
        t_start=t0,
        t_end=t1,
        excitation=excitation,
        valid=True,
        message="",
        damping=damping,
    )


def newey_west_stderr(A: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """(m, p) standard errors of the least-squares coefficients of each of m residual columns on the
    regressor A (n, p), samples in time order: sqrt of diag(H^-1 S H^-1), H = A^T A, S the Bartlett-kernel
    long-run covariance of the scores A_n e_n (Newey & West 1987) at Andrews' (1991) AR(1) bandwidth,
    computed as overlapping batch means, as offline identification does."""
    n, p = A.shape
    # Influence of each sample on each coefficient, u_n = H^-1 A_n e_n: the sandwich's diagonal is then the
    # long-run variance of each column of u.
    influence = A @ np.linalg.inv(A.T @ A)  # (n, p)
    u = (influence[:, None, :] * residual[:, :, None]).reshape(n, -1)  # (n, m*p)
    u = u - u.mean(axis=0)
    lag0 = np.einsum("ij,ij->j", u, u)
    lag1 = np.einsum("ij,ij->j", u[1:], u[:-1])
    rho = np.clip(np.divide(lag1, lag0, out=np.zeros_like(lag0), where=lag0 > 0), -0.999, 0.999)
    alpha = float(np.max(4 * rho**2 / (1 - rho**2) ** 2))
    batch = int(min(np.ceil(1.1447 * (alpha * n) ** (1 / 3)), n // 4)) + 1
    sums = np.vstack([np.zeros((1, u.shape[1])), np.cumsum(u, axis=0)])
    moving = sums[batch:] - sums[:-batch]  # sums of u over every window of `batch` samples
    variance = n * np.einsum("ij,ij->j", moving, moving) / (batch * moving.shape[0])
    variance *= n / max(n - p - 1, 1)  # small-sample correction; the window mean costs one more
    return np.sqrt(variance).reshape(residual.shape[1], p)


class SampleWindow:
    """Ring buffer of (t, X, W) samples; `window(t_end, length)` returns those within the last `length` s."""

    def __init__(self, capacity: int = 20000) -> None:
        if capacity < 2:
            raise ValueError(f"capacity must be at least 2 samples, got {capacity}")
        self._t = np.full(capacity, np.nan)
        self._x = np.zeros((capacity, 3))
        self._w = np.zeros((capacity, 3))
        self._next = 0
        self._count = 0

    def __len__(self) -> int:
        return self._count

    def add(self, t: float, pose: Sequence[float], wrench: Sequence[float]) -> None:
        i = self._next
        self._t[i] = t
        self._x[i] = pose
        self._w[i] = wrench
        self._next = (i + 1) % self._t.size
        self._count = min(self._count + 1, self._t.size)

    def add_many(self, t: np.ndarray, poses: np.ndarray, wrenches: np.ndarray) -> None:
        """add() of each row in order (n,), (n, 3), (n, 3): the same ring afterwards."""
        n, size = len(t), self._t.size
        if not n:
            return
        skip = max(n - size, 0)  # rows the ring would overwrite again within this call
        at = (self._next + np.arange(skip, n)) % size
        self._t[at] = t[skip:]
        self._x[at] = poses[skip:]
        self._w[at] = wrenches[skip:]
        self._next = (self._next + n) % size
        self._count = min(self._count + n, size)

    def latest_time(self) -> float:
        return float(np.nanmax(self._t)) if self._count else math.nan

    def window(self, t_end: float, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples with t_end - length <= t <= t_end (any arrival order)."""
        mask = (self._t >= t_end - length) & (self._t <= t_end)
        return self._t[mask], self._x[mask], self._w[mask]
