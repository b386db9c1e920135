"""Declare a node's parameters from its spec table; a bad override at start-up is one clear error."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import InvalidParameterTypeException, ParameterException

from ..arm_config import ArmConfig
from ..arm_parameters import arm_parameter_specs
from ..controller_parameters import FROM_ARM, ParameterSpec, check_value
from ..parameter_help import accepted_values
from ..update_checks import plain_value

_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "double_array": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "string": ParameterType.PARAMETER_STRING,
    "bool": ParameterType.PARAMETER_BOOL,
    "integer": ParameterType.PARAMETER_INTEGER,
}


class ParameterOverrideError(ValueError):
    """A parameter given at start-up (--params-file, -p) that the node cannot take; the text names the
    parameter, the value and what is accepted."""


def declare_parameters(
    node: Any, specs: Iterable[ParameterSpec], defaults: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """Declare `specs` on an rclpy node (FROM_ARM defaults taken from `defaults`); return the values.

    Raises ParameterOverrideError when a start-up override has the wrong type or is out of range.
    """
    values = {}
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps no public view of them
    for spec in specs:
        default = spec.default
        if default == FROM_ARM:
            default = (defaults or {})[spec.name]
        try:
            param = node.declare_parameter(spec.name, default, _descriptor(spec))
        except ParameterException as exc:
            given = overrides[spec.name].value if spec.name in overrides else None
            wrong_type = isinstance(exc, InvalidParameterTypeException)
            raise ParameterOverrideError(_override_refusal(spec, given, wrong_type, str(exc))) from None
        values[spec.name] = plain_value(param.value, keep_integers=True)  # (a type refusal shows the ints)
        if spec.name in overrides:
            reason = check_value(spec, values[spec.name])
            if reason:
                raise ParameterOverrideError(
                    f"parameter {spec.name} = {_shown(values[spec.name])} refused: {reason} "
                    f"Accepted: {accepted_values(spec)}.")
    return values


def _descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(
        name=spec.name,
        type=_TYPES[spec.type],
        description=spec.summary(),
        read_only=spec.read_only,
        additional_constraints=spec.constraints or (f"exactly {spec.length} values" if spec.length else ""),
    )
    if spec.type == "double" and spec.min_value is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(spec.min_value), to_value=float(spec.max_value), step=0.0)
        ]
    if spec.type == "integer" and spec.min_value is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(spec.min_value), to_value=int(spec.max_value), step=1)]
    return descriptor


def _override_refusal(spec: ParameterSpec, given: Any, wrong_type: bool, rclpy_reason: str) -> str:
    if given is None:
        return f"parameter {spec.name} refused ({rclpy_reason}). Accepted: {accepted_values(spec)}."
    plain = plain_value(given, keep_integers=True)
    if wrong_type:
        return f"parameter {spec.name} = {_shown(plain)} refused: {_type_reason(spec, plain)}"
    reason = check_value(spec, plain) or rclpy_reason
    return f"parameter {spec.name} = {_shown(plain)} refused: {reason} Accepted: {accepted_values(spec)}."


def _type_reason(spec: ParameterSpec, value: Any) -> str:
    hint = ""
    if spec.type == "double" and isinstance(value, int) and not isinstance(value, bool):
        hint = f" (write {float(value)})"
    if spec.type == "double_array" and isinstance(value, list) and all(isinstance(v, int) for v in value):
        hint = " (write each value with a decimal point, e.g. 1.0)"
    return f"{spec.name} must be {accepted_values(spec)}, got {type(value).__name__}{hint}."


def _shown(value: Any) -> str:
    if value is None:
        return "(no value)"
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return repr(value) if isinstance(value, str) else str(value)


def declare_arm_config(node: Any) -> ArmConfig:
    """Declare every `arm.*` parameter on `node` and return the ArmConfig they describe.

    Raises ArmConfigError (a ValueError) naming the parameter when a value has the wrong shape.
    """
    values = declare_parameters(node, arm_parameter_specs())
    return ArmConfig.from_parameters({name[len("arm."):]: value for name, value in values.items()})


def refuse_undeclared_names(node: Any) -> None:
    """Refuse updates of names the node never declared. rclpy 7.1 checks with `any(names)`, so a
    parameter named '' passes its check and is stored; this callback, added last, runs first
    (rclpy calls the newest callback first and stops at a refusal)."""
    def check(parameters) -> SetParametersResult:
        for p in parameters:
            if not node.has_parameter(p.name):
                return SetParametersResult(successful=False, reason=(
                    f"parameter {p.name!r} is not declared by {node.get_fully_qualified_name()} "
                    f"(`param list {node.get_fully_qualified_name()}` shows what is)"))
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)
