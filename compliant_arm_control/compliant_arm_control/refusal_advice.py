"""The wording of a refusal's advice, shared by the K and D checks: "scale K by at most X"."""
from __future__ import annotations

import math
from collections.abc import Sequence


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
