"""Safety pieces of the stiffness controller, each a small function on plain floats (1 kHz loop).

Input checks (names, lengths, finiteness, plausibility of l and F together, stamp order), stale-input detection, stroke and
speed clamps, the measured actuator position for bumpless start (eq 23 inverted), the bumpless blend,
and the guards on stiffness updates near a singularity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

LIMB_NAMES = ("limb_1", "limb_2", "limb_3")

# Reasons an input is dropped (keys of the drop counters reported in status and /diagnostics);
# "malformed": bytes that do not decode as a JointState.
DROP_REASONS = ("malformed", "names", "size", "not_finite", "implausible", "out_of_order", "no_assembly", "singular")


class InvalidLimbState(ValueError):
    """A limb_states message the controller cannot use; `kind` is one of DROP_REASONS."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def ordered_limb_state(
    names: Sequence[str],
    position: Sequence[float],
    effort: Sequence[float],
    max_force: float = math.inf,
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(l, F) in limb order 1..3 from a JointState's fields; raise InvalidLimbState saying what is wrong."""
    if len(names) != 3:
        raise InvalidLimbState("names", f"need the 3 names {', '.join(LIMB_NAMES)}, got {list(names)}")
    if len(position) != 3 or len(effort) != 3:
        raise InvalidLimbState(
            "size", f"need 3 positions and 3 efforts, got {len(position)} and {len(effort)}"
        )
    if tuple(names) == LIMB_NAMES:
        l1, l2, l3 = position
        f1, f2, f3 = effort
    else:
        try:
            order = [list(names).index(n) for n in LIMB_NAMES]
        except ValueError:
            raise InvalidLimbState(
                "names", f"names must be {', '.join(LIMB_NAMES)} in any order, got {list(names)}"
            ) from None
        l1, l2, l3 = (position[i] for i in order)
        f1, f2, f3 = (effort[i] for i in order)
    lengths = (float(l1), float(l2), float(l3))
    forces = (float(f1), float(f2), float(f3))
    # NaN fails every comparison, so `not (a < inf)` catches NaN and +-inf in one test.
    for v in lengths + forces:
        if not (-math.inf < v < math.inf):
            raise InvalidLimbState("not_finite", f"limb lengths and forces must be finite, got {lengths}, {forces}")
    if not (lengths[0] > 0.0 and lengths[1] > 0.0 and lengths[2] > 0.0):
        raise InvalidLimbState("implausible", f"limb lengths must be positive, got {lengths} m")
    if max(abs(forces[0]), abs(forces[1]), abs(forces[2])) > max_force:
        raise InvalidLimbState("implausible", f"limb forces {forces} N exceed max_limb_force {max_force} N")
    return lengths, forces


def is_out_of_order(stamp_ns: int, last_stamp_ns: int | None) -> bool:
    """True when a sample's stamp is older than the last accepted one (a late or replayed sample)."""
    return last_stamp_ns is not None and stamp_ns < last_stamp_ns


def is_stale(last_input_time: float | None, now: float, timeout: float) -> bool:
    """True when no valid input arrived within `timeout` seconds (or none ever)."""
    return last_input_time is None or now - last_input_time > timeout


def measured_actuator_positions(
    lengths: Sequence[float], forces: Sequence[float], spring_stiffness: Sequence[float], free_length: Sequence[float]
) -> tuple[float, float, float]:
    """Actuator positions r = l - d + F / K_act implied by a measured state."""
    # Sugar & Kumar 2002, eq 23 solved for r
    return tuple(
        lengths[i] - free_length[i] + forces[i] / spring_stiffness[i] for i in range(3)
    )  # type: ignore[return-value]


def plausible_actuator_range(stroke_min: float, stroke_max: float, margin: float = 0.1) -> tuple[float, float]:
    """Actuator positions a sane limb state can imply: the stroke widened by `margin` of its width.

    The end stops keep r inside the stroke; the margin covers encoder steps, noise and calibration.
    """
    widen = margin * (stroke_max - stroke_min)
    return stroke_min - widen, stroke_max + widen


def check_implied_actuators(
    lengths: Sequence[float],
    forces: Sequence[float],
    spring_stiffness: Sequence[float],
    free_length: Sequence[float],
    r_range: tuple[float, float],
) -> None:
    """Raise InvalidLimbState('implausible') when l and F imply an actuator outside `r_range`.

    A length and a force that no actuator position within reach explains mean a faulty sensor (or an
    absurd message, e.g. 1e30 m limbs, which forward kinematics would still "solve").
    """
    low, high = r_range
    for i, r in enumerate(measured_actuator_positions(lengths, forces, spring_stiffness, free_length)):
        if not low <= r <= high:
            raise InvalidLimbState(
                "implausible",
                f"limb {i + 1}: length {lengths[i]:.6g} m and force {forces[i]:.6g} N imply actuator position "
                f"{r:.6g} m, outside [{low:.4g}, {high:.4g}] m (stroke plus margin); check the sensors",
            )


class LimbStateCheck:
    """ordered_limb_state then check_implied_actuators for one arm, in one call: `check(names, position,
    effort) -> (l, F)`, raising InvalidLimbState exactly as the two do.

    The 1 kHz path (names in limb order, every check passing) is written out in one function; any other
    sample goes through the two general functions, so a refusal says what they say."""

    def __init__(
        self, spring_stiffness: Sequence[float], free_length: Sequence[float], r_range: tuple[float, float],
        max_force: float = math.inf,
    ) -> None:
        self._k_act = tuple(float(v) for v in spring_stiffness)
        self._d = tuple(float(v) for v in free_length)
        self._r_range = (float(r_range[0]), float(r_range[1]))
        self._max_force = max_force

    def __call__(
        self, names: Sequence[str], position: Sequence[float], effort: Sequence[float]
    ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        if len(position) == 3 and len(effort) == 3 and len(names) == 3 and tuple(names) == LIMB_NAMES:
            l1, l2, l3 = float(position[0]), float(position[1]), float(position[2])
            f1, f2, f3 = float(effort[0]), float(effort[1]), float(effort[2])
            (k1, k2, k3), (d1, d2, d3), (low, high), inf = self._k_act, self._d, self._r_range, math.inf
            # the checks of ordered_limb_state, then eq 23 solved for r as measured_actuator_positions does
            if (
                0.0 < l1 < inf and 0.0 < l2 < inf and 0.0 < l3 < inf
                and -inf < f1 < inf and -inf < f2 < inf and -inf < f3 < inf
                and max(abs(f1), abs(f2), abs(f3)) <= self._max_force
                and low <= l1 - d1 + f1 / k1 <= high and low <= l2 - d2 + f2 / k2 <= high
                and low <= l3 - d3 + f3 / k3 <= high
            ):
                return (l1, l2, l3), (f1, f2, f3)
        lengths, forces = ordered_limb_state(names, position, effort, self._max_force)
        check_implied_actuators(lengths, forces, self._k_act, self._d, self._r_range)
        return lengths, forces


def clamp_to_stroke(
    setpoints: Sequence[float], stroke_min: float, stroke_max: float
) -> tuple[list[float], list[bool]]:
    """Setpoints limited to the actuator stroke, and which ones were limited."""
    out, hit = [], []
    for r in setpoints:
        if r > stroke_max:
            out.append(stroke_max)
            hit.append(True)
        elif r < stroke_min:
            out.append(stroke_min)
            hit.append(True)
        else:
            out.append(r)
            hit.append(False)
    return out, hit


def limit_speed(
    setpoints: Sequence[float], previous: Sequence[float], max_step: float
) -> tuple[list[float], list[bool]]:
    """Setpoints moved at most `max_step` (= max_speed * dt) from the previous ones, and which were limited."""
    out, hit = [], []
    for r, p in zip(setpoints, previous, strict=True):
        if r - p > max_step:
            out.append(p + max_step)
            hit.append(True)
        elif p - r > max_step:
            out.append(p - max_step)
            hit.append(True)
        else:
            out.append(r)
            hit.append(False)
    return out, hit


def clamp_and_limit(
    setpoints: Sequence[float], previous: Sequence[float], stroke_min: float, stroke_max: float, max_step: float
) -> tuple[list[float], list[bool], list[bool]]:
    """clamp_to_stroke then limit_speed in one call: (r, stroke hit, speed hit), the same lists they give.

    The 1 kHz case (three setpoints within the stroke, each within max_step of the previous) is one test;
    any other goes through the two general functions."""
    if len(setpoints) == 3 and len(previous) == 3:
        r0, r1, r2 = setpoints
        p0, p1, p2 = previous
        # a NaN fails every comparison: it takes the general path, which passes it through unflagged
        if (
            stroke_min <= r0 <= stroke_max and stroke_min <= r1 <= stroke_max and stroke_min <= r2 <= stroke_max
            and r0 - p0 <= max_step and p0 - r0 <= max_step and r1 - p1 <= max_step and p1 - r1 <= max_step
            and r2 - p2 <= max_step and p2 - r2 <= max_step
        ):
            return [r0, r1, r2], [False, False, False], [False, False, False]
    r, stroke_hit = clamp_to_stroke(setpoints, stroke_min, stroke_max)
    r, speed_hit = limit_speed(r, previous, max_step)
    return r, stroke_hit, speed_hit


def blend_setpoints(start: Sequence[float], law: Sequence[float], fraction: float) -> list[float]:
    """Bumpless transfer: (1 - s) start + s law with s = fraction clipped to [0, 1]."""
    s = 0.0 if fraction < 0.0 else 1.0 if fraction > 1.0 else fraction
    return [a + s * (b - a) for a, b in zip(start, law, strict=True)]


def raises_stiffness(new: np.ndarray, current: np.ndarray, tolerance: float = 1e-9) -> bool:
    """True when `new` is stiffer than `current` in some direction (new - current not negative semidefinite)."""
    diff = 0.5 * ((new - current) + (new - current).T)
    scale = max(float(np.max(np.abs(current))), float(np.max(np.abs(new))), 1e-12)
    return bool(np.max(np.linalg.eigvalsh(diff)) > tolerance * scale)


def is_near_singular(condition: float, max_condition: float) -> bool:
    """True when the condition number of B exceeds the limit (NaN counts as singular)."""
    return not condition <= max_condition
