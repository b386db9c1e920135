"""What identify prints: the progress bar, the per-segment text summary, the sweep line, strict JSON."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from .identification import AXES, relative_error
from .paper_table1 import to_paper_units
from .report import SegmentResult, format_number


class Progress:
    """A one-line progress bar on stderr (only when enabled)."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._last = -1

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        pct = int(100 * done / total)
        if pct == self._last and done < total:
            return
        self._last = pct
        bar = "#" * (pct // 4)
        sys.stderr.write(f"\ridentify: {stage:<12} [{bar:<25}] {pct:3d}%")
        if done >= total:
            sys.stderr.write("\n")
            self._last = -1
        sys.stderr.flush()

    def note(self, text: str) -> None:
        if self.enabled:
            sys.stderr.write(f"identify: {text}\n")
            sys.stderr.flush()



def _rows(k: np.ndarray, se: np.ndarray | None = None) -> list[str]:
    if se is None:
        return ["  ".join(f"{format_number(v):>10}" for v in row) for row in k]
    return ["  ".join(f"{format_number(v):>10} ± {e:<7.2g}" for v, e in zip(row, erow, strict=True)) for row, erow in zip(k, se, strict=True)]


def text_summary(results: Sequence[SegmentResult]) -> str:
    lines = []
    for r in results:
        head = f"segment {r.index}: t = {r.segment.t_start:.3f} … {r.segment.t_end:.3f} s, {r.samples} samples"
        lines.append(head + (f", Table 1 experiment {r.table1.number}" if r.table1 else ""))
        if r.identification is None:
            lines.append(f"  not identified: {r.error}")
            continue
        fit = r.identification.symmetric
        lines.append("  identified K ± stderr [N/m, N/rad; N, N·m/rad]:")
        lines += ["    " + row for row in _rows(fit.stiffness, fit.stderr)]
        lines.append("  identified K [paper units N/cm, N/rad, N·cm/rad]:")
        lines += ["    " + row for row in _rows(to_paper_units(fit.stiffness))]
        if r.desired is not None:
            lines.append("  desired K [paper units]:")
            lines += ["    " + row for row in _rows(to_paper_units(r.desired))]
            rel = np.abs(relative_error(fit.stiffness, r.desired))
            i, j = np.unravel_index(np.argmax(rel), rel.shape)
            lines.append(f"  largest relative error: {100 * rel[i, j]:.2f} % (K{AXES[i]}{AXES[j]})")
        else:
            lines.append("  desired K: not recorded")
        if fit.damping is not None:  # the velocity term, beside the commanded D when recorded
            lines.append("  identified D ± stderr [N·s/m, N·s/rad; N·s, N·m·s/rad]:")
            lines += ["    " + row for row in _rows(fit.damping, fit.damping_stderr)]
            if r.desired_damping is not None:
                lines.append("  desired D [N·s/m, N·s/rad; N·s, N·m·s/rad]:")
                lines += ["    " + row for row in _rows(np.asarray(r.desired_damping, float).reshape(3, 3))]
            else:
                lines.append("  desired D: not recorded")
    return "\n".join(lines)


def sweep_line(fr: dict[str, Any]) -> str:
    """One line: the servo's -90° and -3 dB frequencies beside the model's."""
    servo = fr.get("servo") or {}
    top = max(servo.get("frequency") or [0.0])

    def hz(v: float | None) -> str:
        return f"not reached up to {top:.1f} Hz (the top of the sweep)" if v is None else f"{v:.2f} Hz"

    return (f"limb {fr['limb']} sweep: servo -90° at {hz(fr['phase_crossover_hz'])} (model "
            f"{fr['model']['natural_frequency_hz']:.2f} Hz), -3 dB at {hz(fr['minus_3db_hz'])} (model "
            f"{fr['model']['minus_3db_hz']:.2f} Hz)")


def strict_json(value: Any) -> Any:
    """`value` with every non-finite float replaced by None: strict JSON parsers refuse NaN and Infinity."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, np.generic):
        return strict_json(value.item())
    return value


def print_warnings(lines: Sequence[str]) -> None:
    for line in lines:
        print(f"identify: warning: {line}", file=sys.stderr)
