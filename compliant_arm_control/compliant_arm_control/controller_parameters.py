"""The one place where every parameter of the control nodes is declared: name, type, default, units, range.

Each node declares its parameters from these tables (`ros.parameters.declare_parameters`), so the descriptions that
`ros2 param describe` shows, the defaults and the bounds cannot drift apart. `check_value` applies the
same bounds in pure Python (type, length, finiteness, range, choices) for the nodes' set-parameter callbacks
and for tests; physics checks (symmetry, definiteness, achievability) live in controller_core.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

CONTROL_MODES = ("cartesian_stiffness", "force", "single_limb", "passive")

# Sentinel defaults that the node fills in from the arm configuration at start-up.
FROM_ARM = "from arm parameters"


@dataclass(frozen=True)
class ParameterSpec:
    """A node parameter: its type ('double', 'double_array', 'string', 'bool', 'integer') and bounds."""

    name: str
    type: str
    default: Any
    description: str
    units: str = ""
    min_value: float | None = None  # scalar range, or per-element range of an array
    max_value: float | None = None
    length: int | None = None  # required array length
    choices: tuple[str, ...] = ()
    read_only: bool = False
    constraints: str = ""  # extra rules stated to the user (checked elsewhere)

    def summary(self) -> str:
        """Description with units and range, as shown by `ros2 param describe`."""
        parts = [self.description]
        if self.units:
            parts.append(f"Units: {self.units}.")
        if self.min_value is not None or self.max_value is not None:
            parts.append(f"Range: [{self.min_value}, {self.max_value}].")
        if self.choices:
            parts.append(f"One of: {', '.join(self.choices)}.")
        if self.default == FROM_ARM:
            parts.append("Default: derived from the arm.* parameters.")
        return " ".join(parts)


STIFFNESS_CONTROLLER_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "mode", "string", "cartesian_stiffness",
        "Control law: cartesian_stiffness (eq 47 with k = B^-1 K B^-T), force (same law plus the preload "
        "wrench about home_pose), single_limb (eq 25 per limb with joint_stiffness), passive (actuators "
        "held at r = 0, the springs alone).",
        choices=CONTROL_MODES,
    ),
    ParameterSpec(
        "cartesian_stiffness", "double_array", FROM_ARM,
        "Desired Cartesian stiffness K, 9 values row-major in (x, y, theta): dW = K dX. Must be symmetric, "
        "positive definite and achievable at the current pose. Default: the arm's passive stiffness at home.",
        units="N/m (x,y rows/cols), N/rad (x-theta, y-theta), N m/rad (theta-theta)",
        # far beyond any arm's springs; keeps every product of the achievability check finite
        length=9, min_value=-1.0e9, max_value=1.0e9, constraints="symmetric, positive definite, achievable",
    ),
    ParameterSpec(
        "stiffness_ramp_time", "double", 0.5,
        "Time over which an accepted stiffness, a mode change or a restart is blended into the arm.",
        units="s", min_value=0.0, max_value=30.0,
    ),
    ParameterSpec(
        "preload_wrench", "double_array", [0.0, 0.0, 0.0],
        "Force mode: wrench (fx, fy, mz) the limbs exert on the end effector at home_pose; joint preload "
        "f_des = B^-1 w (eq 47).",
        units="N, N, N m", length=3, min_value=-1000.0, max_value=1000.0,
    ),
    ParameterSpec(
        "home_pose", "double_array", FROM_ARM,
        "Pose (x, y, theta) about which the stiffness acts (l_o of eq 47 is its inverse kinematics). "
        "It must be an assembly on the branch the controller solves, with every actuator inside its stroke "
        "there (r = l_o - d) and B not singular (|det B| above the limit at which limb states are dropped). "
        "Default: arm.home_pose.",
        units="m, m, rad", length=3, constraints="reachable, within the stroke, not singular",
    ),
    ParameterSpec(
        "joint_stiffness", "double_array", FROM_ARM,
        "single_limb mode: desired stiffness of each limb (K_des of eq 25), each in (0, K_act]. "
        "Default: arm.spring_stiffness (motors still).",
        units="N/m", length=3, min_value=0.0, max_value=1.0e6,
    ),
    ParameterSpec(
        "stiffness_envelope", "double_array", [0.01, 0.01, 0.05],
        "Displacement box (+-x, +-y, +-theta) about home_pose over which a requested stiffness must be "
        "holdable within the actuator stroke; a K that needs more stroke is refused.",
        units="m, m, rad", length=3, min_value=0.0, max_value=1.0,
    ),
    ParameterSpec(
        "input_timeout", "double", 0.1,
        "limb_states older than this are stale: the actuators are held and /diagnostics reports ERROR.",
        units="s", min_value=0.005, max_value=10.0,
    ),
    ParameterSpec(
        "max_condition_number", "double", 100.0,
        "Above this condition number of B the controller refuses stiffness updates that stiffen the arm.",
        units="1", min_value=1.0, max_value=1.0e9,
    ),
    ParameterSpec(
        "symmetry_tolerance", "double", 1.0e-6,
        "Largest accepted |K[i][j] - K[j][i]| relative to the largest entry of K.",
        units="1", min_value=0.0, max_value=0.1,
    ),
    ParameterSpec(
        "max_limb_force", "double", 2000.0,
        "limb_states with |F_i| above this are implausible and dropped.",
        units="N", min_value=1.0, max_value=1.0e6, read_only=True,
    ),
    ParameterSpec(
        "status_rate", "double", 50.0,
        "Rate of controller_status and of the stale-input check.",
        units="Hz", min_value=1.0, max_value=1000.0, read_only=True,
    ),
    # ---- streamed targets (target_pose, target_wrench) ----
    ParameterSpec(
        "max_target_speed", "double_array", [0.05, 0.5],
        "Fastest the equilibrium pose moves toward a target_pose: (translation, rotation). A jump in the "
        "stream becomes a ramp at this speed.",
        units="m/s, rad/s", length=2, min_value=1.0e-4, max_value=10.0,
    ),
    ParameterSpec(
        "max_wrench_rate", "double_array", [50.0, 5.0],
        "Fastest the force-mode wrench changes toward a target_wrench: (force, moment).",
        units="N/s, N m/s", length=2, min_value=1.0e-3, max_value=1.0e5,
    ),
    # ---- Cartesian damping beside K (issue 18; damping_channel.py, docs/damping.md) ----
    ParameterSpec(
        "cartesian_damping", "double_array", [0.0] * 9,
        "Cartesian damping D beside K, 9 values row-major in (x, y, theta): the limbs add the wrench -D X' "
        "(eq 47 with f_des gaining -B^-1 D X'). Must be symmetric, positive semi-definite and within the "
        "limbs' passivity limit (24 Hz servo, velocity filter, stroke, speed). Default: zero (K only). "
        "Not together with damping_ratio.",
        units="N s/m (x,y rows/cols), N s/rad (x-theta, y-theta), N m s/rad (theta-theta)",
        length=9, min_value=-1.0e6, max_value=1.0e6,
        constraints="symmetric, positive semi-definite, achievable; zeros while damping_ratio is used",
    ),
    ParameterSpec(
        "damping_ratio", "double_array", [-1.0, -1.0, -1.0],
        "Damping ratio per axis (x, y, theta) against the arm's effective mass at home_pose: "
        "D = 2 Z (M # K) Z, Z = diag(sqrt(ratio)), recomputed when K or home_pose changes; added to the "
        "damping the limbs already have. All three < 0: not used. Not together with a nonzero "
        "cartesian_damping.",
        units="1", length=3, max_value=10.0,
        constraints="three values >= 0, or all < 0 (not used)",
    ),
)

WRENCH_ESTIMATOR_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "frame_id", "string", "arm_base", "Frame of ee_pose and ee_wrench.", read_only=True,
    ),
    ParameterSpec(
        "diagnostics_period", "double", 1.0, "Period of the /diagnostics report.",
        units="s", min_value=0.05, max_value=60.0, read_only=True,
    ),
    ParameterSpec(
        "batch_period", "double", 0.01,
        "Take the queued limb_states every batch_period and publish their poses and wrenches together "
        "(each with its own stamp): one executor wake-up per batch instead of one per sample, outputs up "
        "to batch_period later. 0: a callback per sample, for consumers that need the lowest latency.",
        units="s", min_value=0.0, max_value=0.5, read_only=True,
    ),
)

STIFFNESS_ESTIMATOR_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "window_s", "double", 4.0, "Length of the sliding window of limb_states samples fitted.",
        units="s", min_value=0.05, max_value=120.0,
    ),
    ParameterSpec(
        "publish_rate", "double", 10.0, "Rate of stiffness_estimate.",
        units="Hz", min_value=0.1, max_value=100.0, read_only=True,
    ),
    ParameterSpec(
        "min_motion", "double_array", [1.0e-3, 1.0e-3, 1.0e-3],
        "Smallest RMS motion per direction (x, y, theta) that the fit needs; less is reported as "
        "too little motion instead of an estimate.",
        units="m, m, rad", length=3, min_value=0.0, max_value=1.0,
    ),
    ParameterSpec(
        "min_samples", "integer", 50, "Fewest samples in the window for an estimate.",
        min_value=12, max_value=1_000_000,
    ),
    ParameterSpec(
        "fit_damping", "bool", True,
        "Also fit a velocity (damping) term dW = K dX + D dXdot, so motion with damping forces "
        "does not bias K.",
    ),
    ParameterSpec(
        "max_samples", "integer", 20000, "Capacity of the sample buffer (oldest dropped first).",
        min_value=100, max_value=1_000_000, read_only=True,
    ),
    ParameterSpec(
        "input_queue", "integer", 1000,
        "limb_states held between two fits (taken in a batch, not one callback each); must exceed "
        "the input rate / publish_rate, with headroom for a late timer.",
        min_value=10, max_value=100_000, read_only=True,
    ),
)


def _finite_number(value: Any) -> bool:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond any float
        return False


def check_value(spec: ParameterSpec, value: Any) -> str | None:
    """Reason why `value` is not acceptable for `spec` (None when it is)."""
    if spec.type == "double_array" and type(value) is list and _plain_array_within(spec, value):
        return None  # the common case of a stream (a K per message), decided without the general loop
    if spec.type == "string":
        if not isinstance(value, str):
            return f"{spec.name} must be a string, got {value!r}."
        if spec.choices and value not in spec.choices:
            return f"{spec.name} must be one of {', '.join(spec.choices)}; got {value!r}."
        return None
    if spec.type == "bool":
        return None if isinstance(value, bool) else f"{spec.name} must be true or false, got {value!r}."
    if spec.type in ("double", "integer"):
        if not _finite_number(value) or (spec.type == "integer" and not isinstance(value, int)):
            return f"{spec.name} must be a finite {spec.type}, got {value!r}."
        values = [value]
    else:
        try:
            if isinstance(value, (str, bytes, bytearray, Mapping)):
                raise TypeError
            values = list(value)
        except TypeError:
            count = f"{spec.length} " if spec.length else ""
            return f"{spec.name} must be a list of {count}numbers, got {value!r}."
        if spec.length is not None and len(values) != spec.length:
            return f"{spec.name} needs exactly {spec.length} values, got {len(values)}."
        bad = [i for i, v in enumerate(values) if not _finite_number(v)]
        if bad:
            return f"{spec.name}[{bad[0]}] = {values[bad[0]]!r} is not a finite number; every value must be."
    units = f" {spec.units}" if spec.units else ""
    for i, v in enumerate(values):
        where = spec.name if spec.type != "double_array" else f"{spec.name}[{i}]"
        if spec.min_value is not None and v < spec.min_value:
            return f"{where} = {v} is below the minimum {spec.min_value}{units}."
        if spec.max_value is not None and v > spec.max_value:
            return f"{where} = {v} is above the maximum {spec.max_value}{units}."
    return None


def _plain_array_within(spec: ParameterSpec, values: list) -> bool:
    """True when the general checks below certainly accept `values`: plain floats, the length, every value
    finite and inside both bounds (False sends it to them, which word the refusal;
    test_update_check_fast_paths.py)."""
    low, high = spec.min_value, spec.max_value
    if low is None or high is None or (spec.length is not None and len(values) != spec.length):
        return False
    for v in values:  # (a NaN fails both comparisons; +-inf is outside any finite bound)
        if type(v) is not float or not low <= v <= high or not math.isfinite(v):
            return False
    return True


def spec_table(specs: Iterable[ParameterSpec]) -> dict[str, ParameterSpec]:
    """Specs by name."""
    return {s.name: s for s in specs}
