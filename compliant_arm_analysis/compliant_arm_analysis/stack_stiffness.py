"""stack_stiffness FILE [--json]: stiffness of a serial stack of planar compliant stages (Jung, Crane & Roberts)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from compliant_arm_analysis.cli_arguments import OneLineParser, number, run_tool
from compliant_arm_analysis.serial_stack import (
    BodyResidual,
    SerialStack,
    Spring,
    StackError,
    check_stack,
    holding_wrench,
    serial_stiffness,
)

EXIT_OK = 0
EXIT_INVALID = 2
DEFAULT_TOLERANCE_PERCENT = 0.5
SPRING_KEYS = ("k", "free_length", "base", "moving")
TOP_LEVEL_KEYS = ("stages", "units", "description")

DESCRIPTION = """\
Stiffness matrix K of planar compliant parallel stages stacked in series (Jung, Crane & Roberts,
eq 31 generalised to any number of stages), for the pose given in FILE.

FILE (JSON, or YAML unless it ends in .json) describes ground -> body 1 -> ... -> body N:

  {"stages": [
     {"springs": [{"k": 0.2, "free_length": 5.004, "base": [0, 0], "moving": [0.9036, 4.5962]}, ...]},
     ...]}

  Stage 1 joins ground to body 1, stage i joins body i-1 to body i. Each spring runs from its "base"
  point (on the lower body) to its "moving" point (on the upper body); both are [x, y] in the inertial
  frame at the current pose. "k" is the spring constant, "free_length" the length at zero force.
  Optional top-level strings "units" and "description" are shown in the report.

Units: any consistent set (length L, force F): k in F/L, points and free_length in L. K then has
F/L in its force-translation block, F in the coupling terms and F*L in the moment-rotation term;
the wrench is (F, F, F*L). E.g. the paper's example uses cm, N and N/cm; SI uses m, N and N/m.

K maps a small twist of the last body (dx, dy of its point at the inertial origin, dphi) to the change
of the external wrench on it (fx, fy, moment about the origin): dw = K dD. Under preload K is not
symmetric: K[2][0] - K[0][2] = w_y and K[2][1] - K[1][2] = -w_x.

The intermediate bodies must be in equilibrium as given (within --tolerance of the spring forces) and
every stage must have at least 3 springs that are neither all parallel nor all concurrent; otherwise
the file is refused with exit code 2 and a message naming the body, stage or spring.
"""


class InputError(ValueError):
    """The input file cannot be read or does not follow the format; the message names the key."""


# ---------------------------------------------------------------------------------------------------
# Reading the file


def load_document(path: Path) -> Any:
    """Parse FILE as JSON (.json) or YAML (anything else)."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read file ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a UTF-8 text file") from exc
    kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
    try:
        document = json.loads(text) if kind == "JSON" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: not valid {kind}: {' '.join(str(exc).split())}") from exc
    except (ValueError, TypeError, RecursionError) as exc:  # a value that does not construct (a bad date, …)
        raise InputError(f"{path}: not readable {kind}: {exc}") from exc
    if document is None:
        raise InputError(f"{path}: the file is empty; expected a mapping with a \"stages\" list (see --help)")
    return document


def kind_of(value: Any) -> str:
    """What a parsed value is, in the words of the file format."""
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    return {str: "a string", list: "a list", dict: "a mapping"}.get(type(value), type(value).__name__)


def require_mapping(value: Any, where: str, keys: Sequence[str], required: Sequence[str]) -> dict:
    """A dict with all required keys and no unknown ones."""
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected a mapping with {', '.join(repr(k) for k in required)}, got "
                         f"{kind_of(value)}")
    unknown = [key for key in value if key not in keys]
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(keys)})")
    for key in required:
        if key not in value:
            raise InputError(f"{where}: missing key {key!r}")
    return value


def require_list(value: Any, where: str) -> list:
    """A non-empty list."""
    if not isinstance(value, list) or not value:
        got = "an empty list" if isinstance(value, list) else kind_of(value)
        raise InputError(f"{where}: expected a non-empty list, got {got}")
    return value


def require_number(value: Any, where: str) -> float:
    """A real number (booleans are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {kind_of(value)} {value!r:.40}")
    try:
        number = float(value)
    except OverflowError:
        raise InputError(f"{where}: {value:.3e} is too large for a number") from None
    if not np.isfinite(number):
        raise InputError(f"{where}: expected a finite number, got {value!r}")
    return number


def require_point(value: Any, where: str) -> np.ndarray:
    """An [x, y] pair of numbers."""
    if not isinstance(value, list) or len(value) != 2:
        raise InputError(f"{where}: expected [x, y], got {value!r:.60}")
    return np.array([require_number(v, f"{where}[{i}]") for i, v in enumerate(value)])


def parse_spring(value: Any, where: str) -> Spring:
    """One spring {"k", "free_length", "base", "moving"}."""
    fields = require_mapping(value, where, SPRING_KEYS, SPRING_KEYS)
    return Spring(stiffness=require_number(fields["k"], f"{where}.k"),
                  free_length=require_number(fields["free_length"], f"{where}.free_length"),
                  base=require_point(fields["base"], f"{where}.base"),
                  moving=require_point(fields["moving"], f"{where}.moving"))


def parse_stack(document: Any) -> SerialStack:
    """The whole {"stages": [{"springs": [...]}, ...]} document."""
    top = require_mapping(document, "file", TOP_LEVEL_KEYS, ("stages",))
    for key in ("units", "description"):
        if key in top and not isinstance(top[key], str):
            raise InputError(f"{key}: expected a string, got {kind_of(top[key])}")
    stages = []
    for j, stage in enumerate(require_list(top["stages"], "stages")):
        where = f"stages[{j}] (stage {j + 1})"
        springs = require_list(require_mapping(stage, where, ("springs",), ("springs",))["springs"],
                               f"{where}.springs")
        stages.append(tuple(parse_spring(s, f"stages[{j}].springs[{i}] (stage {j + 1} spring {i + 1})")
                            for i, s in enumerate(springs)))
    return SerialStack(tuple(stages))


# ---------------------------------------------------------------------------------------------------
# Output


def json_report(stiffness: np.ndarray, wrench: np.ndarray) -> str:
    """Exactly {"stiffness": 3x3, "wrench": [fx, fy, m]} (strict JSON: the caller checks they are finite)."""
    return json.dumps({"stiffness": stiffness.tolist(), "wrench": wrench.tolist()}, allow_nan=False)


def matrix_rows(matrix: np.ndarray, labels: Sequence[str]) -> list[str]:
    """Aligned rows of a labelled 3x3 table."""
    lines = ["        " + "".join(f"{name:>16}" for name in labels)]
    for name, row in zip(("fx", "fy", "m"), matrix, strict=True):
        lines.append(f"  {name:<6}" + "".join(f"{value:16.6g}" for value in row))
    return lines


def text_report(stack: SerialStack, stiffness: np.ndarray, wrench: np.ndarray,
                residuals: list[BodyResidual], units: str | None, tolerance: float) -> str:
    """Readable table: K, holding wrench, per-body residuals, preload asymmetry check."""
    count = stack.body_count
    lines = [f"Serial stack: {count} stage(s), {sum(len(s) for s in stack.stages)} springs, "
             f"bodies 1..{count}" + (f"; units: {units}" if units else "; units as in the file"),
             "",
             f"Stiffness K of body {count} (dw = K dD; dD = twist (dx, dy of the point at the origin,"
             " dphi), w = (fx, fy, m about the origin)):"]
    lines += matrix_rows(stiffness, ("dx", "dy", "dphi"))
    lines += ["  units: F/L in the fx,fy x dx,dy block, F in the coupling terms, F*L for m x dphi", "",
              f"Holding wrench on body {count} (fx, fy, m): "
              + ", ".join(f"{v:.6g}" for v in wrench), "",
              f"Equilibrium of the intermediate bodies (tolerance {100 * tolerance:.3g}%):"]
    if not residuals:
        lines.append("  none (single stage)")
    for r in residuals:
        lines.append(f"  body {r.body}: residual (fx, fy, m) = ({r.wrench[0]:.3g}, {r.wrench[1]:.3g}, "
                     f"{r.wrench[2]:.3g}); force {100 * r.force_ratio:.3g}%, moment "
                     f"{100 * r.moment_ratio:.3g}% of its spring forces")
    lines += ["", "Asymmetry from preload (exact when the intermediate bodies balance):",
              f"  K[2][0] - K[0][2] = {stiffness[2, 0] - stiffness[0, 2]:.6g}   w_y = {wrench[1]:.6g}",
              f"  K[2][1] - K[1][2] = {stiffness[2, 1] - stiffness[1, 2]:.6g}  -w_x = {-wrench[0]:.6g}"]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------
# Entry point


def build_parser() -> argparse.ArgumentParser:
    """Command line: FILE [--json] [--tolerance PERCENT]."""
    parser = OneLineParser(prog="stack_stiffness", description=DESCRIPTION,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="FILE", type=Path, help="stack description (JSON or YAML)")
    parser.add_argument("--json", action="store_true",
                        help='print only {"stiffness": [[...],[...],[...]], "wrench": [fx, fy, m]}')
    parser.add_argument("--tolerance", type=number(at_least=0.0), default=DEFAULT_TOLERANCE_PERCENT, metavar="PERCENT",
                        help="largest residual of an intermediate body, in %% of the largest spring "
                             "force on it (moment: times its pivot radius); default %(default)s")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; return the exit code (0 ok, 1 internal error, 2 invalid input), errors on one line."""
    return run_tool("stack_stiffness", build_parser(), argv, run, (InputError, StackError), "the file")


def run(args: argparse.Namespace) -> int:
    """Read, check and solve the stack of `args.file`; print the result."""
    document = load_document(args.file)
    stack = parse_stack(document)
    tolerance = args.tolerance / 100.0
    residuals = check_stack(stack, tolerance)
    stiffness, wrench = serial_stiffness(stack), holding_wrench(stack)
    if not (np.isfinite(stiffness).all() and np.isfinite(wrench).all()):
        raise InputError("the stiffness of this stack is not a finite number (values too large or too small "
                         "for double precision?)")
    if args.json:
        print(json_report(stiffness, wrench))
    else:
        units = document.get("units")
        print(text_report(stack, stiffness, wrench, residuals, str(units) if units else None, tolerance))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
