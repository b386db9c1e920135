"""Cost of one stiffness_estimator update (the 10 Hz fit) with and without the spread-of-windows error.

    python benchmarks/bench_online_estimator.py
One update fits the last 4 s of 1 kHz samples (4000, the node's defaults, damping term on): the fit with
its Newey-West error is what the node did before; the same plus recording the estimate and the scatter
of the last disjoint windows' estimates (estimate_spread) is what it does now. Baseline in the same run:
one np.linalg.lstsq of the same window, the cheapest fit an update could make.
"""

from __future__ import annotations

import time

import numpy as np

from compliant_arm_control.estimate_spread import EstimateHistory, published_stderr
from compliant_arm_control.online_estimator import fit_stiffness

RATE = 1000.0  # [Hz] limb_states
WINDOW = 4.0  # [s]
UPDATES = 200  # 10 Hz updates timed, each on its own window (20 s of samples)
REPEATS = 3


def _samples(seconds: float):
    """Operator-like motion (0.3/0.5/0.7 Hz) and a wrench K X + noise, 1 kHz."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, seconds, 1.0 / RATE)
    X = np.column_stack([a * np.sin(2 * np.pi * f * t + p) for a, f, p in
                         ((5e-3, 0.3, 0.0), (5e-3, 0.5, 1.0), (0.02, 0.7, 2.0))]) + [0.254, 0.508, 0.0]
    K = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]])
    W = X @ K.T + rng.normal(0.0, 0.05, X.shape)
    return t, X, W


def _best_ms_per_update(update, windows) -> float:
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        for w in windows:
            update(*w)
        best = min(best, (time.perf_counter() - start) / len(windows))
    return best * 1e3


def main() -> None:
    t, X, W = _samples(WINDOW + UPDATES / 10.0)
    n = int(WINDOW * RATE)
    windows = [(t[i:i + n], X[i:i + n], W[i:i + n]) for i in range(0, UPDATES * 100, 100)]

    def before(tw, Xw, Ww):
        return fit_stiffness(tw, Xw, Ww, fit_damping=True).stderr

    history = EstimateHistory()

    def after(tw, Xw, Ww):
        fit = fit_stiffness(tw, Xw, Ww, fit_damping=True)
        history.add(fit.t_start, fit.t_end, WINDOW, fit.stiffness)
        return published_stderr(fit.stderr, history.spread(fit.t_end, WINDOW))

    def spread_only(tw, Xw, Ww):
        history.add(tw[0], tw[-1], WINDOW, Ww[:3])
        return history.spread(tw[-1], WINDOW)

    baseline = _best_ms_per_update(lambda tw, Xw, Ww: np.linalg.lstsq(Xw - Xw.mean(0), Ww, rcond=None), windows)
    fit_only = _best_ms_per_update(before, windows)
    history.clear()
    with_spread = _best_ms_per_update(after, windows)
    history.clear()
    spread_cost = _best_ms_per_update(spread_only, windows)
    print(f"np.linalg.lstsq of a {n}-sample window (baseline):        {baseline:7.3f} ms/update")
    print(f"fit_stiffness with Newey-West stderr (before):           {fit_only:7.3f} ms/update")
    print(f"fit + spread of the last disjoint windows (now):         {with_spread:7.3f} ms/update")
    print(f"  of which the history and spread alone:                 {spread_cost:7.3f} ms/update")
    # ms per update x 10 updates/s = ms of CPU per second = per cent of one core / 10 x 10
    print(f"at 10 Hz: {fit_only:.2f} % -> {with_spread:.2f} % of one core")


if __name__ == "__main__":
    main()
