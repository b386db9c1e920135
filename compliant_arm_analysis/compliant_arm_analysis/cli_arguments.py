"""Command-line plumbing of the offline tools (identify, stack_stiffness): the suite's parser
(compliant_arm_control.command_line: a usage error is one line on stderr, `PROG: error: MESSAGE`, exit
code 2), numbers checked where they are parsed (finite, in range), output folders checked before any work."""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from compliant_arm_control.command_line import USAGE_ERROR, OneLineParser, error_line, exit_status, fail

__all__ = ["EXIT_INTERNAL", "EXIT_OK", "EXIT_USAGE", "OneLineParser", "integer", "number", "one_line",
           "output_directory", "run_tool"]

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE = 0, 1, USAGE_ERROR


def one_line(message: object) -> str:
    """A message on one line: a YAML parser's multi-line report (with its ^ marker) joined up."""
    parts = [line.strip() for line in str(message).splitlines()]
    return " ".join(p for p in parts if p and set(p) != {"^"})


def run_tool(prog: str, parser: argparse.ArgumentParser, argv: Sequence[str] | None,
             run: Callable[[argparse.Namespace], int], expected: tuple[type[Exception], ...],
             report_with: str) -> int:
    """Parse `argv` and return run(args): --help exits 0, a usage error or an `expected` error is one line
    on stderr and exit 2, any other exception (a bug) one line and exit 1, never a traceback."""
    try:
        args = parser.parse_args(argv)  # ROS arguments (a launch file's) are split off and not used
    except SystemExit as stop:  # --help (0) or a usage error (2, already said on one line)
        return exit_status(stop)
    try:
        return run(args)
    except expected as exc:
        return fail(prog, one_line(exc))
    except Exception as exc:  # noqa: BLE001 - a bug must still be one line, not a traceback
        print(error_line(prog, f"internal error: {type(exc).__name__}: {one_line(exc)} (please report it "
                               f"with {report_with})"), file=sys.stderr)
        return EXIT_INTERNAL


def number(*, above: float | None = None, at_least: float | None = None) -> Callable[[str], float]:
    """An argparse type: a finite float, > `above` / >= `at_least` when given (nan and inf refused)."""
    bound = f" > {above:g}" if above is not None else f" >= {at_least:g}" if at_least is not None else ""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number{bound}, got {text!r}") from None
        if not math.isfinite(value) or (above is not None and not value > above) or \
                (at_least is not None and not value >= at_least):
            raise argparse.ArgumentTypeError(f"expected a finite number{bound}, got {text!r}")
        return value

    return parse


def integer(*, at_least: int) -> Callable[[str], int]:
    """An argparse type: an int >= `at_least`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {at_least}, got {text!r}") from None
        if value < at_least:
            raise argparse.ArgumentTypeError(f"expected an integer >= {at_least}, got {text!r}")
        return value

    return parse


def output_directory(option: str, text: str) -> Path:
    """The folder `text` names, checked to be creatable and writable (ValueError saying why not)."""
    if not text.strip():
        raise ValueError(f"{option} is empty; give the folder to write the report into")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{option} {text}: is a file, not a folder")
    ancestor = path
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{option} {text}: {ancestor} is a file, so no folder can be made under it")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {text}: {ancestor} is not writable")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{option} {text}: cannot create it ({exc.strerror or exc})") from None
    try:
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"{option} {text}: cannot write into it ({exc.strerror or exc})") from None
    return path
