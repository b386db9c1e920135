"""What the stiffness controller core returns: a cycle's output, an update's verdict, its status."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(slots=True)
class ControlOutput:
    """One control cycle's result."""

    setpoints: list[float]
    stroke_saturated: list[bool]
    speed_saturated: list[bool]


@dataclass
class UpdateResult:
    """Outcome of a parameter update: refused updates carry a reason a user can act on.

    `internal_error` is set (to the exception) only when the last-line guard caught one: a bug."""

    successful: bool
    reason: str = ""
    internal_error: str = ""


@dataclass
class ControllerSnapshot:
    """Everything ControllerStatus reports."""

    mode: str
    target_stiffness: list[float]
    applied_stiffness: list[float]
    joint_stiffness: list[float]
    actuator_setpoints: list[float]
    limb_lengths: list[float]
    limb_forces: list[float]
    condition_number: float
    stroke_saturated: list[bool]
    speed_saturated: list[bool]
    input_stale: bool
    cycles: int
    dropped_inputs: int
    fault: str
    level: int  # 0 OK, 1 WARN, 2 ERROR (diagnostic_msgs levels)
    drops: dict[str, int] = field(default_factory=dict)
    target_damping: list[float] = field(default_factory=lambda: [0.0] * 9)  # issue 18: D in force
