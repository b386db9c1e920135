"""Run every benchmark in this folder (bench_*.py, each with a main()) and print their figures.

    make bench                      # all of them
    make bench BENCH_ARGS="bag_decode control_math"   # a selection, by name without bench_
Each benchmark measures a baseline in the same run and prints the ratio to it.
"""
from __future__ import annotations

import importlib.util
import inspect
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def machine_summary() -> str:
    import os

    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def main(argv: list[str]) -> int:
    wanted = set(argv)
    files = sorted(HERE.glob("bench_*.py"))
    if wanted:
        files = [f for f in files if f.stem.removeprefix("bench_") in wanted]
        missing = wanted - {f.stem.removeprefix("bench_") for f in files}
        if missing:
            print(f"unknown benchmark(s): {', '.join(sorted(missing))}", file=sys.stderr)
            return 2
    print(f"machine: {machine_summary()}")
    failures = 0
    for path in files:
        print(f"\n=== {path.stem} ===", flush=True)
        spec = importlib.util.spec_from_file_location(path.stem, path)
        module = importlib.util.module_from_spec(spec)
        start = time.perf_counter()
        try:
            spec.loader.exec_module(module)
            # Each benchmark runs with its defaults: the names given here are not its arguments.
            code = module.main([]) if inspect.signature(module.main).parameters else module.main()
        except SystemExit as exc:
            code = exc.code
        except Exception as exc:  # keep going: one broken benchmark must not hide the others
            code = f"{type(exc).__name__}: {exc}"
        # like a process's exit status: None or 0 is success, anything else (1, a message) a failure
        if code not in (None, 0):
            failures += 1
            print(f"FAILED: {code if isinstance(code, str) else f'returned {code}'}")
        print(f"({time.perf_counter() - start:.1f} s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
