"""The `param` executable against a real node: numbers as a user writes them, one-line errors (exit 2)
for what does not exist, the node's reason for what it refuses (exit 1), never a traceback."""
from __future__ import annotations

import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import suite_processes
from compliant_arm_control.param_cli import parse_value

ROOT = Path(__file__).resolve().parents[2]
ESTIMATOR_FILE = ROOT / "compliant_arm_control" / "config" / "stiffness_estimator.yaml"
DOUBLE, DOUBLE_ARRAY, STRING = 3, 8, 4


@pytest.mark.parametrize("text, declared, expected", [
    ("1e12", DOUBLE, 1e12), (".5", DOUBLE, 0.5), ("-inf", DOUBLE, float("-inf")), ("5", DOUBLE, 5.0),
    ("[1e12, .5, -3]", DOUBLE_ARRAY, [1e12, 0.5, -3.0]), ("1e12", STRING, "1e12"), ("abc", DOUBLE, "abc"),
])
def test_numbers_are_read_as_written(text, declared, expected):
    assert parse_value(text, declared) == expected


def test_nan_is_a_number_where_a_double_is_declared():
    value = parse_value("[nan, 1e12, .5]", DOUBLE_ARRAY)
    assert value[0] != value[0] and value[1:] == [1e12, 0.5]


@pytest.fixture
def param(launch, ros_domain):
    launch("stiffness_estimator", param_files=[ESTIMATOR_FILE])

    def run(*args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
        command = [str(suite_processes.executable_path("param")), *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=60,
                              env=suite_processes.ros_environment(ros_domain), stdin=subprocess.DEVNULL)
    assert suite_processes.wait_until(lambda: run("list", "/stiffness_estimator").returncode == 0, 30.0, 0.5)
    return run


def _one_line(done, code: int, *words: str) -> str:
    assert done.returncode == code, (done.returncode, done.stdout, done.stderr)
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def test_set_and_get_with_numbers_as_written(param):
    assert param("set", "/stiffness_estimator", "window_s", ".5").returncode == 0
    assert param("get", "/stiffness_estimator", "window_s").stdout.strip() == "double value is: 0.5"
    assert param("set", "/stiffness_estimator", "window_s", "1e1").returncode == 0
    assert param("set", "/stiffness_estimator", "min_motion", "[2e-3, 1e-3, .5e-3]").returncode == 0
    got = param("get", "/stiffness_estimator", "min_motion").stdout
    assert "double array value is:" in got and "0.0005" in got and "0.002" in got


def test_refusals_carry_the_nodes_reason_and_change_nothing(param):
    cases = [("window_s", "nan", ("window_s",)), ("window_s", "-inf", ("window_s",)),
             ("window_s", "1e12", ("window_s",)), ("min_motion", "[nan, 1e12, .5]", ("min_motion",)),
             ("min_motion", "[1e-3, 1e-3]", ("min_motion",)), ("fit_damping", "maybe", ("fit_damping",))]
    with ThreadPoolExecutor(3) as pool:
        results = list(pool.map(lambda c: param("set", "/stiffness_estimator", c[0], c[1]), cases))
    for (_name, _value, words), done in zip(cases, results, strict=True):
        _one_line(done, 1, "Setting parameter", "failed:", *words)
    assert param("get", "/stiffness_estimator", "window_s").stdout.strip() == "double value is: 4.0"


def test_what_does_not_exist_is_one_line_exit_2(param):
    cases = [("get", "/stiffness_estimator", "no_such"), ("set", "/stiffness_estimator", "no_such", "1.0"),
             ("set", "/stiffness_estimator", "window_s", "[1, 2"), ("set", "/stiffness_estimator", "window_s", "{a: 1}"),
             ("--timeout", "1", "get", "/nobody", "x"), ("--timeout", "nan", "list", "/x"), ("frobnicate", "/x")]
    with ThreadPoolExecutor(3) as pool:
        results = list(pool.map(lambda c: param(*c), cases))
    get_missing, set_missing, bad_yaml, bad_kind, no_node, bad_timeout, bad_command = results
    _one_line(get_missing, 2, "param: error: /stiffness_estimator has no parameter 'no_such'", "window_s",
              "min_motion")
    line = _one_line(set_missing, 2, "param: error: ", "not declared", "it declares:")
    assert "window_s" in line and "arm.stroke" in line
    _one_line(bad_yaml, 2, "param: error: ", "not valid YAML")
    _one_line(bad_kind, 2, "param: error: ", "not a parameter value")
    assert _one_line(no_node, 2).startswith("param: error: node /nobody not found")
    _one_line(bad_timeout, 2, "param: error: argument --timeout: 'nan' is not a finite number")
    _one_line(bad_command, 2, "param: error: argument command: invalid choice: 'frobnicate'")
