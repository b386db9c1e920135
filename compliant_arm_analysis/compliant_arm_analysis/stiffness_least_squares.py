"""The weighted least-squares fits of W = W_0 + K (X - X_ref) + D dX/dt and their Newey-West standard errors,
in two passes over the samples whatever the number of fits.

Pass 1 (moments): the 10 x 10 Gram matrix of u_n = [dX_n, 1, dX/dt_n, W_n] gives every fit's normal
equations (one BLAS product), so the unweighted fit that sets the row weights and the weighted symmetric
and full fits need no pass of their own; the row weights take one light pass for their residuals.
Pass 2 (scores): the Newey-West long-run covariance needs each fit's scores g_n = sum_r w_r^2 e_nr z_n M_r:
their lag-0 and lag-1 sums (the AR(1) plug-in bandwidth) and their sums over batches of consecutive
samples (the Bartlett estimator as overlapping batch means). All fits share one walk over the samples.
Each pass over a long segment runs as two halves on two threads (numpy's loops and BLAS release the GIL);
their sums are added, so the results differ from one walk only by rounding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

CHUNK = 4096  # samples per block of pass 2: its temporaries (all fits' scores) stay in the 1 MB L2 cache
MAX_BATCHES = 200_000  # stored score batches for the long-run covariance
PASS_THREADS = 2  # halves of a pass run at once
MIN_PARALLEL = 4 * CHUNK  # shorter passes run on the calling thread (a thread costs more than it saves)


def _parts(n: int, step: int) -> list[tuple[int, int]]:
    """[start, stop) ranges of a pass over n samples, one per thread, split at multiples of `step`."""
    if n < MIN_PARALLEL or PASS_THREADS < 2:
        return [(0, n)]
    cuts = [0] + [min(n, -(-n * k // PASS_THREADS) // step * step) for k in range(1, PASS_THREADS)] + [n]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]


def _in_parts(n: int, step: int, work: Callable[[int, int, int], object]) -> list:
    """work(part, start, stop) over the parts of a pass, the first on this thread; results in part order."""
    parts = _parts(n, step)
    if len(parts) == 1:
        return [work(0, *parts[0])]
    with ThreadPoolExecutor(max_workers=len(parts) - 1) as pool:
        rest = [pool.submit(work, k, a, b) for k, (a, b) in enumerate(parts[1:], 1)]
        first = work(0, *parts[0])
        return [first] + [f.result() for f in rest]


class RankDeficient(ValueError):
    """The regressor cannot separate the parameters."""


class ParameterLayout:
    """Parameter indices: K entries (6 symmetric or 9), the offset W_0, the damping entries (or none)."""

    def __init__(self, symmetric: bool, damping: bool):
        if symmetric:
            pairs = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
            self.k = np.zeros((3, 3), int)
            for j, (r, c) in enumerate(pairs):
                self.k[r, c] = self.k[c, r] = j
            nk = 6
        else:
            self.k = np.arange(9).reshape(3, 3)
            nk = 9
        self.offset = nk + np.arange(3)
        self.nk = nk
        self.d = (nk + 3 + np.arange(9).reshape(3, 3)) if damping else None
        self.size = nk + 3 + (9 if damping else 0)

    def selections(self) -> np.ndarray:
        """(3, nz, P): W_r = z @ M_r @ params with base columns z = [dX (3), 1, dX/dt (3)]."""
        nz = 7 if self.d is not None else 4
        m = np.zeros((3, nz, self.size))
        for r in range(3):
            for c in range(3):
                m[r, c, self.k[r, c]] += 1.0
                if self.d is not None:
                    m[r, 4 + c, self.d[r, c]] += 1.0
            m[r, 3, self.offset[r]] = 1.0
        return m


@dataclass
class Moments:
    """Pass 1: u_n = [z_n (nz), W_n (3)] stacked (N, nz + 3), and its Gram matrix."""

    u: np.ndarray
    nz: int
    gram: np.ndarray

    @classmethod
    def of(cls, dx: np.ndarray, w: np.ndarray, v: np.ndarray | None) -> Moments:
        cols = [dx, np.ones((len(dx), 1))] + ([] if v is None else [v]) + [w]
        u = np.empty((len(dx), sum(c.shape[1] for c in cols)))

        def part(_: int, start: int, stop: int) -> np.ndarray:
            at = 0
            for c in cols:
                u[start:stop, at:at + c.shape[1]] = c[start:stop]
                at += c.shape[1]
            return u[start:stop].T @ u[start:stop]

        return cls(u, u.shape[1] - 3, sum(_in_parts(len(u), 1, part)))

    @property
    def n(self) -> int:
        return len(self.u)

    def residual_squares(self, row_params: np.ndarray) -> np.ndarray:
        """(3,) Sum_n e_nr^2 of the residuals e = W - z @ row_params (nz, 3), summed from the residuals
        themselves (the moments would lose digits to cancellation when the fit is good)."""
        def part(_: int, lo: int, hi: int) -> np.ndarray:
            out = np.zeros(3)
            for start in range(lo, hi, CHUNK):
                block = self.u[start:min(start + CHUNK, hi)]
                e = block[:, self.nz:] - block[:, :self.nz] @ row_params
                out += np.einsum("nr,nr->r", e, e)
            return out

        return sum(_in_parts(self.n, 1, part))


@dataclass
class Solution:
    """One fit's normal-equation solution (everything pass 2 needs)."""

    layout: ParameterLayout
    weights: np.ndarray  # (3,)
    params: np.ndarray  # (P,)
    h_inv: np.ndarray  # (P, P)
    row_params: np.ndarray  # (nz, 3)
    selections: np.ndarray  # (3, nz, P)


def solve(moments: Moments, layout: ParameterLayout, weights: np.ndarray) -> Solution:
    """Weighted normal equations H p = b from the moments (H scaled to unit diagonal before inverting)."""
    sel = layout.selections()
    nz = moments.nz
    zz, zy = moments.gram[:nz, :nz], moments.gram[:nz, nz:]
    w2 = weights**2
    h = sum(w2[r] * sel[r].T @ zz @ sel[r] for r in range(3))
    b = sum(w2[r] * sel[r].T @ zy[:, r] for r in range(3))
    scale = np.sqrt(np.diag(h))
    scale[scale == 0] = 1.0
    hs = h / np.outer(scale, scale)
    if np.linalg.cond(hs) > 1e12:
        raise RankDeficient("the regressor is rank deficient (parameters not separable from the data)")
    h_inv = np.linalg.inv(hs) / np.outer(scale, scale)
    params = h_inv @ b
    row_params = np.stack([sel[r] @ params for r in range(3)], axis=1)
    return Solution(layout, np.asarray(weights, float), params, h_inv, row_params, sel)


@dataclass
class Covariances:
    """A fit's covariances and what the summary reports about it."""

    hac: np.ndarray  # (P, P) Newey-West
    iid: np.ndarray  # (P, P)
    residual_rms: np.ndarray  # (3,)
    lag: int


def bartlett_bandwidth(rho: np.ndarray, n: int) -> int:
    """Andrews (1991) AR(1) plug-in bandwidth for the Bartlett kernel (largest over score columns)."""
    rho = np.clip(rho, -0.999, 0.999)
    alpha = 4 * rho**2 / (1 - rho**2) ** 2
    lag = 1.1447 * (float(np.max(alpha)) * n) ** (1 / 3)
    return int(min(max(np.ceil(lag), 0), n // 4))


class _LagSums:
    """One part's lag-0 and lag-1 sums of the scores, its residual squares, and its end rows (the lag-1
    products across the parts' boundaries are added when the parts are joined)."""

    def __init__(self, width: int, rows: int):
        self.gg0 = np.zeros(width)
        self.gg1 = np.zeros(width)
        self.squares = np.zeros(rows)
        self.first: np.ndarray | None = None
        self.last: np.ndarray | None = None


class _FitColumns:
    """Where one fit's numbers sit in the score walk's shared arrays, and how its scores are formed.

    The scores of the full model are the products q = z (x) a column for column, in another order: they
    are summed as q and reordered once at the end (`pick`); the symmetric model's are q @ stacked."""

    def __init__(self, fit: Solution, index: int, at: int):
        p = fit.layout.size
        self.fit = fit
        self.stacked = fit.selections.reshape(-1, p)  # (3 nz, P): g = q @ stacked
        one_each = np.isin(self.stacked, (0.0, 1.0)).all() and (self.stacked.sum(axis=0) == 1).all()
        self.pick = np.argmax(self.stacked, axis=0) if one_each else None  # g = q[:, pick]
        width = self.stacked.shape[0] if self.pick is not None else p  # the columns summed: q's or g's
        self.cols = slice(at, at + width)  # in the summed arrays
        self.rows = slice(3 * index, 3 * index + 3)  # its residual columns (wrench rows)


class _ScoreWalk:
    """Pass-2 accumulators of all fits at once: lag-0 and lag-1 sums of the scores, and their batch sums.

    All fits' residuals come from one product z @ [R_1 R_2 ...], their products q = z (x) a from one
    broadcast multiply, and the sums run over one array holding every fit's summed columns side by side
    (the symmetric fit's scores written into it by one product each): a handful of numpy calls per block
    whatever the number of fits."""

    def __init__(self, fits: Sequence[Solution], batch: int, batches: int, parts: int):
        self.columns, at = [], 0
        for i, fit in enumerate(fits):
            self.columns.append(_FitColumns(fit, i, at))
            at = self.columns[-1].cols.stop
        self.width = at
        self.row_params = np.hstack([f.row_params for f in fits])  # (nz, 3 F)
        self.a_scale = np.concatenate([f.weights**2 for f in fits])  # (3 F,)
        self.parts = [_LagSums(at, 3 * len(fits)) for _ in range(parts)]
        self.sums = np.zeros((batches, at))  # disjoint rows per part
        self.batch = batch

    def _scores(self, z: np.ndarray, w: np.ndarray, acc: _LagSums) -> np.ndarray:
        """(n, width): every fit's summed score columns of the block; residual squares added to `acc`."""
        n, nz, fits = len(z), z.shape[1], len(self.columns)
        e = np.tile(w, fits) - z @ self.row_params
        acc.squares += np.einsum("nr,nr->r", e, e)
        e *= self.a_scale
        q = np.empty((n, 3 * fits, nz))
        np.multiply(e[:, :, None], z[:, None, :], out=q)  # fit f, row r, column i at (3 f + r, i)
        q = q.reshape(n, 3 * fits * nz)
        if all(c.pick is not None for c in self.columns):
            return q
        g = np.empty((n, self.width))
        for f, c in enumerate(self.columns):
            own = q[:, 3 * nz * f:3 * nz * (f + 1)]
            if c.pick is not None:
                g[:, c.cols] = own
            else:
                np.matmul(own, c.stacked, out=g[:, c.cols])
        return g

    def add(self, z: np.ndarray, w: np.ndarray, first_batch: int, part: int) -> None:
        acc = self.parts[part]
        g = self._scores(z, w, acc)
        acc.gg0 += np.einsum("np,np->p", g, g)
        if acc.last is not None:
            acc.gg1 += acc.last * g[0]
        else:
            acc.first = g[0].copy()
        acc.gg1 += np.einsum("np,np->p", g[1:], g[:-1])
        acc.last = g[-1].copy()
        m = len(g) // self.batch * self.batch
        k = m // self.batch
        grouped = g[:m].reshape(k, self.batch, g.shape[1])
        total = self.sums[first_batch:first_batch + k]
        total[:] = grouped[:, 0]
        for j in range(1, self.batch):  # a few strided adds: faster than a reduction over a short axis
            total += grouped[:, j]
        if m < len(g):
            self.sums[first_batch + k] = g[m:].sum(axis=0)

    def _joined(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """gg0, gg1 and residual squares over all parts (all fits' columns)."""
        gg0 = sum(a.gg0 for a in self.parts)
        gg1 = sum(a.gg1 for a in self.parts)
        for before, after in zip(self.parts[:-1], self.parts[1:], strict=True):
            if before.last is not None and after.first is not None:
                gg1 = gg1 + before.last * after.first
        return gg0, gg1, sum(a.squares for a in self.parts)

    def covariances(self, moments: Moments) -> list[Covariances]:
        gg0, gg1, squares = self._joined()
        out = []
        for c in self.columns:
            pick = slice(None) if c.pick is None else c.pick
            out.append(self._covariance(c.fit, moments.n, gg0[c.cols][pick], gg1[c.cols][pick], squares[c.rows],
                                        self.sums[:, c.cols], pick))
        return out

    def _covariance(self, fit: Solution, n: int, gg0: np.ndarray, gg1: np.ndarray, squares: np.ndarray,
                    sums: np.ndarray, pick: slice | np.ndarray) -> Covariances:
        """One fit's covariances; `sums` are its batch sums in the summed columns' order, `pick` the
        parameters' order of those columns."""
        p = fit.layout.size
        a_scale = fit.weights**2
        dof = max(3 * n - p, 1)
        cov_iid = fit.h_inv * float(squares @ a_scale) / dof
        rho = np.divide(gg1, gg0, out=np.zeros(p), where=gg0 > 0)
        lag = bartlett_bandwidth(rho, n)
        # Bartlett long-run covariance = overlapping batch means of window lag+1 (in whole stored batches):
        # moving sums m_t = c_(t+window) - c_t of the cumulative batch sums c (c_0 = 0, so m_0 = c_window).
        batch = self.batch
        window = min(max(1, int(round((lag + 1) / batch))), len(sums))
        c = np.cumsum(sums, axis=0)
        moving = c[window:] - c[:-window]
        head = c[window - 1]
        span = window * batch
        s = (np.outer(head, head) + moving.T @ moving)[pick][:, pick] / span * batch * n / max(n - span + batch, 1)
        cov_hac = fit.h_inv @ s @ fit.h_inv * n / max(n - p, 1)
        return Covariances(cov_hac, cov_iid, np.sqrt(squares / n), lag)


def covariances(moments: Moments, fits: Sequence[Solution]) -> list[Covariances]:
    """Pass 2 for all `fits` at once: one walk over the samples in blocks (two halves on two threads)."""
    n, nz = moments.n, moments.nz
    batch = max(1, int(np.ceil(n / MAX_BATCHES)))
    chunk = (CHUNK // batch + 1) * batch  # whole batches per block
    batches = -(-n // batch)
    parts = _parts(n, chunk)
    scores = _ScoreWalk(fits, batch, batches, len(parts))

    def walk(part: int, lo: int, hi: int) -> None:
        for start in range(lo, hi, chunk):
            block = moments.u[start:min(start + chunk, hi)]
            scores.add(block[:, :nz], block[:, nz:], start // batch, part)

    _in_parts(n, chunk, walk)
    return scores.covariances(moments)


def row_weights(moments: Moments, damping: bool, wrench_spread: float) -> np.ndarray:
    """Inverse residual RMS of each wrench row from the unweighted full-model fit (its residuals only)."""
    fit = solve(moments, ParameterLayout(symmetric=False, damping=damping), np.ones(3))
    sigma = np.sqrt(moments.residual_squares(fit.row_params) / moments.n)
    floor = 1e-9 * max(wrench_spread, 1e-300)
    return 1.0 / np.maximum(sigma, floor)
