"""A short `soak --faults` in each layout (1.6 / 1.8 minutes, the shortest windows their faults fit in;
about 2.5 minutes each, so marked soak and left out of make test: `pytest -m soak` runs them): every fault is done and judged, the killed processes
restart, the killed recorder's bag is readable and the restarted one writes a new bag, and the
container's restart is bumpless. The wall-clock criteria are not asserted: on a shared 2-core machine
they measure the other work (the soak's own verdict reports them)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import suite_processes

ROOT = Path(__file__).resolve().parents[2]
LABELS = {
    "composed": ["pause arm_container", "malformed arm_container", "flood arm_container",
                 "kill stiffness_estimator", "kill arm_container", "kill recorder"],
    "separate": ["pause limb_driver", "malformed stiffness_controller", "flood stiffness_controller",
                 "kill wrench_estimator", "kill stiffness_estimator", "kill stiffness_controller", "kill recorder"],
}
CONTROL_PROCESS = {"composed": "arm_container", "separate": "stiffness_controller"}


@pytest.mark.soak
@pytest.mark.integration
@pytest.mark.timeout(400)
@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_short_faults_soak_does_and_judges_every_fault(ros_domain, tmp_path, layout):
    env = suite_processes.ros_environment(ros_domain)
    minutes = {"composed": "1.6", "separate": "1.8"}[layout]
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "soak.py"), "--minutes", minutes, "--faults",
                          "--out", str(tmp_path), *(["--separate"] if layout == "separate" else [])],
                         env=env, capture_output=True, text=True, timeout=380)
    assert run.returncode in (0, 1), run.stdout[-3000:] + run.stderr[-3000:]
    assert "Traceback" not in run.stderr, run.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    faults = {f["fault"]: f for f in summary["faults"]}
    assert list(faults) == LABELS[layout], run.stdout[-3000:]
    assert summary["layout"] == layout
    for label, verdict in faults.items():
        assert verdict["recovery_s"] is not None, f"{label} never recovered:\n{run.stdout[-3000:]}"
    control = faults[f"kill {CONTROL_PROCESS[layout]}"]
    assert control["setpoint_step_mm"] < 0.1, control  # a restarted controller starts where the actuators are
    assert control["details"]["exit"] == -9
    loss = faults["kill recorder"]["bag_loss"]
    assert loss["new_bag"] and loss["ok"], loss
    assert (tmp_path / "soak_bag").is_dir() and (tmp_path / "soak_bag_2" / "metadata.yaml").is_file()
    flood = faults[LABELS[layout][2]]["details"]
    assert flood["accepted"] > 0 and flood["refused"] > 0 and not flood["unexpected"], flood
    assert 0 < faults[LABELS[layout][1]]["details"]["controller_dropped"] <= 1000
    assert summary["bags"] == 2 and summary["recorder_exit"] == 0
    assert "restarted" in " ".join(summary["memory"]), summary["memory"].keys()


def test_faults_that_do_not_fit_the_window_are_a_one_line_usage_error(tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "soak.py"), "--minutes", "1", "--faults",
                          "--out", str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip() == ("soak: --faults: 6 faults need a soak window of at least 92 s (1.5 min), "
                                  "got 60 s"), run.stderr
