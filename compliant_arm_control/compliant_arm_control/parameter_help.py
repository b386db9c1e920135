"""Parameter spec tables as a user reads them: `--help` of a node, and what a refusal says is accepted."""

from __future__ import annotations

from collections.abc import Iterable

from .controller_parameters import FROM_ARM, ParameterSpec

_TYPE_WORDS = {
    "double": "a double",
    "integer": "an integer",
    "string": "a string",
    "bool": "true or false",
    "double_array": "a list of doubles",
}


def accepted_values(spec: ParameterSpec) -> str:
    """What `spec` accepts, e.g. 'a double in [10.0, 5000.0] Hz' or 'one of sine, ramps'."""
    if spec.choices:
        return "one of " + ", ".join(spec.choices)
    words = _TYPE_WORDS.get(spec.type, spec.type)
    if spec.type == "double_array" and spec.length:
        words = f"a list of {spec.length} doubles"
    if spec.type in ("double", "double_array", "integer"):
        words += " (finite)" if spec.type != "integer" else ""
    if spec.min_value is not None or spec.max_value is not None:
        low = "-inf" if spec.min_value is None else spec.min_value
        high = "inf" if spec.max_value is None else spec.max_value
        words += f", each in [{low}, {high}]" if spec.type == "double_array" else f" in [{low}, {high}]"
    if spec.units:
        words += f" ({spec.units})"
    return words


def _default_text(spec: ParameterSpec) -> str:
    if spec.default == FROM_ARM:
        return "derived from arm.*"
    if isinstance(spec.default, str):
        return repr(spec.default)
    return str(spec.default).lower() if isinstance(spec.default, bool) else str(spec.default)


def parameter_lines(specs: Iterable[ParameterSpec]) -> list[str]:
    """One entry per parameter: name, what it accepts, default, whether it changes at run time, and
    its description on the next line."""
    lines = []
    for spec in specs:
        when = "start-up only" if spec.read_only else "changeable at run time"
        lines.append(f"  {spec.name}: {accepted_values(spec)}; default {_default_text(spec)}; {when}")
        lines.append(f"      {spec.description}")
        if spec.constraints:
            lines.append(f"      {spec.constraints}")
    return lines
