"""Every node's command line: `--help` lists the parameters (units, ranges) and exits 0 without
starting ROS; anything but ROS arguments, and any start-up override a node cannot take, is ONE line on
stderr naming what is wrong, exit 2, no traceback. Also `./run` and the recorder's own options."""
from __future__ import annotations

import os
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

import suite_processes
from compliant_arm_analysis import recorder_node
from compliant_arm_control.arm_parameters import arm_parameter_specs
from compliant_arm_control.controller_parameters import (
    STIFFNESS_CONTROLLER_PARAMETERS,
    STIFFNESS_ESTIMATOR_PARAMETERS,
    WRENCH_ESTIMATOR_PARAMETERS,
)

ROOT = Path(__file__).resolve().parents[2]
NODES = ("limb_driver", "wrench_estimator", "stiffness_controller", "stiffness_estimator")
TABLES = {
    "wrench_estimator": WRENCH_ESTIMATOR_PARAMETERS,
    "stiffness_controller": STIFFNESS_CONTROLLER_PARAMETERS,
    "stiffness_estimator": STIFFNESS_ESTIMATOR_PARAMETERS,
}


def run(executable: str, *args: str, domain: int = 211, timeout: float = 30.0) -> subprocess.CompletedProcess:
    command = [str(suite_processes.executable_path(executable)), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                          env=suite_processes.ros_environment(domain), stdin=subprocess.DEVNULL)


def run_all(cases):
    with ThreadPoolExecutor(4) as pool:
        return list(pool.map(lambda case: run(*case), cases))


def assert_one_line_error(done: subprocess.CompletedProcess, *words: str) -> None:
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, (done.returncode, done.stderr)
    assert len(lines) == 1, done.stderr
    assert "Traceback" not in done.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])


def test_help_lists_every_parameter_with_units_and_range_and_starts_nothing():
    results = run_all([(node, flag) for node in NODES for flag in ("--help", "-h")])
    for (node, flag), done in zip([(n, f) for n in NODES for f in ("--help", "-h")], results, strict=True):
        assert done.returncode == 0, (node, flag, done.stderr)
        assert done.stderr == "", (node, done.stderr)  # no ROS log line: no node started
        assert done.stdout.startswith(f"usage: {node} [--ros-args"), done.stdout[:200]
        for spec in (*TABLES.get(node, ()), *arm_parameter_specs()):
            assert f"  {spec.name}: " in done.stdout, (node, spec.name)
    controller = results[NODES.index("stiffness_controller") * 2].stdout
    assert "stiffness_ramp_time: a double (finite) in [0.0, 30.0] (s); default 0.5; changeable at run time" in controller
    driver = results[0].stdout
    assert "rate: a double (finite) in [10.0, 5000.0] (Hz); default 1000.0; start-up only" in driver
    assert "environment.mode: one of free, clamped, contact, operator, base_error" in driver


def test_a_node_refuses_arguments_that_are_not_ros_arguments():
    cases = [(node, arg) for node in NODES for arg in ("--bogus", "extra")]
    cases += [("limb_driver", "--ros-args", "-p", "rate:=500.0", "--", "stray")]
    for case, done in zip(cases, run_all(cases), strict=True):
        assert_one_line_error(done, f"{case[0]}: error: unrecognised argument {case[-1]!r}: a node takes only ROS "
                                    "arguments")


@pytest.mark.parametrize("override, words", [
    ("rate:=-5.0", ("rate = -5.0", "below the minimum 10.0 Hz", "[10.0, 5000.0]")),
    ("rate:=nan", ("rate = nan", "finite")),
    ("rate:=.inf", ("rate = inf", "finite")),
    ("rate:=1e308", ("rate = 1e+308", "above the maximum 5000.0")),
    ("rate:=500", ("rate = 500", "write 500.0")),
    ("rate:=fast", ("rate = 'fast'", "must be a double")),
    ("substeps:=2.5", ("substeps = 2.5", "integer in [1, 50]")),
    ("environment.mode:=moon", ("environment.mode = 'moon'", "one of free, clamped")),
    ("clamp.pose:=[0.2, .nan, 0.0]", ("clamp.pose", "nan", "finite")),
    ("clamp.pose:=[0.2, 0.5]", ("clamp.pose", "exactly 3 values")),
])
def test_an_invalid_start_up_override_is_one_line_naming_it(override, words):
    assert_one_line_error(run("limb_driver", "--ros-args", "-p", override), "limb_driver: configuration error",
                          *words)


def test_invalid_overrides_of_the_other_nodes(tmp_path):
    bad_yaml = tmp_path / "bad.yaml"
    bad_yaml.write_text("garbage: [: x\n")
    cases = [
        ("wrench_estimator", "--ros-args", "-p", "batch_period:=-1.0"),
        ("stiffness_controller", "--ros-args", "-p", "status_rate:=0.0"),
        ("stiffness_estimator", "--ros-args", "-p", "min_samples:=many"),
        ("stiffness_controller", "--ros-args", "-p", "cartesian_stiffness:=[1.0, 2.0]"),
        ("wrench_estimator", "--ros-args", "--params-file", str(bad_yaml)),
        ("wrench_estimator", "--ros-args", "--params-file", str(tmp_path / "missing.yaml")),
        ("limb_driver", "--ros-args", "-p"),
    ]
    expected = [("batch_period = -1.0",), ("status_rate = 0.0",), ("min_samples = 'many'",),
                ("cartesian_stiffness",), ("invalid --ros-args", "bad.yaml"), ("invalid --ros-args", "missing.yaml"),
                ("invalid --ros-args", "-p")]
    for case, done, words in zip(cases, run_all(cases), expected, strict=True):
        assert_one_line_error(done, case[0], *words)


def test_run_script_usage_errors_are_one_line():
    script = str(ROOT / "run")
    for args in ([""], [], ["-x"], ["../x"], ["no_such_tool"]):
        done = subprocess.run([script, *args], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2, (args, done.stderr)
        assert len(done.stderr.strip().splitlines()) == 1, (args, done.stderr)
    done = subprocess.run([script, "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "limb_driver" in done.stdout


def test_recorder_refuses_outputs_it_cannot_write(tmp_path):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    full = tmp_path / "full"
    full.mkdir()
    (full / "old_0.mcap").write_text("x")
    cases = [
        (["-o", "/proc/bag"], "under /proc"),
        (["-o", "/sys/bag.mcap"], "under /sys"),
        (["-o", str(a_file / "bag")], "which is a file"),
        (["-o", str(a_file)], "is not a directory"),
        (["-o", str(full)], "not empty"),
        (["-o", ""], "empty"),
        (["-d", "nan"], "-d/--max-bag-duration: 'nan' is not a finite number"),
        (["-d", "-1"], "must be at least 0"),
        (["-b", "-5"], "-b/--max-bag-size"),
        (["-b", "100"], "minimum split size 1024"),
        (["--chunk-size", "0"], "must be positive"),
        (["--flush-interval", "inf"], "not a finite number"),
        (["-o", str(tmp_path / "one.mcap"), "-d", "5"], "needs a bag directory"),
        (["--compression", "zip"], "invalid choice"),
        (["--bogus"], "--bogus"),
        (["-a", "limb_states"], "not both"),
    ]
    results = run_all([("recorder", *args) for args, _ in cases])
    for (_args, words), done in zip(cases, results, strict=True):
        assert_one_line_error(done, "recorder: error: ", words)
        assert "split_duration_s" not in done.stderr


def test_recorder_says_an_unwritable_directory_is_unwritable(tmp_path, monkeypatch):
    """Root may write anywhere, so the permission check is pinned with os.access answering no."""
    monkeypatch.setattr(os, "access", lambda path, mode: False)
    assert recorder_node.output_problem(tmp_path / "bag") == f"{tmp_path} is not writable"
