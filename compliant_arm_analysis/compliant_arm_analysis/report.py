"""Identification results as JSON, a Markdown/HTML report with the paper-style table, and force plots.

Tables give SI beside the paper's units (N/cm, N/rad, N*cm/rad; Sugar & Kumar 2002, Table 1).
Plots follow Figs 13-15: measured wrench against displacement per axis with the desired-K line.
"""

from __future__ import annotations

import html
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .identification import AXES, Identification, StiffnessFit, relative_error
from .paper_table1 import PAPER_UNIT_NAMES, SI_UNIT_NAMES, Table1Experiment, to_paper_units
from .segments import Segment

ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # the six parameters of a symmetric K
_MAX_PLOT_POINTS = 4000


@dataclass
class SegmentResult:
    """One segment: its identification (or why there is none) and the samples it used."""

    index: int  # 1-based
    segment: Segment
    identification: Identification | None
    desired: np.ndarray | None
    desired_source: str | None  # 'controller_status', 'parameter_events', 'passive' or None
    table1: Table1Experiment | None
    error: str | None = None
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    wrenches: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    velocities: np.ndarray | None = None
    # The segment's recorded samples behind poses/wrenches, when the caller has them (snapshot figure):
    # times [s], limb lengths [m] and forces [N], (N,) and (N, 3).
    times: np.ndarray | None = None
    lengths: np.ndarray | None = None
    forces: np.ndarray | None = None
    desired_damping: np.ndarray | None = None  # D commanded beside K [SI] (controller_status.target_damping)

    @property
    def samples(self) -> int:
        return len(self.poses)


def _m(a: np.ndarray | None) -> list[list[float]] | None:
    return None if a is None else [[float(v) for v in row] for row in np.asarray(a).reshape(3, 3)]


def _v(a: np.ndarray | None) -> list[float] | None:
    return None if a is None else [float(v) for v in np.asarray(a).ravel()]


def segment_json(r: SegmentResult) -> dict[str, Any]:
    """The interface's segment record (SI) with extra keys; None-valued K for a failed segment."""
    ident = r.identification
    sym = ident.symmetric if ident else None
    full = ident.full if ident else None
    out: dict[str, Any] = {
        "t_start": float(r.segment.t_start),
        "t_end": float(r.segment.t_end),
        "samples": int(r.samples),
        "stiffness": _m(sym.stiffness) if sym else None,
        "stderr": _m(sym.stderr) if sym else None,
        "desired": _m(r.desired),
        "desired_source": r.desired_source,
        "desired_damping": _m(r.desired_damping),
        "mode": r.segment.mode,
        "table1_experiment": r.table1.number if r.table1 else None,
        "table1_hardware": _m(r.table1.hardware) if r.table1 else None,
    }
    if sym is not None:
        out.update({
            "stderr_iid": _m(sym.stderr_iid),
            "stiffness_full": _m(full.stiffness),
            "stderr_full": _m(full.stderr),
            "offset_wrench": _v(sym.offset_wrench),
            "reference_pose": _v(sym.reference_pose),
            "damping": _m(sym.damping),
            "damping_stderr": _m(sym.damping_stderr),
            "residual_rms": _v(sym.residual_rms),
            "effective_samples": float(sym.effective_samples),
            "correlation_lag": int(sym.correlation_lag),
            "excitation": {"rms": _v(sym.excitation.rms),
                           "singular_values": _v(sym.excitation.singular_values),
                           "independence": float(sym.excitation.independence)},
            "relative_error": _m(relative_error(sym.stiffness, r.desired)) if r.desired is not None else None,
        })
    if r.error:
        out["error"] = r.error
    return out


def result_json(results: Sequence[SegmentResult], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """{"segments": [identified ...], "skipped": [failed ...], **extra}."""
    doc: dict[str, Any] = {
        "segments": [segment_json(r) for r in results if r.identification is not None],
        "skipped": [{"t_start": float(r.segment.t_start), "t_end": float(r.segment.t_end),
                     "samples": int(r.samples), "desired": _m(r.desired), "reason": r.error}
                    for r in results if r.identification is None],
    }
    doc.update(extra or {})
    return doc


# ----------------------------------------------------------------------------------- formatting

def format_number(v: float) -> str:
    """4 significant digits (whole numbers from 10^4 on), '—' for non-finite."""
    if not np.isfinite(v):
        return "—"
    if abs(v) >= 1e4:
        return f"{v:.0f}"
    return f"{v:.4g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.3e}"


def _pm(v: float, e: float) -> str:
    return f"{format_number(v)} ± {e:.2g}" if np.isfinite(e) else f"{format_number(v)} ± —"


def _entry_name(i: int, j: int) -> str:
    return f"K{AXES[i]}{AXES[j]}"


def _matrix_cell(k: np.ndarray | None, row: int) -> str:
    return "—" if k is None else ", ".join(format_number(v) for v in k[row])


def entry_table(fit: StiffnessFit, desired: np.ndarray | None, hardware: np.ndarray | None) -> str:
    """Markdown table of the six entries: SI and paper units side by side, with relative errors."""
    k, se = fit.stiffness, fit.stderr
    kp, sep = to_paper_units(k), to_paper_units(se)
    dp = to_paper_units(desired) if desired is not None else None
    hp = to_paper_units(hardware) if hardware is not None else None
    rel = relative_error(k, desired) if desired is not None else None
    rel_hw = relative_error(hardware, desired) if desired is not None and hardware is not None else None
    head = ("| entry | desired | identified ± stderr | 2002 hardware | SI unit | desired | identified ± stderr "
            "| 2002 hardware | paper unit | rel. error | 2002 rel. error |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|\n")
    rows = []
    for i, j in ENTRIES:
        rows.append("| " + " | ".join([
            _entry_name(i, j),
            format_number(desired[i, j]) if desired is not None else "—",
            _pm(k[i, j], se[i, j]),
            format_number(hardware[i, j]) if hardware is not None else "—",
            SI_UNIT_NAMES[i][j],
            format_number(dp[i, j]) if dp is not None else "—",
            _pm(kp[i, j], sep[i, j]),
            format_number(hp[i, j]) if hp is not None else "—",
            PAPER_UNIT_NAMES[i][j],
            f"{100 * rel[i, j]:+.1f} %" if rel is not None else "—",
            f"{100 * rel_hw[i, j]:+.1f} %" if rel_hw is not None else "—",
        ]) + " |")
    return head + "\n".join(rows) + "\n"


def matrix_table(desired: np.ndarray | None, identified: np.ndarray, hardware: np.ndarray | None) -> str:
    """Table 1 layout in the paper's units: desired | identified | 2002 hardware, rows x, y, θ."""
    d = to_paper_units(desired) if desired is not None else None
    k = to_paper_units(identified)
    h = to_paper_units(hardware) if hardware is not None else None
    out = "| row | desired (paper units) | identified (paper units) | 2002 hardware (paper units) |\n|---|---|---|---|\n"
    for r in range(3):
        out += f"| {AXES[r]} | {_matrix_cell(d, r)} | {_matrix_cell(k, r)} | {_matrix_cell(h, r)} |\n"
    return out


def _si_matrix(name: str, k: np.ndarray, se: np.ndarray | None = None) -> str:
    rows = []
    for r in range(3):
        cells = [(_pm(k[r, c], se[r, c]) if se is not None else format_number(k[r, c])) for c in range(3)]
        rows.append(f"| {AXES[r]} | " + " | ".join(cells) + " |")
    return f"| {name} | x | y | θ |\n|---|---|---|---|\n" + "\n".join(rows) + "\n"


DAMPING_UNITS = (("N·s/m", "N·s/m", "N·s/rad"), ("N·s/m", "N·s/m", "N·s/rad"), ("N·s", "N·s", "N·m·s/rad"))


def damping_table(fit: StiffnessFit, desired_damping: np.ndarray | None) -> str:
    """Markdown table of the nine entries of D: desired, identified ± stderr, their difference, SI unit."""
    d, se = fit.damping, fit.damping_stderr
    want = None if desired_damping is None else np.asarray(desired_damping, float).reshape(3, 3)
    rows = ["| entry | desired | identified ± stderr | identified − desired | SI unit |", "|---|---|---|---|---|"]
    for i in range(3):
        for j in range(3):
            rows.append(f"| D{AXES[i]}{AXES[j]} | {format_number(want[i, j]) if want is not None else '—'} | "
                        f"{_pm(d[i, j], se[i, j]) if se is not None else format_number(d[i, j])} | "
                        f"{format_number(d[i, j] - want[i, j]) if want is not None else '—'} | {DAMPING_UNITS[i][j]} |")
    return "\n".join(rows) + "\n"


# ------------------------------------------------------------------------------------------ plots

def plot_force_displacement(path: str | Path, r: SegmentResult) -> Path:
    """Figs 13-15 style: per axis, the wrench share of that axis' displacement vs the displacement.

    The share is W_a - W_0a - sum_{c != a} K_ac dX_c - (D dX/dt)_a with the identified symmetric K, so
    the points scatter about a line of slope K_aa; the desired K_aa is drawn dashed through the origin.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fit = r.identification.symmetric
    dx = r.poses - fit.reference_pose
    w = r.wrenches - fit.offset_wrench
    if fit.damping is not None and r.velocities is not None:
        w = w - r.velocities @ fit.damping.T
    damped = fit.damping is not None and r.velocities is not None
    pick = np.linspace(0, len(dx) - 1, min(len(dx), _MAX_PLOT_POINTS)).astype(int)
    scale = (1e3, 1e3, 1e3)  # m -> mm, rad -> mrad
    xlabels = ("Δx [mm]", "Δy [mm]", "Δθ [mrad]")
    ylabels = [share_label(a, damped) for a in range(3)]
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.6))
    for a, ax in enumerate(axes):
        others = [c for c in range(3) if c != a]
        share = w[:, a] - dx[:, others] @ fit.stiffness[a, others]
        ax.plot(dx[pick, a] * scale[a], share[pick], ".", ms=2, alpha=0.4, label="measured")
        span = np.array([dx[:, a].min(), dx[:, a].max()])
        kp = to_paper_units(fit.stiffness)[a, a]
        ax.plot(span * scale[a], fit.stiffness[a, a] * span, "-",
                label=f"identified {format_number(fit.stiffness[a, a])} {SI_UNIT_NAMES[a][a]} ({format_number(kp)} {PAPER_UNIT_NAMES[a][a]})")
        if r.desired is not None:
            dp = to_paper_units(r.desired)[a, a]
            ax.plot(span * scale[a], r.desired[a, a] * span, "--", color="k",
                    label=f"desired {format_number(r.desired[a, a])} {SI_UNIT_NAMES[a][a]} ({format_number(dp)} {PAPER_UNIT_NAMES[a][a]})")
        ax.set_xlabel(xlabels[a])
        ax.set_ylabel(ylabels[a])
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"segment {r.index}: t = {r.segment.t_start:.2f} … {r.segment.t_end:.2f} s"
                 + (f" — Table 1 experiment {r.table1.number} (cf. Figs 13–15)" if r.table1 else ""))
    fig.text(0.5, 0.01, "y axis: the external wrench on that axis less its preload and less what the identified "
             "couplings" + (" and damping" if damped else "") + " attribute to the other axes' motion, so the "
             "points lie on a line of slope K_aa", ha="center", fontsize=8, color="0.3")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def share_label(a: int, damped: bool) -> str:
    """y label of the force plot of axis a: the wrench less the other axes' coupling terms, e.g. Fx − Kxy·Δy − Kxθ·Δθ."""
    wrench = ("ΔFx", "ΔFy", "ΔM")[a]
    terms = "".join(f" − K{AXES[a]}{AXES[c]}·Δ{AXES[c]}" for c in range(3) if c != a)
    damping = f" − (D·Ẋ){AXES[a]}" if damped else ""
    return f"{wrench}{terms}{damping} [{'N·m' if a == 2 else 'N'}]"


# ----------------------------------------------------------------------------------------- report

def segment_markdown(r: SegmentResult, plot_name: str | None, figures: Sequence[tuple[str, str]] = ()) -> str:
    """The report section of one segment."""
    title = f"## Segment {r.index}: t = {r.segment.t_start:.3f} … {r.segment.t_end:.3f} s, {r.samples} samples"
    if r.table1:
        title += f" — Table 1 experiment {r.table1.number}"
    lines = [title, ""]
    source = {"controller_status": "commanded (controller_status.target_stiffness)",
              "parameter_events": "commanded (/parameter_events, cartesian_stiffness)",
              "passive": "passive K = B diag(K_act) Bᵀ at the mean pose (motors still)"}.get(r.desired_source or "",
                                                                                           "not recorded")
    lines += [f"Desired K: {source}." + (f" Controller mode: {r.segment.mode}." if r.segment.mode else ""), ""]
    if r.identification is None:
        lines += [f"**Not identified:** {r.error}", ""]
        return "\n".join(lines)
    fit, full = r.identification.symmetric, r.identification.full
    hw = r.table1.hardware if r.table1 else None
    lines += ["Symmetric fit (six parameters, as the paper), SI beside the paper's units:", "",
              entry_table(fit, r.desired, hw), "Table 1 layout (N/cm, N/rad, N·cm/rad):", "",
              matrix_table(r.desired, fit.stiffness, hw),
              "Full nine-parameter fit (SI: N/m, N/rad; N, N·m/rad), ± standard error:", "",
              _si_matrix("K full", full.stiffness, full.stderr)]
    asym = full.stiffness - full.stiffness.T
    lines += [f"Asymmetry of the full fit: Kθx − Kxθ = {format_number(asym[2, 0])} N, Kθy − Kyθ = {format_number(asym[2, 1])} N, "
              f"Kyx − Kxy = {format_number(asym[1, 0])} N/m.", ""]
    ex = fit.excitation
    lines += [
        f"- preload (external wrench at the mean pose): {', '.join(format_number(v) for v in fit.offset_wrench)} [N, N, N·m]",
        f"- residual RMS: {', '.join(format_number(v) for v in fit.residual_rms)} [N, N, N·m]",
        f"- motion RMS: x {format_number(ex.rms[0])} m, y {format_number(ex.rms[1])} m, θ {format_number(ex.rms[2])} rad; "
        f"independence {ex.independence:.3f} (1 = independent axes)",
        f"- standard errors: Newey-West over {fit.correlation_lag} lags (residuals are autocorrelated); "
        f"effective samples {fit.effective_samples:.0f} of {fit.samples}",
    ]
    lines.append("")
    if fit.damping is not None:
        lines += ["Damping D (the velocity term of the fit; SI: N·s/m, N·s/rad; N·s, N·m·s/rad), ± standard error. "
                  "Identified = the arm's own damping (servo lag, bearings) plus the D commanded beside K:", "",
                  damping_table(fit, desired_damping=r.desired_damping)]
    if plot_name:
        lines += [f"![force versus displacement, segment {r.index}]({plot_name})", ""]
    for caption, name in figures:
        lines += [caption, "", f"![{caption.split(':')[0].lower()}, segment {r.index}]({name})", ""]
    return "\n".join(lines)


def markdown_to_html(text: str, title: str) -> str:
    """The small Markdown subset of these reports (headings, tables, lists, images) as HTML."""
    out, table, items = [], [], []

    def cells(line: str) -> list[str]:
        return [html.escape(c.strip()) for c in line.strip().strip("|").split("|")]

    def flush() -> None:
        if table:
            head, *body = [cells(x) for x in table if not re.fullmatch(r"\|[-| ]+\|", x.strip())]
            out.append("<table><tr>" + "".join(f"<th>{c}</th>" for c in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in body)
                       + "</table>")
            table.clear()
        if items:
            out.append("<ul>" + "".join(f"<li>{html.escape(i)}</li>" for i in items) + "</ul>")
            items.clear()

    for line in text.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        if line.startswith("- "):
            items.append(line[2:])
            continue
        flush()
        if m := re.fullmatch(r"(#+) (.*)", line):
            n = len(m.group(1))
            out.append(f"<h{n}>{html.escape(m.group(2))}</h{n}>")
        elif m := re.fullmatch(r"!\[(.*)\]\((.*)\)", line):
            out.append(f'<p><img src="{html.escape(m.group(2))}" alt="{html.escape(m.group(1))}" style="max-width:100%"></p>')
        elif line.strip():
            out.append(f"<p>{html.escape(line).replace('**', '')}</p>")
    flush()
    style = "body{font-family:sans-serif;max-width:1200px;margin:auto}table{border-collapse:collapse;margin:1em 0}" \
            "td,th{border:1px solid #bbb;padding:3px 6px;text-align:right}"
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(out) + "\n</body></html>\n")


ELLIPSE_CAPTION = ("Stiffness ellipses: the translational force ellipse {K_tt u : |u| = 1} (θ held) of the desired, "
                   "identified and (Table 1) 2002-hardware K, semi-axes = |eigenvalues| of the 2×2 block; bars: "
                   "the rotational and coupling entries.")
SNAPSHOT_CAPTION = ("Snapshots: the arm at four poses spread over the segment's motion, drawn from its limb states with the "
                    "geometry of the arm_markers topic; below, the end-effector path and the limb forces with those "
                    "instants marked.")


def _segment_figures(out: Path, r: SegmentResult, config: Any) -> list[tuple[str, Path]]:
    """Stiffness-ellipse and snapshot figures of one identified segment (arm_figures)."""
    from .arm_figures import plot_arm_snapshots, plot_stiffness_ellipses

    ellipses = plot_stiffness_ellipses(out / f"segment_{r.index}_stiffness_ellipses.png", r)
    snapshots = plot_arm_snapshots(out / f"segment_{r.index}_snapshots.png", r, config, r.times)
    return [(ELLIPSE_CAPTION, ellipses), (SNAPSHOT_CAPTION, snapshots)]


def _default_config() -> Any:
    from compliant_arm_control.arm_config import ArmConfig, default_arm_config_path, load_arm_config

    try:
        return load_arm_config(default_arm_config_path())
    except (FileNotFoundError, ValueError):
        return ArmConfig.default()


def write_report(out_dir: str | Path, results: Sequence[SegmentResult], *, title: str = "Stiffness identification",
                 preamble: Sequence[str] = (), extra_sections: Sequence[str] = (), json_doc: dict[str, Any] | None = None,
                 html_report: bool = True, config: Any = None) -> list[Path]:
    """report.md (+ report.html), identification.json and per identified segment a force plot, a stiffness-
    ellipse figure and a snapshot figure of the arm (`config`: the arm; default config/arm.yaml)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    parts = [f"# {title}", "", *preamble, ""]
    if results:
        parts += ["Entries of K: rows and columns x, y, θ. SI: N/m, N/rad (force per angle) and N (moment per "
                  "length), N·m/rad. Paper (Sugar & Kumar 2002, Table 1): N/cm, N/rad, N·cm/rad. "
                  "Relative error = (K − K_des)ij / sqrt(K_des,ii K_des,jj).", ""]
    for r in results:
        plot_name, figures = None, []
        if r.identification is not None and r.samples:
            plot_name = f"segment_{r.index}_force_displacement.png"
            written.append(plot_force_displacement(out / plot_name, r))
            config = _default_config() if config is None else config
            figures = _segment_figures(out, r, config)
            written += [p for _, p in figures]
        parts.append(segment_markdown(r, plot_name, [(c, p.name) for c, p in figures]))
    parts += list(extra_sections)
    text = "\n".join(parts) + "\n"
    md = out / "report.md"
    md.write_text(text, encoding="utf-8")
    written.append(md)
    if html_report:
        page = out / "report.html"
        page.write_text(markdown_to_html(text, title), encoding="utf-8")
        written.append(page)
    doc = json_doc if json_doc is not None else result_json(results)
    js = out / "identification.json"
    js.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    written.append(js)
    return written


# ------------------------------------------------------------------------------ frequency response

def _response_json(fr: Any) -> dict[str, Any] | None:
    if fr is None:
        return None
    return {"frequency": _v(fr.frequency), "magnitude": _v(fr.magnitude), "phase_deg": _v(fr.phase_deg),
            "coherence": _v(fr.coherence)}


def sweep_json(sweep: Any, model: Any, k_des: float | None, k_des_source: str | None) -> dict[str, Any]:
    """The frequency-response record: measured responses, bandwidths and the model's numbers (SI, Hz)."""
    from .frequency_response import servo_damping_ratio, servo_minus_3db_hz, servo_natural_frequency_hz

    return {
        "limb": sweep.limb + 1,
        "servo": _response_json(sweep.servo),
        "stiffness": _response_json(sweep.stiffness),
        "phase_crossover_hz": sweep.phase_crossover_hz,
        "minus_3db_hz": sweep.minus_3db_hz,
        "hold_delay": sweep.hold_delay,
        "model": {"natural_frequency_hz": servo_natural_frequency_hz(model),
                  "minus_3db_hz": servo_minus_3db_hz(model), "damping_ratio": servo_damping_ratio(model),
                  "k_des": k_des, "k_des_source": k_des_source},
    }


def write_sweep_plots(out_dir: str | Path, sweep: Any, model: Any, k_des: float | None) -> tuple[list[Path], str]:
    """Bode plots (measured vs eq 30–31 / servo model) and the Markdown section describing them."""
    from .frequency_response import (
        plot_bode,
        plot_model_family,
        servo_minus_3db_hz,
        servo_natural_frequency_hz,
        servo_response,
        spring_force_response,
        total_force_response,
    )

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    lines = [f"## Frequency response of limb {sweep.limb + 1}", ""]
    if sweep.servo is not None:
        f = sweep.servo.frequency
        marks = {f"model −90° at {servo_natural_frequency_hz(model):.2f} Hz": servo_natural_frequency_hz(model)}
        if sweep.phase_crossover_hz is not None:
            marks[f"measured −90° at {sweep.phase_crossover_hz:.2f} Hz"] = sweep.phase_crossover_hz
        paths.append(plot_bode(out / "frequency_response_servo.png", sweep.servo,
                               {"model K2/(m2 s²+b2 s+K2)": servo_response(model, f)},
                               f"limb {sweep.limb + 1}: servo q/q_des", "|q / q_des|", frequency_marks=marks,
                               phase_mark=-90.0))
        measured = "—" if sweep.phase_crossover_hz is None else f"{sweep.phase_crossover_hz:.2f} Hz"
        measured3 = "—" if sweep.minus_3db_hz is None else f"{sweep.minus_3db_hz:.2f} Hz"
        lines += ["| servo bandwidth | measured | model |", "|---|---|---|",
                  f"| −90° phase (the paper's 24 Hz) | {measured} | {servo_natural_frequency_hz(model):.2f} Hz |",
                  f"| −3 dB | {measured3} | {servo_minus_3db_hz(model):.2f} Hz |", "",
                  f"q = l + F/K_act against q_des = r_des + d; the setpoint staircase's half-period delay "
                  f"({1e3 * sweep.hold_delay:.2f} ms) is removed.", "",
                  "![servo frequency response](frequency_response_servo.png)", ""]
    if sweep.stiffness is not None:
        f = sweep.stiffness.frequency
        curves = {}
        if k_des is not None:
            curves = {f"eq 30 f_spring/l, K_des {k_des:.0f} N/m": spring_force_response(model, k_des, f),
                      f"eq 31 f_tot/l, K_des {k_des:.0f} N/m": total_force_response(model, k_des, f)}
        paths.append(plot_bode(out / "frequency_response_stiffness.png", sweep.stiffness, curves,
                               f"limb {sweep.limb + 1}: force / length", "|F / l| [N/m]"))
        lines += ["Measured F/l (spring force over limb length) beside eq 30–31 (Figs 11-12).", "",
                  "![stiffness frequency response](frequency_response_stiffness.png)", ""]
    ks = [175.0, 875.6, 1751.0, 2627.0] if k_des is None else sorted({175.0, 1751.0, float(k_des)})
    paths.append(plot_model_family(out / "model_fig11_12.png", model, ks))
    lines += ["Model families of eq 30 and eq 31 (Figs 11-12):", "", "![eq 30 and 31 models](model_fig11_12.png)", ""]
    return paths, "\n".join(lines)
