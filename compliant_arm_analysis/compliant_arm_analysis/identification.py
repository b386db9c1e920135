"""Offline least-squares identification of the Cartesian stiffness K from poses and external wrenches.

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
means (stiffness_least_squares.py: every fit of a segment from one moments pass and one score pass).
`stderr_iid` is the naive value; `effective_samples` = N (stderr_iid / stderr)^2 (median over K).

Noise in the measured pose biases K toward zero by var(noise)/var(motion) (errors in variables); with
encoder-resolution noise (5 um) and millimetre motions this is below 1e-4 and is ignored.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from compliant_arm_control.arm_config import ArmGeometry

from .batch_kinematics import (  # noqa: F401 - recording imports transmission_matrices from here
    BatchForwardKinematics,
    limb_directions,
    transmission_matrices,
    wrench_and_velocity,
)
from .stiffness_least_squares import (
    Covariances,
    Moments,
    ParameterLayout,
    RankDeficient,
    Solution,
    covariances,
    row_weights,
    solve,
)

AXES = ("x", "y", "θ")
AXIS_UNITS = ("m", "m", "rad")
WRENCH_UNITS = ("N", "N", "N·m")

KINEMATICS_THREADS = 2  # numpy's loops release the GIL: the kinematics blocks use both cores
_FK_CHUNK = 32768  # samples per kinematics block (cache-sized temporaries; progress steps)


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
    if np.isfinite(np.add.reduce(x, axis=None)):  # one pass: a NaN or inf anywhere makes the sum non-finite
        return x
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
    d = d - d.mean(axis=0) if len(d) else d
    return _excitation_of_moments(d.T @ d, len(d))


def _excitation_of_moments(moments: np.ndarray, n: int) -> Excitation:
    """Excitation from the 3 x 3 moment matrix sum_n dX_n dX_n^T of n centred displacements."""
    if n == 0:
        return Excitation(rms=np.zeros(3), singular_values=np.zeros(3), independence=0.0,
                          weakest_direction=np.eye(3)[0])
    gram = moments / n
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
    return _checked_excitation(excitation(displacements), thresholds)


def _checked_excitation(ex: Excitation, thresholds: MotionThresholds) -> Excitation:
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


def _checked(poses: np.ndarray, wrenches: np.ndarray, velocities: np.ndarray | None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    x = _as_samples("poses", poses)
    w = _as_samples("wrenches", wrenches, len(x))
    v = None if velocities is None else _as_samples("velocities", velocities, len(x))
    return x, w, v


def _check_size(n: int, layout: ParameterLayout) -> None:
    if 3 * n < 2 * layout.size or n < 10:
        raise IdentificationError(f"{n} samples are too few for {layout.size} parameters; record longer")


def _weights(moments: Moments, w: np.ndarray, v: np.ndarray | None) -> np.ndarray:
    try:
        return row_weights(moments, v is not None, float(np.max(np.std(w, axis=0))))
    except RankDeficient as exc:
        raise IdentificationError(str(exc)) from None


def _solved(moments: Moments, layout: ParameterLayout, weights: np.ndarray) -> Solution:
    try:
        return solve(moments, layout, np.asarray(weights, float))
    except RankDeficient as exc:
        raise IdentificationError(str(exc)) from None


def _moments(x: np.ndarray, w: np.ndarray, v: np.ndarray | None, thresholds: MotionThresholds
             ) -> tuple[np.ndarray, Moments, Excitation]:
    """(mean pose, moments of the samples about it, their checked excitation): the excitation is the
    moments' displacement block, so the check costs no pass of its own."""
    ref = x.mean(axis=0) if len(x) else np.zeros(3)
    moments = Moments.of(x - ref, w, v)
    return ref, moments, _checked_excitation(_excitation_of_moments(moments.gram[:3, :3], len(x)), thresholds)


def _stiffness_fit(fit: Solution, cov: Covariances, ex: Excitation, ref: np.ndarray, n: int) -> StiffnessFit:
    layout = fit.layout
    se = np.sqrt(np.maximum(np.diag(cov.hac), 0))
    se_iid = np.sqrt(np.maximum(np.diag(cov.iid), 0))
    kse, kse_iid = se[: layout.nk], se_iid[: layout.nk]
    ratio = np.divide(kse_iid, kse, out=np.ones_like(kse), where=kse > 0)
    return StiffnessFit(
        stiffness=fit.params[layout.k],
        stderr=se[layout.k],
        stderr_iid=se_iid[layout.k],
        offset_wrench=fit.params[layout.offset],
        offset_stderr=se[layout.offset],
        damping=None if layout.d is None else fit.params[layout.d],
        damping_stderr=None if layout.d is None else se[layout.d],
        reference_pose=ref,
        residual_rms=cov.residual_rms,
        samples=n,
        effective_samples=float(n * np.median(ratio**2)),
        correlation_lag=cov.lag,
        symmetric=layout.nk == 6,
        excitation=ex,
    )


def fit_stiffness(poses: np.ndarray, wrenches: np.ndarray, velocities: np.ndarray | None = None, *,
                  symmetric: bool = True, thresholds: MotionThresholds = MotionThresholds(),
                  weights: np.ndarray | None = None) -> StiffnessFit:
    """Least-squares K (symmetric: 6 parameters, else 9) with preload and optional damping term.

    poses (N, 3) [m, m, rad], wrenches (N, 3) external wrench [N, N, N m], velocities (N, 3) dX/dt or None
    (no damping term).
    """
    # Sugar & Kumar 2002, eq 33; Sec. 3.3 "a simple least squares fit ... the six parameters"
    x, w, v = _checked(poses, wrenches, velocities)
    layout = ParameterLayout(symmetric, v is not None)
    _check_size(len(x), layout)
    ref, moments, ex = _moments(x, w, v, thresholds)
    fit = _solved(moments, layout, _weights(moments, w, v) if weights is None else weights)
    return _stiffness_fit(fit, covariances(moments, [fit])[0], ex, ref, len(x))


def identify_stiffness(poses: np.ndarray, wrenches: np.ndarray, velocities: np.ndarray | None = None, *,
                       thresholds: MotionThresholds = MotionThresholds()) -> Identification:
    """Symmetric and full fits of the same samples with the same row weights (see fit_stiffness), from one
    moments pass and one pass for both fits' standard errors."""
    x, w, v = _checked(poses, wrenches, velocities)
    ref, moments, ex = _moments(x, w, v, thresholds)
    if len(x) < 10:
        raise IdentificationError(f"{len(x)} samples are too few; record longer")
    weights = _weights(moments, w, v)
    layouts = [ParameterLayout(symmetric, v is not None) for symmetric in (True, False)]
    for layout in layouts:
        _check_size(len(x), layout)
    fits = [_solved(moments, layout, weights) for layout in layouts]
    symmetric, full = (_stiffness_fit(f, c, ex, ref, len(x)) for f, c in zip(fits, covariances(moments, fits),
                                                                               strict=True))
    return Identification(symmetric=symmetric, full=full)


def _chunks(n: int, size: int) -> Iterator[slice]:
    for s in range(0, n, size):
        yield slice(s, min(s + size, n))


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
    poses = np.empty((n, 3))  # every block writes its rows: NaN where a sample has no assembly
    wrenches = np.empty((n, 3))
    valid = np.isfinite(lens).all(axis=1) & np.isfinite(f).all(axis=1)
    first_error = None if valid.all() else "non-finite limb length or force"
    rates = None if length_rates is None else np.asarray(length_rates, float)
    velocities = None if rates is None or rates.shape != lens.shape else np.empty((n, 3))

    def block(sl: slice, previous: np.ndarray | None) -> tuple[np.ndarray | None, str | None]:
        """One block into the output arrays (disjoint rows: blocks may run on two threads)."""
        chunk_poses, chunk_valid, error = fk(lens[sl], previous)
        error = error if (valid[sl] & ~chunk_valid).any() else None
        ok = valid[sl] & chunk_valid
        valid[sl] = ok
        every = bool(ok.all())
        if not every:
            for out in (poses, wrenches) if velocities is None else (poses, wrenches, velocities):
                out[sl][~ok] = np.nan
        rows = sl if every else np.flatnonzero(ok) + sl.start  # a slice when all are valid: no gathers
        poses[rows] = chunk_poses if every else chunk_poses[ok]
        w, v = wrench_and_velocity(geometry, poses[rows], f[rows], None if velocities is None else rates[rows])
        wrenches[rows] = w
        if v is not None:
            velocities[rows] = v
        return (chunk_poses[-1] if len(chunk_poses) and chunk_valid[-1] else None), error

    blocks = list(_chunks(n, _FK_CHUNK))  # blocks that stay in cache
    if fk.plan is not None:  # closed form: samples independent, the blocks run on both cores
        with ThreadPoolExecutor(max_workers=KINEMATICS_THREADS) as pool:
            for sl, (_, error) in zip(blocks, pool.map(lambda sl: block(sl, None), blocks), strict=True):
                first_error = first_error or error
                if progress is not None:
                    progress(sl.stop, n)
    else:  # Newton from the previous pose: in order, the last pose continues the next block
        previous = None
        for sl in blocks:
            previous, error = block(sl, previous)
            first_error = first_error or error
            if progress is not None:
                progress(sl.stop, n)
    if velocities is not None and not np.isfinite(velocities[valid]).all():
        velocities = None  # a rate is missing somewhere: the caller differentiates the poses instead
    return CartesianSamples(poses, wrenches, velocities, valid, first_error)
