"""Test reference: identification.py as it was before the fits moved to one moments pass and one score
pass per segment (the formulation the fast one must reproduce to 1e-9). Offline least-squares identification of the Cartesian stiffness K from poses and external wrenches.

Model per sample n (Sugar & Kumar 2002, eq 33, plus a preload and an optional damping term):

    W_n = W_0 + K (X_n - X_ref) + D dX_n/dt + e_n

W is the external wrench on the end effector [N, N, N m], X = (x, y, theta) [m, m, rad], X_ref the mean
pose of the samples, so W_0 is the preload at the mean pose. The paper fits "the six parameters" of a
symmetric K by least squares (Sec. 3.3); the full nine-parameter K is fitted as well, so asymmetry (which a
loaded mechanism really has) is visible. D keeps slow-motion damping from biasing K.

Weighting: the three equation rows have different units and noise; a first unweighted fit of the full model
(whose rows decouple) gives each row's residual RMS, and every fit is then weighted by its inverse, which
makes the symmetric fit unit-independent.

Standard errors: residuals of 1 kHz data are strongly autocorrelated, so iid errors sigma^2 (A^T A)^-1 are
far too small. The reported `stderr` uses the Newey-West (Bartlett-kernel) long-run covariance of the
scores, H^-1 S H^-1, with the bandwidth from Andrews' AR(1) plug-in rule, computed as overlapping batch
means. `stderr_iid` is the naive value; `effective_samples` = N (stderr_iid / stderr)^2 (median over K).

Noise in the measured pose biases K toward zero by var(noise)/var(motion) (errors in variables); with
encoder-resolution noise (5 um) and millimetre motions this is below 1e-4 and is ignored.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from compliant_arm_analysis.batch_kinematics import BatchForwardKinematics, transmission_matrices
from compliant_arm_control.arm_config import ArmGeometry

AXES = ("x", "y", "θ")
AXIS_UNITS = ("m", "m", "rad")
WRENCH_UNITS = ("N", "N", "N·m")

_CHUNK = 65536  # samples per regressor block: bounded memory on hour-long segments
_FK_CHUNK = 32768  # samples per kinematics block (cache-sized temporaries; progress steps)
_MAX_BATCHES = 200_000  # stored score batches for the long-run covariance


class IdentificationError(ValueError):
    """The data cannot determine K (too few samples, too little or collinear motion, bad arrays)."""


@dataclass(frozen=True)
class MotionThresholds:
    """Minimum excitation: RMS of the centred displacement per axis, and independence of the axes."""

    min_rms: tuple[float, float, float] = (2e-4, 2e-4, 1e-3)  # [m, m, rad]
    # Smallest singular value of the centred displacement regressor after scaling each axis to unit RMS,
    # divided by sqrt(N): 1 = independent motions, 0 = collinear. 0.1 inflates the errors at most 10x.
    min_independence: float = 0.1


@dataclass(frozen=True)
class Excitation:
    """How well the motion excites each direction."""

    rms: np.ndarray  # (3,) RMS of the centred displacement per axis [m, m, rad]
    singular_values: np.ndarray  # (3,) of the centred displacement regressor / sqrt(N), SI
    independence: float  # smallest singular value of the unit-RMS-scaled regressor / sqrt(N)
    weakest_direction: np.ndarray  # (3,) unit vector (in the unit-RMS-scaled axes) of that value


@dataclass(frozen=True)
class StiffnessFit:
    """One least-squares fit of W = W_0 + K (X - X_ref) [+ D dX/dt]."""

    stiffness: np.ndarray  # (3, 3) [N/m, N/rad; N, N m/rad]
    stderr: np.ndarray  # (3, 3) autocorrelation-robust (Newey-West) standard errors
    stderr_iid: np.ndarray  # (3, 3) standard errors assuming independent residuals
    offset_wrench: np.ndarray  # (3,) W_0: external wrench at reference_pose [N, N, N m]
    offset_stderr: np.ndarray  # (3,)
    damping: np.ndarray | None  # (3, 3) D [N s/m, N s/rad; N s, N m s/rad] or None
    damping_stderr: np.ndarray | None
    reference_pose: np.ndarray  # (3,) mean pose of the samples
    residual_rms: np.ndarray  # (3,) [N, N, N m]
    samples: int
    effective_samples: float
    correlation_lag: int  # Newey-West bandwidth [samples]
    symmetric: bool
    excitation: Excitation

    def predict(self, poses: np.ndarray, velocities: np.ndarray | None = None) -> np.ndarray:
        """Model wrench (N, 3) at `poses` (N, 3) [and `velocities`]."""
        w = self.offset_wrench + (np.asarray(poses, float) - self.reference_pose) @ self.stiffness.T
        if self.damping is not None and velocities is not None:
            w = w + np.asarray(velocities, float) @ self.damping.T
        return w


@dataclass(frozen=True)
class Identification:
    """Symmetric (six-parameter, as the paper) and full (nine-parameter) fits of the same samples."""

    symmetric: StiffnessFit
    full: StiffnessFit


def _as_samples(name: str, a: np.ndarray | None, n: int | None = None) -> np.ndarray:
    x = np.asarray(a, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise IdentificationError(f"{name} must have shape (N, 3), got {x.shape}")
    if n is not None and len(x) != n:
        raise IdentificationError(f"{name} has {len(x)} samples, poses have {n}")
    bad = ~np.isfinite(x).all(axis=1)
    if bad.any():
        raise IdentificationError(f"{name} has {int(bad.sum())} non-finite samples (first at index "
                                  f"{int(np.argmax(bad))}); drop them before fitting")
    return x


def excitation(displacements: np.ndarray) -> Excitation:
    """Excitation measures of centred displacements (N, 3).

    Singular values of the N x 3 regressor / sqrt(N) are the square roots of the eigenvalues of its 3 x 3
    moment matrix, which is one pass over the data instead of an N x 3 SVD.
    """
    d = np.asarray(displacements, float)
    n = len(d)
    if n == 0:
        return Excitation(rms=np.zeros(3), singular_values=np.zeros(3), independence=0.0,
                          weakest_direction=np.eye(3)[0])
    d = d - d.mean(axis=0)
    gram = d.T @ d / n
    rms = np.sqrt(np.maximum(np.diag(gram), 0.0))
    sv = np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[::-1], 0.0))
    if n >= 3 and np.all(rms > 0):
        values, vectors = np.linalg.eigh(gram / np.outer(rms, rms))  # of the unit-RMS-scaled axes
        independence, weakest = float(np.sqrt(max(values[0], 0.0))), vectors[:, 0]
    else:
        independence, weakest = 0.0, np.eye(3)[int(np.argmin(rms))]
    return Excitation(rms=rms, singular_values=sv, independence=independence, weakest_direction=weakest)


def _direction_text(v: np.ndarray) -> str:
    v = v * np.sign(v[np.flatnonzero(np.abs(v) >= 0.05)[0]])  # first listed component positive
    return " ".join(f"{c:+.2f}·{a}" for c, a in zip(v, AXES, strict=True) if abs(c) >= 0.05)


def check_excitation(displacements: np.ndarray, thresholds: MotionThresholds = MotionThresholds()) -> Excitation:
    """Excitation of `displacements` (N, 3); IdentificationError naming the direction if insufficient."""
    ex = excitation(displacements)
    low = [i for i in range(3) if ex.rms[i] < thresholds.min_rms[i]]
    if low:
        parts = [f"{AXES[i]}: {ex.rms[i]:.3g} {AXIS_UNITS[i]} rms, need {thresholds.min_rms[i]:.3g}" for i in low]
        raise IdentificationError(
            "too little motion in " + "; ".join(parts) + " — move the end effector more in that direction")
    if ex.independence < thresholds.min_independence:
        raise IdentificationError(
            f"motions are nearly collinear: direction ({_direction_text(ex.weakest_direction)}) of the "
            f"unit-RMS axes is excited only {ex.independence:.3g} (need {thresholds.min_independence:.3g});"
            " move x, y and θ independently")
    return ex


def estimate_velocity(times: np.ndarray, poses: np.ndarray, window: float = 0.02) -> np.ndarray:
    """dX/dt (N, 3) by Savitzky-Golay differentiation over about `window` seconds (np.gradient if irregular)."""
    from scipy.signal import savgol_filter  # scipy.signal takes seconds to import; only needed here

    t = np.asarray(times, float)
    x = np.asarray(poses, float)
    if len(t) < 5:
        return np.gradient(x, t, axis=0) if len(t) > 1 else np.zeros_like(x)
    dt = np.diff(t)
    step = float(np.median(dt))
    if step <= 0 or np.max(np.abs(dt - step)) > 0.1 * step:
        return np.gradient(x, t, axis=0)
    n = int(round(window / step)) | 1
    n = min(max(n, 5), len(t) - (1 - len(t) % 2))
    return savgol_filter(x, n, 2, deriv=1, delta=step, axis=0)


class _Layout:
    """Parameter indices: K entries, offset, damping entries."""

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


def _base_columns(dx: np.ndarray, v: np.ndarray | None) -> np.ndarray:
    cols = [dx, np.ones((len(dx), 1))] + ([] if v is None else [v])
    return np.hstack(cols)


def _chunks(n: int, size: int) -> Iterator[slice]:
    for s in range(0, n, size):
        yield slice(s, min(s + size, n))


def _bartlett_bandwidth(rho: np.ndarray, n: int) -> int:
    """Andrews (1991) AR(1) plug-in bandwidth for the Bartlett kernel (largest over score columns)."""
    rho = np.clip(rho, -0.999, 0.999)
    alpha = 4 * rho**2 / (1 - rho**2) ** 2
    lag = 1.1447 * (float(np.max(alpha)) * n) ** (1 / 3)
    return int(min(max(np.ceil(lag), 0), n // 4))


def _weighted_fit(dx: np.ndarray, w: np.ndarray, v: np.ndarray | None, weights: np.ndarray,
                  layout: _Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, float]:
    """WLS of the stacked rows; returns (params, cov_hac, cov_iid, residuals (N,3), lag, rss_w)."""
    n, p = len(dx), layout.size
    sel = layout.selections()
    w2 = weights**2
    # Pass 1: normal equations from the small moment matrix of the base columns (no N x P regressor).
    zz = np.zeros((sel.shape[1], sel.shape[1]))
    zy = np.zeros((sel.shape[1], 3))
    for sl in _chunks(n, _CHUNK):
        z = _base_columns(dx[sl], None if v is None else v[sl])
        zz += z.T @ z
        zy += z.T @ w[sl]
    h = sum(w2[r] * sel[r].T @ zz @ sel[r] for r in range(3))
    b = sum(w2[r] * sel[r].T @ zy[:, r] for r in range(3))
    scale = np.sqrt(np.diag(h))
    scale[scale == 0] = 1.0
    hs = h / np.outer(scale, scale)
    if np.linalg.cond(hs) > 1e12:
        raise IdentificationError("the regressor is rank deficient (parameters not separable from the data)")
    h_inv = np.linalg.inv(hs) / np.outer(scale, scale)
    params = h_inv @ b
    row_params = np.stack([sel[r] @ params for r in range(3)], axis=1)  # (nz, 3)

    # Pass 2: residuals, scores g_n = sum_r w_r^2 e_nr z_n M_r (one product with the stacked M_r), AR(1)
    # of the scores, batch sums.
    sel_stacked = sel.reshape(-1, p)
    batch = max(1, int(np.ceil(n / _MAX_BATCHES)))
    chunk = (_CHUNK // batch + 1) * batch
    residuals = np.empty_like(w)
    sums = []
    gg0 = np.zeros(p)
    gg1 = np.zeros(p)
    last = None
    for sl in _chunks(n, chunk):
        z = _base_columns(dx[sl], None if v is None else v[sl])
        e = w[sl] - z @ row_params
        residuals[sl] = e
        g = np.hstack([z * (w2[r] * e[:, r])[:, None] for r in range(3)]) @ sel_stacked
        gg0 += np.sum(g * g, axis=0)
        if last is not None:
            gg1 += last * g[0]
        gg1 += np.sum(g[1:] * g[:-1], axis=0)
        last = g[-1]
        m = len(g) // batch * batch
        sums.append(g[:m].reshape(-1, batch, p).sum(axis=1))
        if m < len(g):
            sums.append(g[m:].sum(axis=0, keepdims=True))
    rss_w = float(np.sum((residuals * weights) ** 2))
    dof = max(3 * n - p, 1)
    cov_iid = h_inv * rss_w / dof
    rho = np.divide(gg1, gg0, out=np.zeros(p), where=gg0 > 0)
    lag = _bartlett_bandwidth(rho, n)
    # Bartlett long-run covariance = overlapping batch means of window lag+1 (in whole stored batches).
    window = max(1, int(round((lag + 1) / batch)))
    c = np.vstack([np.zeros((1, p)), np.cumsum(np.vstack(sums), axis=0)])
    moving = c[window:] - c[:-window]
    span = window * batch
    s = moving.T @ moving / span * batch * n / max(n - span + batch, 1)
    cov_hac = h_inv @ s @ h_inv * n / max(n - p, 1)
    return params, cov_hac, cov_iid, residuals, lag, rss_w


def _row_weights(dx: np.ndarray, w: np.ndarray, v: np.ndarray | None) -> np.ndarray:
    """Inverse residual RMS of each wrench row from the unweighted full-model fit."""
    layout = _Layout(symmetric=False, damping=v is not None)
    _, _, _, res, _, _ = _weighted_fit(dx, w, v, np.ones(3), layout)
    sigma = np.sqrt(np.mean(res**2, axis=0))
    floor = 1e-9 * max(float(np.max(np.std(w, axis=0))), 1e-300)
    return 1.0 / np.maximum(sigma, floor)


def fit_stiffness(poses: np.ndarray, wrenches: np.ndarray, velocities: np.ndarray | None = None, *,
                  symmetric: bool = True, thresholds: MotionThresholds = MotionThresholds(),
                  weights: np.ndarray | None = None) -> StiffnessFit:
    """Least-squares K (symmetric: 6 parameters, else 9) with preload and optional damping term.

    poses (N, 3) [m, m, rad], wrenches (N, 3) external wrench [N, N, N m], velocities (N, 3) dX/dt or None
    (no damping term).
    """
    # Sugar & Kumar 2002, eq 33; Sec. 3.3 "a simple least squares fit ... the six parameters"
    x = _as_samples("poses", poses)
    w = _as_samples("wrenches", wrenches, len(x))
    v = None if velocities is None else _as_samples("velocities", velocities, len(x))
    layout = _Layout(symmetric, v is not None)
    if 3 * len(x) < 2 * layout.size or len(x) < 10:
        raise IdentificationError(f"{len(x)} samples are too few for {layout.size} parameters; record longer")
    ex = check_excitation(x, thresholds)
    ref = x.mean(axis=0)
    dx = x - ref
    if weights is None:
        weights = _row_weights(dx, w, v)
    params, cov, cov_iid, res, lag, _ = _weighted_fit(dx, w, v, np.asarray(weights, float), layout)
    se = np.sqrt(np.maximum(np.diag(cov), 0))
    se_iid = np.sqrt(np.maximum(np.diag(cov_iid), 0))
    kse, kse_iid = se[: layout.nk], se_iid[: layout.nk]
    ratio = np.divide(kse_iid, kse, out=np.ones_like(kse), where=kse > 0)
    return StiffnessFit(
        stiffness=params[layout.k],
        stderr=se[layout.k],
        stderr_iid=se_iid[layout.k],
        offset_wrench=params[layout.offset],
        offset_stderr=se[layout.offset],
        damping=None if layout.d is None else params[layout.d],
        damping_stderr=None if layout.d is None else se[layout.d],
        reference_pose=ref,
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        samples=len(x),
        effective_samples=float(len(x) * np.median(ratio**2)),
        correlation_lag=lag,
        symmetric=symmetric,
        excitation=ex,
    )


def identify_stiffness(poses: np.ndarray, wrenches: np.ndarray, velocities: np.ndarray | None = None, *,
                       thresholds: MotionThresholds = MotionThresholds()) -> Identification:
    """Symmetric and full fits of the same samples with the same row weights (see fit_stiffness)."""
    x = _as_samples("poses", poses)
    w = _as_samples("wrenches", wrenches, len(x))
    v = None if velocities is None else _as_samples("velocities", velocities, len(x))
    check_excitation(x, thresholds)
    if len(x) < 10:
        raise IdentificationError(f"{len(x)} samples are too few; record longer")
    weights = _row_weights(x - x.mean(axis=0), w, v)
    return Identification(
        symmetric=fit_stiffness(x, w, v, symmetric=True, thresholds=thresholds, weights=weights),
        full=fit_stiffness(x, w, v, symmetric=False, thresholds=thresholds, weights=weights),
    )


def relative_error(stiffness: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(K - K_ref)_ij / sqrt(|K_ref_ii K_ref_jj|): unit-free, meaningful where K_ref_ij = 0."""
    k = np.asarray(stiffness, float).reshape(3, 3)
    ref = np.asarray(reference, float).reshape(3, 3)
    d = np.sqrt(np.abs(np.diag(ref)))
    scale = np.outer(d, d)
    return np.divide(k - ref, scale, out=np.full((3, 3), np.nan), where=scale > 0)


@dataclass(frozen=True)
class CartesianSamples:
    """Limb measurements mapped to the end effector; `valid` marks samples with an assembly."""

    poses: np.ndarray  # (N, 3) X [m, m, rad]
    wrenches: np.ndarray  # (N, 3) external wrench -B(X) F [N, N, N m]
    velocities: np.ndarray | None  # (N, 3) dX/dt = B^-T dl/dt, or None
    valid: np.ndarray  # (N,) bool
    first_error: str | None  # the kinematics error of the first invalid sample


def cartesian_samples(geometry: ArmGeometry, lengths: np.ndarray, forces: np.ndarray,
                      length_rates: np.ndarray | None = None,
                      progress: Callable[[int, int], None] | None = None) -> CartesianSamples:
    """X by forward kinematics, W = -B(X) F, and dX/dt = B^-T dl/dt from limb_states arrays (N, 3).

    Samples whose lengths have no assembly (or are not finite) are marked invalid, not raised.
    """
    # Sugar & Kumar 2002, eq 1–5 (X), eq 41 (W = -B F at rest), eq 42–44 (J = B^-T)
    lens = np.asarray(lengths, float)
    f = np.asarray(forces, float)
    if lens.ndim != 2 or lens.shape[1] != 3 or f.shape != lens.shape:
        raise IdentificationError(f"lengths and forces must both be (N, 3), got {lens.shape} and {f.shape}")
    fk = BatchForwardKinematics(geometry)
    n = len(lens)
    poses = np.full((n, 3), np.nan)
    wrenches = np.full((n, 3), np.nan)
    valid = np.isfinite(lens).all(axis=1) & np.isfinite(f).all(axis=1)
    first_error = None if valid.all() else "non-finite limb length or force"
    rates = None if length_rates is None else np.asarray(length_rates, float)
    velocities = None if rates is None or rates.shape != lens.shape else np.full((n, 3), np.nan)
    previous = None
    for sl in _chunks(n, _FK_CHUNK):  # blocks that stay in cache; the last pose continues the next block
        chunk_poses, chunk_valid, error = fk(lens[sl], previous)
        if (valid[sl] & ~chunk_valid).any() and first_error is None:
            first_error = error
        ok = valid[sl] & chunk_valid
        valid[sl] = ok
        rows = np.flatnonzero(ok) + sl.start
        poses[rows] = chunk_poses[ok]
        b = transmission_matrices(geometry, poses[rows])
        wrenches[rows] = -np.einsum("nij,nj->ni", b, f[rows])
        if velocities is not None and len(rows):
            velocities[rows] = np.linalg.solve(np.transpose(b, (0, 2, 1)), rates[rows][..., None])[..., 0]
        previous = chunk_poses[-1] if len(chunk_poses) and chunk_valid[-1] else None
        if progress is not None:
            progress(sl.stop, n)
    if velocities is not None and not np.isfinite(velocities[valid]).all():
        velocities = None  # a rate is missing somewhere: the caller differentiates the poses instead
    return CartesianSamples(poses, wrenches, velocities, valid, first_error)
