"""ArmClient against the live suite: two simulated arms in their own namespaces, driven from one script."""
from __future__ import annotations

import os
import time

import numpy as np
import pytest
import yaml

from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from suite_processes import ROOT, node_config_files, wait_until

HOME = np.array([0.254, 0.508, 0.0])
# softer than the motors-still K, which the controller's re-check refuses a few micrometres off home
START_K = [0.8 * v for v in default_parameters(ArmConfig.default())["cartesian_stiffness"]]
POSE_TOLERANCE = np.array([0.3e-3, 0.3e-3, 2e-3])


@pytest.fixture
def two_arms(launch, ros_domain, tmp_path, monkeypatch):
    from compliant_arm_control import ArmClient

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_STATIC_PEERS", "")
    start_k = tmp_path / "start_k.yaml"
    start_k.write_text(yaml.safe_dump({"/**/stiffness_controller": {"ros__parameters": {"cartesian_stiffness": START_K}}}))
    processes = []
    for ns, extra in (("/arm_a", ["stiffness_estimator"]), ("/arm_b", [])):
        for name in ["limb_driver", "stiffness_controller", *extra]:
            files = node_config_files(name) + ([start_k] if name == "stiffness_controller" else [])
            processes.append(launch(name, "--ros-args", "-r", f"__ns:={ns}", param_files=files))
    clients = [ArmClient("/arm_a", domain_id=ros_domain), ArmClient("arm_b", domain_id=ros_domain)]
    yield clients
    for client in clients:
        client.close()
    assert all(p.alive() for p in processes), "a node died: " + ", ".join(p.name for p in processes if not p.alive())


def _settles_at(arm, target, timeout: float = 8.0) -> bool:
    """The measured pose stays within POSE_TOLERANCE of `target` for 0.3 s (15 statuses at 50 Hz)."""
    recent: list[bool] = []

    def check():
        recent.append(bool(np.all(np.abs(arm.state().pose - target) <= POSE_TOLERANCE)))
        del recent[:-15]
        return len(recent) == 15 and all(recent)

    return wait_until(check, timeout, interval=0.02)


def test_two_arms_from_one_script(two_arms):
    a, b = two_arms
    a.wait_until_ready()
    b.wait_until_ready()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"

    # stiffness: accepted on one arm, refused with a reason on the other, which keeps its own
    K = TABLE1[0].desired
    assert a.set_stiffness(K) is None
    bad = np.array(K, dtype=float)
    bad[0, 1] = 50.0
    reason = b.set_stiffness(bad)
    assert reason is not None and "symmetric" in reason
    assert wait_until(lambda: np.allclose(a.state().target_stiffness, K), 2.0)
    assert np.allclose(b.state().target_stiffness, np.reshape(START_K, (3, 3)))

    # equilibrium: each arm to its own target
    target_a, target_b = HOME + [0.004, 0.0, 0.01], HOME + [0.0, -0.003, 0.0]
    assert a.move_equilibrium(target_a, duration=0.5) is None
    assert b.move_equilibrium(target_b) is None
    assert _settles_at(a, target_a), f"arm a at {a.state().pose}, target {target_a}"
    assert _settles_at(b, target_b), f"arm b at {b.state().pose}, target {target_b}"
    assert np.allclose(a.state().equilibrium_pose, target_a)
    unreachable = a.move_equilibrium(HOME + [0.0, 0.08, 0.0])
    assert unreachable is not None and "stroke" in unreachable

    # force mode: the wrench ramps in on arm b only
    assert b.set_mode("force") is None
    W = [0.0, -5.0, 0.0]
    assert b.apply_wrench(W) is None
    assert wait_until(lambda: np.allclose(b.state().preload_wrench, W), 2.0)
    state = b.state()
    assert state.mode == "force" and state.fault == "" and not state.input_stale
    assert a.state().mode == "cartesian_stiffness" and np.allclose(a.state().preload_wrench, 0.0)
    assert state.stiffness.shape == (3, 3) and len(state.stroke_saturated) == 3

    # the live estimate comes from arm a's stiffness_estimator; arm b runs none
    assert wait_until(lambda: a.live_estimate() is not None, 10.0)
    estimate = a.live_estimate()
    assert estimate.stiffness.shape == (3, 3) and (estimate.valid or estimate.message)
    time.sleep(0.2)
    assert b.live_estimate() is None


def test_the_example_drives_the_live_suite(launch, ros_domain, tmp_path):
    import subprocess
    import sys

    import suite_processes

    for name in ("limb_driver", "stiffness_controller"):
        launch(name, "--ros-args", "-r", "__ns:=/demo_arm", param_files=node_config_files(name))
    run = subprocess.run([sys.executable, str(ROOT / "examples" / "drive_arm.py"), "--namespace", "/demo_arm"],
                         env=suite_processes.ros_environment(ros_domain), capture_output=True, text=True, timeout=120)
    print(run.stdout)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "an impossible K (10x the springs) is refused: limb" in run.stdout
    assert "an unreachable target is refused: " in run.stdout and "stroke" in run.stdout
    assert "too much damping (6x) is refused: " in run.stdout and "scale D by at most" in run.stdout


@pytest.fixture
def one_arm(launch, ros_domain, tmp_path, monkeypatch):
    from compliant_arm_control import ArmClient

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_STATIC_PEERS", "")
    soft = tmp_path / "soft_k.yaml"
    soft.write_text(yaml.safe_dump({"/**/stiffness_controller": {"ros__parameters": {
        "cartesian_stiffness": np.ravel(TABLE1[0].desired).tolist()}}}))
    processes = [launch(name, "--ros-args", "-r", "__ns:=/damped", param_files=node_config_files(name) + (
        [soft] if name == "stiffness_controller" else [])) for name in ("limb_driver", "stiffness_controller")]
    client = ArmClient("/damped", domain_id=ros_domain)
    yield client
    client.close()
    assert all(p.alive() for p in processes), "a node died: " + ", ".join(p.name for p in processes if not p.alive())


def test_set_damping_applies_d_or_says_why_not_and_keeps_the_last_good_one(one_arm):
    from compliant_arm_control.damping import check_damping_request

    arm = one_arm
    arm.wait_until_ready()
    shape = np.diag([10.0, 10.0, 1.0])
    limit = check_damping_request(shape, ArmConfig.default(), TABLE1[0].desired, HOME).max_scale  # about 1.05
    D = 0.5 * limit * shape
    assert arm.set_damping(D) is None
    assert wait_until(lambda: np.allclose(arm.state().damping, D), 2.0)

    too_much = arm.set_damping(3.0 * D)
    assert too_much is not None and "scale D by at most" in too_much and "passively" in too_much
    asymmetric = D.copy()
    asymmetric[0, 1] = 1.0
    assert "symmetric" in arm.set_damping(asymmetric)
    time.sleep(0.1)
    assert np.allclose(arm.state().damping, D)  # the refusals changed nothing

    # a damping_ratio in force: set_damping unsets it in the same update, so D is what is applied
    assert arm._set("cartesian_damping", [0.0] * 9) is None and arm._set("damping_ratio", [0.05] * 3) is None
    assert wait_until(lambda: not np.allclose(arm.state().damping, 0.0), 2.0)
    assert arm.set_damping(D) is None
    assert wait_until(lambda: np.allclose(arm.state().damping, D), 2.0)
    assert arm.set_damping(np.zeros(9)) is None
    assert wait_until(lambda: np.allclose(arm.state().damping, 0.0), 2.0)
    assert arm.state().fault == ""
