"""The one place where limb_driver's own parameters are declared: name, type, default, units, range.

The shared `arm.*` parameters come from compliant_arm_control (config/arm.yaml). Environment parameters
(environment.mode, clamp.*, contact.*, operator.*, base_error.*) can be changed at run time and are
validated together by EnvironmentSettings; all others are read at start-up (read-only).
"""

from __future__ import annotations

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_parameters import ParameterSpec

from .environment import ENVIRONMENT_MODES, OPERATOR_PROFILES, PARAMETER_FIELDS, EnvironmentSettings
from .sensors import SensorSettings

# Wrench and coupling units of the (x, y, theta) axes.
_AXES = "m, m, rad"


def default_environment(config: ArmConfig) -> EnvironmentSettings:
    """Environment defaults with the clamp and the operator's centre at the arm's home pose."""
    home = tuple(float(v) for v in config.geometry.home_pose)
    return EnvironmentSettings(clamp_pose=home, operator_center=home)


def limb_driver_parameter_specs(config: ArmConfig) -> tuple[ParameterSpec, ...]:
    """Specs of limb_driver's own parameters, defaults in SI (environment ones from EnvironmentSettings),
    group by group in the order `--help` lists them."""
    env = default_environment(config).to_parameters()
    return (*_simulation_specs(), *_environment_mode_spec(env), *_clamp_specs(env), *_contact_specs(env),
            *_operator_specs(env), *_base_error_specs(env), *_sensor_specs(SensorSettings()))


def _simulation_specs() -> tuple[ParameterSpec, ...]:
    """The simulation loop and its outputs (all start-up only)."""
    return (
        ParameterSpec("rate", "double", 1000.0,
                      "Simulation step and limb_states rate (sample period of the encoders).",
                      units="Hz", min_value=10.0, max_value=5000.0, read_only=True),
        ParameterSpec("substeps", "integer", 1,
                      "Runge-Kutta substeps of the mechanism per simulation step (more for stiff environments).",
                      min_value=1, max_value=50, read_only=True),
        ParameterSpec("pose_rate", "double", 100.0, "Rate of the ground-truth sim/ee_pose.",
                      units="Hz", min_value=0.1, max_value=5000.0, read_only=True),
        ParameterSpec("diagnostics_period", "double", 1.0, "Period of the /diagnostics report.",
                      units="s", min_value=0.05, max_value=60.0, read_only=True),
        ParameterSpec("max_catch_up_steps", "integer", 5,
                      "After a stall, at most this many steps are run back to back; longer stalls are skipped "
                      "and counted as overruns.", min_value=1, max_value=1000, read_only=True),
        ParameterSpec("frame_id", "string", "arm_base", "Frame of sim/ee_pose.", read_only=True),
    )


def _environment_mode_spec(env: dict) -> tuple[ParameterSpec, ...]:
    """What the end effector touches."""
    return (
        ParameterSpec("environment.mode", "string", env["environment.mode"],
                      "What the end effector touches; changeable at run time.", choices=ENVIRONMENT_MODES),
    )


def _clamp_specs(env: dict) -> tuple[ParameterSpec, ...]:
    """clamped mode."""
    return (
        ParameterSpec("clamp.use_current_pose", "bool", env["clamp.use_current_pose"],
                      "clamped mode: clamp the end effector where it is when the mode starts (else at clamp.pose)."),
        ParameterSpec("clamp.pose", "double_array", env["clamp.pose"],
                      "clamped mode: clamp pose when clamp.use_current_pose is false.", units=_AXES, length=3),
    )


def _contact_specs(env: dict) -> tuple[ParameterSpec, ...]:
    """contact mode: a wall with contact points."""
    return (
        ParameterSpec("contact.wall_point", "double_array", env["contact.wall_point"],
                      "contact mode: a point of the wall in arm_base.", units="m", length=2),
        ParameterSpec("contact.wall_normal", "double_array", env["contact.wall_normal"],
                      "contact mode: wall normal pointing to the free side (normalised).", length=2),
        ParameterSpec("contact.points", "double_array", env["contact.points"],
                      "contact mode: (x, y) pairs of the end-effector points that touch the wall, end-effector "
                      "frame.", units="m"),
        ParameterSpec("contact.stiffness", "double", env["contact.stiffness"],
                      "contact mode: wall stiffness per contact point.", units="N/m", min_value=1.0, max_value=1.0e8),
        ParameterSpec("contact.damping", "double", env["contact.damping"],
                      "contact mode: wall damping per contact point (pushes only).", units="N s/m",
                      min_value=0.0, max_value=1.0e6),
    )


def _operator_specs(env: dict) -> tuple[ParameterSpec, ...]:
    """operator mode: a hand moving the end effector."""
    return (
        ParameterSpec("operator.center", "double_array", env["operator.center"],
                      "operator mode: centre of the motion. Default: arm.home_pose.", units=_AXES, length=3),
        ParameterSpec("operator.amplitude", "double_array", env["operator.amplitude"],
                      "operator mode: amplitude per axis.", units=_AXES, length=3),
        ParameterSpec("operator.frequency", "double_array", env["operator.frequency"],
                      "operator mode: frequency per axis (sine), or 1/duration of each axis' ramp cycle (ramps).",
                      units="Hz", length=3, min_value=0.0, max_value=200.0),
        ParameterSpec("operator.profile", "string", env["operator.profile"],
                      "operator mode: sine (all axes at once) or ramps (triangles along x, then y, then theta).",
                      choices=OPERATOR_PROFILES),
        ParameterSpec("operator.coupling_stiffness", "double_array", env["operator.coupling_stiffness"],
                      "operator mode: stiffness of the hand's grip per axis.", units="N/m, N/m, N m/rad", length=3),
        ParameterSpec("operator.coupling_damping", "double_array", env["operator.coupling_damping"],
                      "operator mode: damping of the hand's grip per axis.", units="N s/m, N s/m, N m s/rad",
                      length=3),
        ParameterSpec("operator.fade_in", "double", env["operator.fade_in"],
                      "operator mode: blend from the entry pose into the motion over this time.", units="s",
                      min_value=0.0, max_value=60.0),
        ParameterSpec("operator.rigid", "bool", env["operator.rigid"],
                      "operator mode: the pose follows the trajectory exactly (infinitely stiff grip)."),
    )


def _base_error_specs(env: dict) -> tuple[ParameterSpec, ...]:
    """base_error mode: the mobile base off where it should be."""
    return (
        ParameterSpec("base_error.pose", "double_array", env["base_error.pose"],
                      "base_error mode: pose error of the mobile base (its frame relative to where it should be).",
                      units=_AXES, length=3),
        ParameterSpec("base_error.ramp_time", "double", env["base_error.ramp_time"],
                      "base_error mode: the error grows smoothly over this time.", units="s",
                      min_value=0.0, max_value=600.0),
        ParameterSpec("base_error.coupling_stiffness", "double_array", env["base_error.coupling_stiffness"],
                      "base_error mode: stiffness of the grasp of the world-fixed fixture per axis.",
                      units="N/m, N/m, N m/rad", length=3),
        ParameterSpec("base_error.coupling_damping", "double_array", env["base_error.coupling_damping"],
                      "base_error mode: damping of that grasp per axis.", units="N s/m, N s/m, N m s/rad",
                      length=3),
        # ---- base_error that moves over time (the mobile-base scenario) ----
        ParameterSpec("base_error.amplitude", "double_array", env["base_error.amplitude"],
                      "base_error mode: amplitude of a sinusoidal motion of the base error about base_error.pose, "
                      "per axis (a base that drives and sways); ramped in with it.", units=_AXES, length=3),
        ParameterSpec("base_error.frequency", "double_array", env["base_error.frequency"],
                      "base_error mode: frequency of that motion per axis.", units="Hz", length=3,
                      min_value=0.0, max_value=50.0),
    )


def _sensor_specs(sensors: SensorSettings) -> tuple[ParameterSpec, ...]:
    """The encoders (start-up only)."""
    return (
        ParameterSpec("sensor.noise_length", "double", sensors.noise_length,
                      "Standard deviation of the limb-length encoder noise (before quantisation).", units="m",
                      min_value=0.0, max_value=0.01, read_only=True),
        ParameterSpec("sensor.noise_deflection", "double", sensors.noise_deflection,
                      "Standard deviation of the spring-deflection encoder noise (before quantisation).", units="m",
                      min_value=0.0, max_value=0.01, read_only=True),
        ParameterSpec("sensor.seed", "integer", sensors.seed, "Seed of the sensor noise.",
                      min_value=0, max_value=2**31 - 1, read_only=True),
        ParameterSpec("sensor.velocity_cutoff", "double", sensors.velocity_cutoff,
                      "Cut-off of the low-pass on the differentiated length (limb_states velocity).", units="Hz",
                      min_value=0.1, max_value=5000.0, read_only=True),
    )


ENVIRONMENT_PARAMETERS = tuple(PARAMETER_FIELDS)
