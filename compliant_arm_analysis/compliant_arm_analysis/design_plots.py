"""Workspace maps of the transmission quality: det B and cond B over (x, y) at a fixed theta, as PNG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np


def default_grid(config: Any, half_width: float = 0.15, points: int = 121) -> tuple[np.ndarray, np.ndarray]:
    """x and y grids of +-half_width [m] about the home pose."""
    home = np.asarray(config.geometry.home_pose, float)
    offsets = np.linspace(-half_width, half_width, points)
    return home[0] + offsets, home[1] + offsets


def plot_workspace_map(path: str | Path, config: Any, theta: float = 0.0, xs: Sequence[float] | None = None,
                       ys: Sequence[float] | None = None, max_condition: float | None = None) -> Path:
    """det B [m] and log10 cond B over the grid at `theta` [rad]; unreachable poses hatched grey."""
    # 000_ce02b1a2665016a5.txt eqs 6-7 and 16-22, via compliant_arm_control.design.workspace_map
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from compliant_arm_control.design import workspace_map

    if xs is None or ys is None:
        gx, gy = default_grid(config)
        xs = gx if xs is None else xs
        ys = gy if ys is None else ys
    kwargs = {} if max_condition is None else {"max_condition": max_condition}
    det, cond, reachable = workspace_map(config, xs, ys, theta, **kwargs)
    xs_mm, ys_mm = np.asarray(xs) * 1e3, np.asarray(ys) * 1e3
    home = np.asarray(config.geometry.home_pose, float) * [1e3, 1e3, 1.0]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), sharey=True)
    panels = ((det, "det B [m]", "RdBu"), (np.log10(np.where(np.isfinite(cond), cond, np.nan)), "log10 cond B", "viridis"))
    for ax, (value, label, cmap) in zip(axes, panels, strict=True):
        mesh = ax.pcolormesh(xs_mm, ys_mm, value, shading="auto", cmap=cmap)
        fig.colorbar(mesh, ax=ax, label=label)
        ax.contour(xs_mm, ys_mm, np.nan_to_num(value, nan=0.0), levels=8, colors="k", linewidths=0.4, alpha=0.5)
        ax.contourf(xs_mm, ys_mm, (~reachable).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.contour(xs_mm, ys_mm, reachable.astype(float), levels=[0.5], colors="k", linewidths=1.2)
        ax.plot(home[0], home[1], "k+", ms=12, mew=2, label="home")
        ax.set_xlabel("x [mm]")
        ax.set_title(f"{label} at θ = {theta:.3g} rad (hatched: unreachable)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y [mm]")
    axes[0].legend(loc="upper right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
