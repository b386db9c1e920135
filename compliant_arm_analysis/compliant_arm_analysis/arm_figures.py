"""Report figures drawn with the markers' geometry (compliant_arm_control.arm_drawing): stiffness ellipses per
segment (desired, identified, 2002 hardware as in Table 1) and snapshots of the arm from its limb states.

Ellipse: the translational force ellipse {K_tt u : |u| = 1} of the 2x2 block K_tt (θ held), the same one
`arm_markers` draws (see arm_drawing's docstring); its semi-axes are |eigenvalues| of sym(K_tt) in N/m.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .paper_table1 import to_paper_units

# Line styles of the three stiffnesses a segment is compared by.
ELLIPSE_STYLES = {"desired": ("k", "--"), "identified": ("tab:orange", "-"), "2002 hardware": ("tab:green", ":")}
SNAPSHOTS = 4


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def segment_stiffnesses(r: Any) -> dict[str, np.ndarray]:
    """name -> 3x3 K (SI) of the segment: desired (if known), identified (symmetric fit), 2002 hardware (Table 1)."""
    out = {}
    if r.desired is not None:
        out["desired"] = np.asarray(r.desired, float).reshape(3, 3)
    if r.identification is not None:
        out["identified"] = r.identification.symmetric.stiffness
    if r.table1 is not None:
        out["2002 hardware"] = r.table1.hardware
    return out


def _paper_label(name: str, k: np.ndarray) -> str:
    p = to_paper_units(k)
    return (f"{name}: Kxx {k[0, 0]:.0f}, Kxy {k[0, 1]:.0f}, Kyy {k[1, 1]:.0f} N/m "
            f"({p[0, 0]:.3g}, {p[0, 1]:.3g}, {p[1, 1]:.3g} N/cm)")


def plot_stiffness_ellipses(path: str | Path, r: Any) -> Path:
    """Left: force ellipses {K_tt u : |u| = 1} [N/m] with principal axes; right: Kθθ, Kxθ, Kyθ as bars."""
    from compliant_arm_control.arm_drawing import stiffness_ellipse

    plt = _pyplot()
    stiffnesses = segment_stiffnesses(r)
    fig, (ax, bars) = plt.subplots(1, 2, figsize=(12, 6.2), gridspec_kw={"width_ratios": [1.25, 1]})
    for name in sorted(stiffnesses, key=lambda n: n == "desired"):  # desired (dashed) on top
        k = stiffnesses[name]
        colour, style = ELLIPSE_STYLES[name]
        e = stiffness_ellipse(k, (0.0, 0.0), 1.0, points=180)
        ax.plot(e.outline[:, 0], e.outline[:, 1], style, color=colour, lw=1.8, label=_paper_label(name, k))
        for i in range(2):
            tip = e.semi_axes[i] * e.axes[:, i]
            ax.plot([-tip[0], tip[0]], [-tip[1], tip[1]], style, color=colour, lw=0.8, alpha=0.7)
    ax.axhline(0, color="0.8", lw=0.6)
    ax.axvline(0, color="0.8", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("force change in x per unit displacement [N/m]")
    ax.set_ylabel("force change in y per unit displacement [N/m]")
    ax.set_title("translational force ellipse {K_tt u : |u| = 1} (θ held)", fontsize=10)
    ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.13))
    ax.grid(True, alpha=0.3)
    names = list(stiffnesses)
    entries = (((2, 2), "Kθθ [N·m/rad]"), ((0, 2), "Kxθ [N/rad]"), ((1, 2), "Kyθ [N/rad]"))
    width = 0.8 / max(len(names), 1)
    for n, name in enumerate(names):
        colour, _ = ELLIPSE_STYLES[name]
        values = [stiffnesses[name][ij] for ij, _ in entries]
        where = np.arange(len(entries)) + (n - (len(names) - 1) / 2) * width
        drawn = bars.bar(where, values, width, color=colour, alpha=0.75, label=name)
        bars.bar_label(drawn, fmt="%.3g", fontsize=7)
    bars.set_xticks(np.arange(len(entries)), [label for _, label in entries])
    bars.axhline(0, color="0.5", lw=0.6)
    bars.set_title("rotational and coupling entries (SI)", fontsize=10)
    bars.legend(fontsize=8)
    bars.grid(True, axis="y", alpha=0.3)
    fig.suptitle(f"segment {r.index}: stiffness" + (f" — Table 1 experiment {r.table1.number}" if r.table1 else ""))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def segment_limb_states(r: Any, config: Any) -> tuple[np.ndarray, np.ndarray]:
    """(lengths, forces) (N, 3) of a segment: the recorded ones when the result carries them, else the inverse
    kinematics of its poses and F = -B^-1 W of its wrenches (the exact inverse of what identify computed)."""
    from .batch_kinematics import inverse_kinematics_many, transmission_matrices

    if getattr(r, "lengths", None) is not None and getattr(r, "forces", None) is not None:
        return np.asarray(r.lengths, float), np.asarray(r.forces, float)
    poses = np.asarray(r.poses, float)
    if len(poses) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    lengths = inverse_kinematics_many(config.geometry, poses)
    # Sugar & Kumar 2002, eq 41: W_ext = -B F
    forces = -np.linalg.solve(transmission_matrices(config.geometry, poses), np.asarray(r.wrenches, float)[..., None])
    return lengths, forces[..., 0]


def snapshot_indices(poses: np.ndarray, snapshots: int = SNAPSHOTS) -> np.ndarray:
    """Samples spread over the motion, in time order: the pose farthest from the mean, then each time the pose
    farthest from those already picked (displacements in units of each axis' RMS, so x, y and θ count alike)."""
    if len(poses) == 0:
        return np.zeros(0, int)
    d = np.asarray(poses, float) - np.mean(poses, axis=0)
    rms = np.sqrt(np.mean(d * d, axis=0))
    d = d / np.where(rms > 0.0, rms, 1.0)
    picks = [int(np.argmax(np.linalg.norm(d, axis=1)))]
    nearest = np.linalg.norm(d - d[picks[0]], axis=1)
    while len(picks) < min(snapshots, len(d)) and nearest.max() > 0.0:
        picks.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(d - d[picks[-1]], axis=1))
    return np.array(sorted(picks))


def snapshot_scales(config: Any, forces: np.ndarray, wrenches: np.ndarray, k: np.ndarray | None) -> dict[str, float]:
    """Drawing scales that make the segment's largest force, deflection, wrench and ellipse visible."""
    peak_force = float(np.max(np.abs(forces))) if len(forces) else 0.0
    peak_deflection = float(np.max(np.abs(forces) / config.limbs.spring_stiffness)) if len(forces) else 0.0
    peak_wrench = float(np.max(np.hypot(wrenches[:, 0], wrenches[:, 1]))) if len(wrenches) else 0.0
    peak_k = float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (k[:2, :2] + k[:2, :2].T))))) if k is not None else 0.0
    return {"force_range": peak_force if peak_force > 0 else 1.0,
            "deflection_scale": 0.04 / peak_deflection if peak_deflection > 0 else 1.0,
            "wrench_scale": 0.1 / peak_wrench if peak_wrench > 0 else 0.0,
            "ellipse_scale": 0.1 / peak_k if peak_k > 0 else 0.0}


def _draw_arm(ax, picture: Any, force_range: float, stiffness: np.ndarray | None, scales: dict[str, float]) -> None:
    from compliant_arm_control.arm_drawing import force_colour, stiffness_ellipse

    for i, limb in enumerate(picture.limbs):
        colour = force_colour(limb.force, force_range)
        ax.plot([limb.ground[0], limb.spring[0][0]], [limb.ground[1], limb.spring[0][1]], "-", color=colour, lw=3.5)
        ax.plot(limb.spring[:, 0], limb.spring[:, 1], "-", color=colour, lw=1.2)
        ax.plot(limb.stroke_ends[:, 0], limb.stroke_ends[:, 1], "-", color="tab:green", lw=6, alpha=0.3)
        middle = 0.5 * (limb.ground + limb.moving)
        ax.annotate(f"F{i + 1} {limb.force:+.2f} N", middle, fontsize=7, ha="center",
                    bbox={"boxstyle": "round", "fc": "white", "ec": colour, "alpha": 0.85})
    ax.plot(picture.link[:, 0], picture.link[:, 1], "-", color="0.25", lw=2.5)
    pivots = np.array([p for limb in picture.limbs for p in (limb.ground, limb.moving)])
    ax.plot(pivots[:, 0], pivots[:, 1], "o", color="0.15", ms=4)
    x, y, _ = picture.pose
    fx, fy, _ = picture.wrench
    w = scales["wrench_scale"]
    ax.annotate("", (x + w * fx, y + w * fy), (x, y),
                arrowprops={"arrowstyle": "-|>", "color": "tab:purple", "lw": 1.5})
    if stiffness is not None:
        e = stiffness_ellipse(stiffness, (x, y), scales["ellipse_scale"])
        ax.plot(e.outline[:, 0], e.outline[:, 1], "-", color="tab:orange", lw=1)


def _path_panel(ax: Any, poses: np.ndarray, picks: np.ndarray) -> None:
    mean = poses.mean(axis=0)
    offsets = (poses - mean) * 1e3
    ax.plot(offsets[:, 0], offsets[:, 1], "-", color="tab:blue", lw=0.5, alpha=0.6)
    for n, i in enumerate(picks):
        ax.plot(offsets[i, 0], offsets[i, 1], "o", color="tab:red", ms=6)
        ax.annotate(f" {n + 1}", offsets[i, :2], fontsize=10, color="tab:red")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x − mean [mm]")
    ax.set_ylabel("y − mean [mm]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"reference point about its mean ({mean[0]:.4f}, {mean[1]:.4f}) m", fontsize=9)


def _force_panel(ax: Any, forces: np.ndarray, times: np.ndarray | None, picks: np.ndarray) -> None:
    t = np.asarray(times, float) if times is not None else np.arange(len(forces), dtype=float)
    step = max(1, len(t) // 4000)
    for i, colour in enumerate(("tab:purple", "tab:olive", "tab:cyan")):
        ax.plot(t[::step], forces[::step, i], "-", lw=0.7, color=colour, label=f"F{i + 1}")
    for n, i in enumerate(picks):
        ax.axvline(t[i], color="0.4", lw=0.8, ls="--")
        ax.annotate(f"{n + 1}", (t[i], 1.0), xycoords=("data", "axes fraction"), ha="center", va="bottom",
                    fontsize=10, color="tab:red")
    ax.set_xlabel("t [s]" if times is not None else "sample")
    ax.set_ylabel("limb force F [N] (+ compression)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")


def plot_arm_snapshots(path: str | Path, r: Any, config: Any, times: Sequence[float] | None = None) -> Path:
    """Top: the arm at a few poses spread over the segment's motion (true scale); bottom: the end-effector path about its
    mean and the limb forces over the segment, the instants marked."""
    from compliant_arm_control.arm_drawing import ArmDrawer, DrawingScales

    plt = _pyplot()
    lengths, forces = segment_limb_states(r, config)
    picks = snapshot_indices(r.poses)
    k = r.identification.symmetric.stiffness if r.identification is not None else None
    scales = snapshot_scales(config, forces, r.wrenches, k)
    drawer = ArmDrawer(config, DrawingScales.for_arm(config, force_range=scales["force_range"],
                                                     deflection_scale=scales["deflection_scale"]))
    fig = plt.figure(figsize=(13, 8.4))
    grid = fig.add_gridspec(2, max(len(picks), 2), height_ratios=[1.3, 1])
    mean = r.poses.mean(axis=0)
    for n, i in enumerate(picks):
        ax = fig.add_subplot(grid[0, n])
        picture = drawer.picture(lengths[i], forces[i])
        _draw_arm(ax, picture, drawer.scales.force_range, k, scales)
        when = f"{n + 1}: t = {times[i]:.2f} s" if times is not None else f"{n + 1}: sample {i + 1} of {len(lengths)}"
        dx = (np.asarray(picture.pose) - mean) * 1e3
        ax.set_title(f"{when}\nΔx {dx[0]:+.2f} mm, Δy {dx[1]:+.2f} mm, Δθ {dx[2]:+.1f} mrad", fontsize=8.5)
        ax.set_aspect("equal")
        ax.set_xlim(-0.08, 0.6)
        ax.set_ylim(-0.05, 0.72)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("x [m]", fontsize=8)
        if n == 0:
            ax.set_ylabel("y [m]", fontsize=8)
    half = max(len(picks), 2) // 2
    _path_panel(fig.add_subplot(grid[1, :half]), r.poses, picks)
    _force_panel(fig.add_subplot(grid[1, half:]), forces, times, picks)
    fig.suptitle(f"segment {r.index}: the arm at {len(picks)} poses spread over its motion\n"
                 f"limbs coloured by force (grey 0, red +{scales['force_range']:.3g} N compression, blue extension); "
                 f"springs drawn shorter by {scales['deflection_scale']:.3g}× their compression; green: stroke limits\n"
                 f"purple: external force ({1e3 * scales['wrench_scale']:.3g} mm/N); orange: identified K_tt force "
                 f"ellipse ({1e3 * scales['ellipse_scale']:.3g} mm per N/m)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
