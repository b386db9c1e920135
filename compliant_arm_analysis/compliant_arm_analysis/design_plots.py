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


def angle_text(theta: float) -> str:
    """θ in rad to 4 decimals, never "-0.0000" for a tiny negative mean."""
    return f"{round(float(theta), 4) + 0.0:.4f} rad"


def _map_panel(fig: Any, ax: Any, xs_mm: np.ndarray, ys_mm: np.ndarray, value: np.ndarray, reachable: np.ndarray,
               label: str, cmap: str) -> None:
    """One coloured map: colours over the reachable poses only, contours, unreachable poses hatched."""
    inside = value[reachable & np.isfinite(value)]
    limits = (float(inside.min()), float(inside.max())) if inside.size else (None, None)
    mesh = ax.pcolormesh(xs_mm, ys_mm, value, shading="auto", cmap=cmap, vmin=limits[0], vmax=limits[1])
    fig.colorbar(mesh, ax=ax, label=label + " (range over the reachable poses)", shrink=0.8)
    if inside.size and limits[1] > limits[0]:
        ax.contour(xs_mm, ys_mm, np.where(reachable, value, np.nan), levels=np.linspace(*limits, 8)[1:-1],
                   colors="k", linewidths=0.4, alpha=0.6)
    ax.contourf(xs_mm, ys_mm, (~reachable).astype(float), levels=[0.5, 1.5], colors=["white"], alpha=0.6)
    ax.contourf(xs_mm, ys_mm, (~reachable).astype(float), levels=[0.5, 1.5], colors="none", hatches=["/"])
    ax.contour(xs_mm, ys_mm, reachable.astype(float), levels=[0.5], colors="k", linewidths=1.2)


def _motion_box(p_mm: np.ndarray, margin: float = 3.0) -> tuple[float, float, float, float]:
    """x0, y0, width, height [mm] of the recorded path's bounds widened by margin (visible at map scale)."""
    lo, hi = p_mm.min(axis=0) - margin, p_mm.max(axis=0) + margin
    return float(lo[0]), float(lo[1]), float(hi[0] - lo[0]), float(hi[1] - lo[1])


def _motion_panel(ax: Any, p_mm: np.ndarray, home_mm: np.ndarray) -> None:
    """The recorded path at its own scale (it spans millimetres of a map that spans decimetres)."""
    ax.plot(p_mm[:, 0], p_mm[:, 1], "-", color="tab:orange", lw=0.6, label="recorded motion")
    ax.plot(home_mm[0], home_mm[1], "o", mfc="none", mec="k", ms=9, mew=1.5, label="home")
    ax.set_title("recorded motion (zoom of the orange box)", fontsize=10)
    ax.set_xlabel("x [mm]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)


def plot_workspace_map(path: str | Path, config: Any, theta: float = 0.0, xs: Sequence[float] | None = None,
                       ys: Sequence[float] | None = None, max_condition: float | None = None,
                       poses: np.ndarray | None = None, title: str | None = None) -> Path:
    """det B [m] and log10 cond B over the grid at `theta` [rad]; unreachable poses greyed and hatched.

    Colours span the reachable poses only (the mechanism never reaches the rest), so the variation
    where the arm works is visible. `poses` (N, >= 2) [m] are drawn as the recorded path, boxed on the
    maps and at their own scale in a third panel.
    """
    # Sugar & Kumar 2002, eq 6–7 and eq 16–22, via compliant_arm_control.design.workspace_map
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from compliant_arm_control.design import workspace_map

    if xs is None or ys is None:
        gx, gy = default_grid(config)
        xs = gx if xs is None else xs
        ys = gy if ys is None else ys
    kwargs = {} if max_condition is None else {"max_condition": max_condition}
    det, cond, reachable = workspace_map(config, xs, ys, theta, **kwargs)
    xs_mm, ys_mm = np.asarray(xs) * 1e3, np.asarray(ys) * 1e3
    home = np.asarray(config.geometry.home_pose, float)[:2] * 1e3
    p_mm = np.asarray(poses, float)[:, :2] * 1e3 if poses is not None and len(poses) else None
    panels = ((det, "det B [m]", "RdBu"), (np.log10(np.where(np.isfinite(cond), cond, np.nan)), "log10 cond B", "viridis"))
    fig, axes = plt.subplots(1, 3 if p_mm is not None else 2, figsize=(17 if p_mm is not None else 12, 5.6))
    with plt.rc_context({"hatch.color": "0.55", "hatch.linewidth": 0.5}):
        for ax, (value, label, cmap) in zip(axes, panels, strict=False):
            _map_panel(fig, ax, xs_mm, ys_mm, value, reachable, label, cmap)
            ax.plot(home[0], home[1], "o", mfc="none", mec="k", ms=7, mew=1.2, label="home", zorder=4)
            if p_mm is not None:
                ax.add_patch(Rectangle(_motion_box(p_mm)[:2], *_motion_box(p_mm)[2:], fill=False, ec="tab:orange",
                                       lw=1.5, zorder=5, label="recorded motion (zoom →)"))
            ax.set_xlabel("x [mm]")
            ax.set_title(f"{label} at θ = {angle_text(theta)} (hatched: unreachable)", fontsize=10)
            ax.set_aspect("equal")
    axes[0].set_ylabel("y [mm]")
    axes[0].legend(loc="upper right", fontsize=8)
    if p_mm is not None:
        _motion_panel(axes[2], p_mm, home)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def workspace_section(out_dir: str | Path, config: Any, results: Sequence[Any], name: str = "workspace_map.png",
                      max_path_points: int = 20000) -> tuple[Path, str]:
    """The report's det B / cond B map (at the recorded mean θ, with the recorded path) and its Markdown."""
    # Sugar & Kumar 2002, eq 6–7 (B) and eq 16–22 (singular configurations)
    from compliant_arm_control.transmission import condition_number, force_transmission_matrix

    poses = [r.poses for r in results if r.identification is not None and len(r.poses)]
    path = np.concatenate(poses) if poses else np.zeros((0, 3))
    theta = float(path[:, 2].mean()) if len(path) else float(config.geometry.home_pose[2])
    pick = np.linspace(0, len(path) - 1, min(len(path), max_path_points)).astype(int) if len(path) else []
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    png = plot_workspace_map(Path(out_dir) / name, config, theta, poses=path[pick] if len(path) else None,
                             title="Transmission quality over the workspace")
    lines = ["## Transmission quality over the workspace", "",
             f"det B and the condition number of B over (x, y) at θ = {angle_text(theta)} "
             + ("(the recorded mean), with the recorded end-effector path" if len(path) else "(home)")
             + "; hatched poses are out of the actuators' stroke, on another "
             "assembly branch or too ill-conditioned for the controller.", ""]
    rows = []
    for r in results:
        if r.identification is None or not len(r.poses):
            continue
        mean = r.poses.mean(axis=0)
        b = force_transmission_matrix(config.geometry, mean)
        rows.append(f"| {r.index} | {mean[0]:.4f}, {mean[1]:.4f}, {mean[2]:.4f} | {np.linalg.det(b):.4g} | "
                    f"{condition_number(b):.4g} |")
    if rows:
        lines += ["| segment | mean pose x, y, θ [m, m, rad] | det B [m] | cond B |", "|---|---|---|---|", *rows, ""]
    lines += [f"![det B and condition number map]({name})", ""]
    return png, "\n".join(lines)
