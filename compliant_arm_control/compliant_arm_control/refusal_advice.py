"""What the K and D checks share: reading a 3x3 matrix, finding its asymmetry, "scale K by at most X"."""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def first_of_equals(values: Sequence[float], extreme: float) -> int:
    """Index of the first value equal to `extreme` but for rounding (1e-9): the limb a reason names does
    not depend on the last bit of arithmetic (a multiple of the motors-still K needs all three equally)."""
    tolerance = 1e-9 * abs(extreme)
    return next(i for i, v in enumerate(values) if abs(v - extreme) <= tolerance or v == extreme)


def passing_scale(scale: float) -> float:
    """The largest multiple of a refused matrix that passes, as told to a user: rounded down to 3
    significant digits, so that the bound stays true (0 for none, inf for any)."""
    if scale == math.inf or not scale > 0.0:
        return scale if scale == math.inf else 0.0
    unit = 10.0 ** (2 - math.floor(math.log10(scale)))
    return math.floor(scale * unit) / unit


def scale_advice(symbol: str, scale: float, *, capital: bool = False) -> str:
    """'scale K by at most 0.912': the refusal's offer, shared by the stiffness and the damping checks."""
    return f"{'Scale' if capital else 'scale'} {symbol} by at most {passing_scale(scale):.3g}"


def matrix_values(value: Any, symbol: str) -> tuple[np.ndarray | None, str]:
    """`value` (9 numbers row-major or 3x3) as a 3x3 float array, or None and why not, naming `symbol`."""
    try:
        values = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        values = None
    if values is None or values.size != 9 or values.shape not in ((9,), (3, 3)):
        shape = "not numeric" if values is None else f"shape {values.shape}"
        return None, f"{symbol} must be 9 numbers (row-major 3x3, SI) or a 3x3 matrix; got {shape}"
    return values.reshape(3, 3), ""


def first_asymmetry(rows: Sequence[Sequence[float]], tolerance: float) -> tuple[int, int, float] | None:
    """(i, j, scale) of the first i < j with |a_ij - a_ji| > tolerance * scale, scale = max(sqrt|a_ii a_jj|,
    |a_ij|, |a_ji|, 1e-12) (relative to the diagonal, so a tolerance means the same at any size), or None."""
    for i in range(3):
        for j in range(i + 1, 3):
            aij, aji = rows[i][j], rows[j][i]
            scale = max(math.sqrt(abs(rows[i][i] * rows[j][j])), abs(aij), abs(aji), 1e-12)
            if abs(aij - aji) > tolerance * scale:
                return i, j, scale
    return None
