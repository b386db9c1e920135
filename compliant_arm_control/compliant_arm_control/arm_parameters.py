"""The shared `arm.*` parameters (config/arm.yaml) as spec tables: name, type, default, units."""

from __future__ import annotations

from .arm_config import PARAMETER_NAMES, ArmConfig
from .controller_parameters import ParameterSpec

# Units and meaning of each shared arm parameter, as `ros2 param describe` shows them.
_ARM_DESCRIPTIONS = {
    "ground_pivots": ("Ground pivot (x, y) of limbs 1..3 in arm_base, 6 values.", "m"),
    "moving_pivots": ("Moving pivot (x, y) of limbs 1..3 in the end-effector frame, 6 values.", "m"),
    "home_pose": ("Home pose X = (x, y, theta) in arm_base.", "m, m, rad"),
    "spring_stiffness": ("Series spring stiffness K_act of limbs 1..3.", "N/m"),
    "free_length": ("Free length d of limbs 1..3 (l = r + d at zero force).", "m"),
    "stroke": ("Actuator position limits [r_min, r_max].", "m"),
    "max_speed": ("Actuator speed limit.", "m/s"),
    "end_mass": ("Mass m1 at the end of a limb.", "kg"),
    "bearing_damping": ("Linear-bearing damping b1.", "N s/m"),
    "servo_mass": ("Ball screw and spring assembly mass m2.", "kg"),
    "servo_damping": ("Servo damping b2.", "N s/m"),
    "servo_stiffness": ("Servo stiffness K2.", "N/m"),
    "effector_mass": ("Mass of the rigid end effector.", "kg"),
    "effector_inertia": ("Inertia of the end effector about the reference point.", "kg m^2"),
    "encoder_resolution": ("Encoder step of the limb length / spring deflection.", "m"),
}


def arm_parameter_specs(defaults: ArmConfig | None = None) -> tuple[ParameterSpec, ...]:
    """Read-only specs `arm.<name>` with the defaults of `defaults` (the square arm if None)."""
    values = (defaults or ArmConfig.default()).to_parameters()
    specs = []
    for name in PARAMETER_NAMES:
        text, units = _ARM_DESCRIPTIONS[name]
        value = values[name]
        kind = "double_array" if isinstance(value, list) else "double"
        specs.append(
            ParameterSpec(f"arm.{name}", kind, value, text + " Shared by all nodes (config/arm.yaml).",
                          units=units, read_only=True)
        )
    return tuple(specs)
