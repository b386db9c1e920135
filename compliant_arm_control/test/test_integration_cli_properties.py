"""Random bad command lines for every node executable, the recorder and `param` (hypothesis,
derandomized): each run exits 2 with ONE line on stderr, or 0 (`--help`, or a command line that was
valid after all: the node starts and stops cleanly on SIGINT); never a traceback."""
from __future__ import annotations

import signal
import subprocess
from concurrent.futures import ThreadPoolExecutor

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import suite_processes

EXECUTABLES = ("limb_driver", "wrench_estimator", "stiffness_controller", "stiffness_estimator", "recorder", "param",
               "arm_markers", "arm_container")
EXAMPLES = 5
PARALLEL = 4  # command lines per example, run at once
RUNNING_AFTER_S = 3.0  # a process still running then was given a valid command line: stop it

TOKENS = st.sampled_from([
    "--bogus", "-x", "-", "--", "", " ", "nan", "-1", "1e308", "ü", "--ros-args", "-p", "-r", "--params-file",
    "--log-level", "rate:=nan", "rate:=-5.0", "rate:=", "x:=y", ":=", "__node:=", "__ns:=bad ns", "-e",
    "/proc/x", "/nonexistent.yaml", "-o", "-d", "-b", "--topics", "-a", "--compression", "--chunk-size",
    "--flush-interval", "get", "set", "list", "/nobody", "--timeout", "0", "limb_driver", "wrench_estimator",
])
COMMAND_LINES = st.lists(st.lists(TOKENS, min_size=1, max_size=6), min_size=PARALLEL, max_size=PARALLEL)


def run(executable: str, args: list[str], cwd, domain: int) -> tuple[list[str], int, str]:
    if executable == "param":
        args = ["--timeout", "1", *args]  # a valid query of a missing node then fails within a second
    popen = subprocess.Popen([str(suite_processes.executable_path(executable)), *args], cwd=cwd,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                             text=True, env=suite_processes.ros_environment(domain))
    try:
        _out, err = popen.communicate(timeout=RUNNING_AFTER_S)
    except subprocess.TimeoutExpired:
        # a slow start on a loaded machine: signal only once the suite's code runs (see
        # suite_processes.stop_handlers_installed), as a user's Ctrl-C after the node is up
        assert suite_processes.wait_until(lambda: suite_processes.stop_handlers_installed(popen.pid), 20.0)
        popen.send_signal(signal.SIGINT)
        _out, err = popen.communicate(timeout=20.0)
    return args, popen.returncode, err


@pytest.mark.parametrize("executable", EXECUTABLES)
def test_bad_command_lines_exit_2_in_one_line_or_0_never_a_traceback(executable, tmp_path, ros_domain):
    @settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(COMMAND_LINES)
    def check(command_lines):
        with ThreadPoolExecutor(PARALLEL) as pool:
            results = list(pool.map(lambda args: run(executable, args, tmp_path, ros_domain), command_lines))
        for args, code, err in results:
            assert "Traceback" not in err, (args, err)
            assert code in (0, 2), (args, code, err)
            if code == 2:
                assert len(err.strip().splitlines()) == 1, (args, err)

    check()
