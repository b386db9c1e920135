"""Step responses from a recording: the end effector's displacement after a step of the external wrench.

Pure (numpy; matplotlib only to draw): the demo applies steps on `sim/external_wrench` with and without
the Cartesian damping D and compares the recorded `sim/ee_pose` after each. A step is a change of the
applied wrench on one axis; its response is the pose less the mean pose just before the step; its
overshoot is how far the peak goes past the final value, relative to the final value (the mass-spring-
damper M Xdd + D Xd + K X = W of the impedance law, Sugar & Kumar 2002, eq 33 with D beside K).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

AXES = ("x", "y", "θ")


@dataclass(frozen=True)
class WrenchStep:
    """The applied wrench on `axis` jumps from `before` to `after` at `time` [s]."""

    time: float
    axis: int
    before: float
    after: float


@dataclass(frozen=True)
class StepMetrics:
    """Final displacement (mean over the window's tail), peak, overshoot = (peak - final) / final, peak time."""

    final: float
    peak: float
    overshoot: float
    peak_time: float


def wrench_steps(times: Sequence[float], wrenches: np.ndarray, axis: int, min_change: float = 1e-9) -> list[WrenchStep]:
    """Every change of the applied wrench on `axis` (wrenches (n, 3): fx, fy, mz) by more than `min_change`.

    The wrench is held between messages, so a repeated value is not a step; the first message is a step
    from zero (the simulator starts with no wrench)."""
    t = np.asarray(times, dtype=float)
    w = np.asarray(wrenches, dtype=float).reshape(len(t), 3)[:, axis]
    steps, held = [], 0.0
    for ti, wi in zip(t, w, strict=True):
        if abs(wi - held) > min_change:
            steps.append(WrenchStep(float(ti), axis, float(held), float(wi)))
            held = float(wi)
    return steps


def value_at(times: Sequence[float], values: np.ndarray, t: float) -> np.ndarray | None:
    """The row of `values` in force at `t`: the last one recorded at or before t (None before the first)."""
    i = int(np.searchsorted(np.asarray(times, dtype=float), t, side="right")) - 1
    return None if i < 0 else np.asarray(values)[i]


def step_response(times: Sequence[float], poses: np.ndarray, t_step: float, duration: float,
                  baseline: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """(t - t_step, pose - mean pose over [t_step - baseline, t_step)) for t_step <= t < t_step + duration.

    Raises ValueError when no pose was recorded before the step or within the window."""
    t = np.asarray(times, dtype=float)
    x = np.asarray(poses, dtype=float).reshape(len(t), -1)
    before = (t >= t_step - baseline) & (t < t_step)
    window = (t >= t_step) & (t < t_step + duration)
    if not before.any() or not window.any():
        raise ValueError(f"no pose recorded {'before' if not before.any() else 'after'} the step at t = {t_step:.3f} s")
    return t[window] - t_step, x[window] - x[before].mean(axis=0)


def step_metrics(t_rel: Sequence[float], displacement: Sequence[float], tail: float = 0.25) -> StepMetrics:
    """Overshoot of one axis' response: final = mean over the last `tail` of the window, peak = the
    largest excursion in the final value's direction."""
    t = np.asarray(t_rel, dtype=float)
    d = np.asarray(displacement, dtype=float)
    if len(d) < 4:
        raise ValueError(f"a step response needs at least 4 samples, got {len(d)}")
    final = float(d[t >= t[0] + (1.0 - tail) * (t[-1] - t[0])].mean())
    if final == 0.0:
        raise ValueError("the response ends where it started: no step to measure")
    i = int(np.argmax(d * np.sign(final)))
    return StepMetrics(final, float(d[i]), float((d[i] - final) / final), float(t[i]))


def plot_step_responses(path: str | Path, curves: Mapping[str, tuple[np.ndarray, np.ndarray]], axis: int,
                        title: str) -> Path:
    """One figure: each labelled response's displacement on `axis` (mm or mrad) against time since the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for label, (t, d) in curves.items():
        ax.plot(np.asarray(t) * 1e3, np.asarray(d)[:, axis] * 1e3, label=label)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("time since the wrench step [ms]")
    ax.set_ylabel(f"Δ{AXES[axis]} [{'mrad' if axis == 2 else 'mm'}]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
