"""Table 1 of the paper (desired and 2002-hardware Cartesian stiffness), in SI, and unit conversion.

The paper writes K with rows/columns (x, y, theta) in N/cm for the translational block, N/rad (= N)
for the couplings and N*cm/rad for the rotational entry (Sugar & Kumar 2002, Table 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Factor that turns an SI entry (N/m, N/rad or N, N*m/rad) into the paper's unit, entry by entry:
# N/m -> N/cm is x0.01; N/rad and N are length-free (x1); N*m/rad -> N*cm/rad is x100.
SI_TO_PAPER = np.array([[0.01, 0.01, 1.0], [0.01, 0.01, 1.0], [1.0, 1.0, 100.0]])
PAPER_UNIT_NAMES = (("N/cm", "N/cm", "N/rad"), ("N/cm", "N/cm", "N/rad"), ("N", "N", "N·cm/rad"))
SI_UNIT_NAMES = (("N/m", "N/m", "N/rad"), ("N/m", "N/m", "N/rad"), ("N", "N", "N·m/rad"))


def to_paper_units(stiffness_si: np.ndarray) -> np.ndarray:
    """SI Cartesian stiffness -> the paper's units (N/cm, N/rad, N*cm/rad), entry by entry."""
    return np.asarray(stiffness_si, dtype=float).reshape(3, 3) * SI_TO_PAPER


def from_paper_units(stiffness_paper: np.ndarray) -> np.ndarray:
    """The paper's units (N/cm, N/rad, N*cm/rad) -> SI (N/m, N/rad, N*m/rad)."""
    return np.asarray(stiffness_paper, dtype=float).reshape(3, 3) / SI_TO_PAPER


@dataclass(frozen=True)
class Table1Experiment:
    """One row of Table 1: desired K and the K the 2002 hardware achieved, both SI (3x3)."""

    number: int
    desired: np.ndarray
    hardware: np.ndarray


# Sugar & Kumar 2002, Table 1 (paper units: N/cm, N/rad, N*cm/rad)
_TABLE1_PAPER = (
    (
        [[1.75, 0.0, 0.0], [0.0, 3.50, 0.0], [0.0, 0.0, 2260.0]],
        [[1.72, 0.0, 0.67], [0.0, 3.45, -1.42], [0.67, -1.42, 2570.0]],
    ),
    (
        [[5.25, 1.75, 22.2], [1.75, 17.51, 111.0], [22.2, 111.0, 11300.0]],
        [[4.938, 1.65, 13.0], [1.65, 17.37, 110.0], [13.0, 110.0, 11400.0]],
    ),
    (
        [[5.25, -1.75, -22.2], [-1.75, 17.51, 111.0], [-22.2, 111.0, 11300.0]],
        [[4.938, -1.68, -22.5], [-1.68, 17.41, 111.0], [-22.5, 111.0, 11300.0]],
    ),
)

TABLE1: tuple[Table1Experiment, ...] = tuple(
    Table1Experiment(i + 1, from_paper_units(np.array(d)), from_paper_units(np.array(h)))
    for i, (d, h) in enumerate(_TABLE1_PAPER)
)

# Sugar & Kumar 2002, Sec. 3.3, motors-off table, as printed. Its K_x_theta/K_y_theta pair is
# inconsistent (negative eigenvalue); kept verbatim for reference, not for checks.
PAPER_NOMINAL_STIFFNESS = from_paper_units(
    np.array([[8.756, -8.756, -222.4], [-8.756, 43.78, 1112.0], [-222.4, 1112.0, 28240.0]])
)


def _scaled_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Largest |a_ij - b_ij| / sqrt(|b_ii b_jj|): unit-free, so zeros in b are handled too."""
    diag = np.sqrt(np.abs(np.diag(b)))
    scale = np.outer(diag, diag)
    return float(np.max(np.abs(a - b) / scale))


def match_table1_experiment(desired_si: np.ndarray, rtol: float = 0.01) -> Table1Experiment | None:
    """The Table 1 experiment whose desired K equals `desired_si` (SI) within `rtol`, else None.

    Each entry is compared relative to sqrt(K_ii K_jj) of the table's matrix, so the test does not
    depend on units and a zero off-diagonal entry has a meaningful tolerance.
    """
    k = np.asarray(desired_si, dtype=float)
    if k.size != 9:
        raise ValueError(f"desired stiffness must have 9 entries (3x3), got {k.size}")
    k = k.reshape(3, 3)
    if not np.all(np.isfinite(k)):
        return None
    best = min(TABLE1, key=lambda e: _scaled_difference(k, e.desired))
    return best if _scaled_difference(k, best.desired) <= rtol else None
