"""tools/demo_mobile.py (`make demo-mobile`): its judging, on runs made up here with known figures, and the
scenario itself, shortened, against the real nodes."""

import json
import math
import os
import subprocess
import sys

import demo_mobile
import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from compliant_arm_control.stiffness import check_stiffness_request
from suite_processes import ROOT

CONFIG = ArmConfig.default()
ENVELOPE = default_parameters(CONFIG)["stiffness_envelope"]


def made_up_run(error_n: float, offset_m: float, n: int = 400, fault: str = "") -> dict:
    """A run whose grasp force is off by error_n along x all the time and whose object sits offset_m away
    along y (and 0.01 rad turned), actuators moving 2 mm."""
    t = np.linspace(1.0, 5.0, n)
    wrench = np.tile(-demo_mobile.GRASP + [error_n, 0.0, 0.02], (n, 1))
    base = np.tile([0.0, offset_m, 0.01], (n, 1))
    setpoints = np.outer(np.linspace(0.0, 2e-3, n), [1.0, 0.5, 0.25])
    return {"t": t, "wrench": wrench, "setpoints": setpoints, "base": base, "fault": fault}


def test_the_figures_of_a_run_are_its_force_error_offset_and_what_k_predicts():
    K = np.array([[100.0, 0.0, 0.0], [0.0, 200.0, 10.0], [0.0, 10.0, 5.0]])
    r = demo_mobile.summarise("x", K, made_up_run(0.5, 0.003))
    assert r["force_rms"] == pytest.approx(0.5) and r["force_max"] == pytest.approx(0.5)
    assert r["moment_rms"] == pytest.approx(0.02)
    assert r["base_rms_mm"] == pytest.approx(3.0) and r["base_max_mm"] == pytest.approx(3.0)
    assert r["actuator_travel_mm"] == pytest.approx(2.0)
    # K d = (0, 200 * 0.003 + 10 * 0.01, ...) = (0, 0.7) N
    assert r["predicted_force_rms"] == pytest.approx(0.7)


def three(errors, faults=("", "", "")):
    return [demo_mobile.summarise(name, np.eye(3), made_up_run(e, 0.004, fault=f))
            for name, e, f in zip(("compliant", "stiff", "still"), errors, faults, strict=True)]


def test_the_verdict_is_shown_only_for_compliant_then_stiff_then_motors_still():
    shown, sentence = demo_mobile.verdict(three([0.2, 0.8, 3.0]))
    assert shown and "15.0 x closer to the request than motors held still, 4.0 x closer than the stiff" in sentence
    for errors in ([0.8, 0.2, 3.0], [0.2, 3.0, 0.8], [3.0, 0.8, 0.2], [0.2, 0.2, 3.0]):
        shown, sentence = demo_mobile.verdict(three(errors))
        assert not shown and "not in the order" in sentence, errors


def test_a_fault_in_any_run_fails_the_verdict_and_is_named():
    shown, sentence = demo_mobile.verdict(three([0.2, 0.8, 3.0], faults=("", "stroke limit", "")))
    assert not shown and "stiff: stroke limit" in sentence


def test_the_report_and_the_summary_say_the_same():
    results = three([0.2, 0.8, 3.0])
    judged = demo_mobile.verdict(results)
    lines = demo_mobile.report_lines(results, judged)
    assert lines[-1] == "verdict: shown: " + judged[1]
    assert lines[2].split()[:3] == ["compliant", "0.200", "N"]
    record = json.loads(json.dumps(demo_mobile.summary_record(results, judged)))
    assert record["shown"] is True and record["verdict"] == judged[1]
    assert [r["force_rms"] for r in record["runs"]] == pytest.approx([0.2, 0.8, 3.0])


def test_the_stiff_run_is_the_stiffest_multiple_the_controller_accepts():
    designed = np.diag([175.0, 350.0, 22.6])
    scale = demo_mobile.stiffest_scale(designed, CONFIG, ENVELOPE)
    assert check_stiffness_request(scale * designed, CONFIG, envelope=ENVELOPE).ok
    assert not check_stiffness_request(1.02 * scale * designed, CONFIG, envelope=ENVELOPE).ok  # 1 % backed off
    assert scale > 2.0  # the springs allow several times the designed K: the stiff run is really stiffer


def test_the_object_offset_is_the_base_error_seen_from_the_arm():
    """After the ramp, at tau with every sine at zero, the object appears at e^-1 (fixture): the static
    error E rotated back by -phi."""
    t_entry = 100.0
    tau = 20.0  # 0.2, 0.3 and 0.25 Hz are all whole periods at 20 s
    ex, ey, phi = demo_mobile.BASE_ERROR["base_error.pose"]
    home = CONFIG.geometry.home_pose
    offset = demo_mobile.object_offset_series(np.array([t_entry, t_entry + tau]), t_entry)
    np.testing.assert_allclose(offset[0], 0.0, atol=1e-12)  # at the grasp: where it was grasped
    qx, qy = home[0] - ex, home[1] - ey
    expected = [math.cos(phi) * qx + math.sin(phi) * qy - home[0], -math.sin(phi) * qx + math.cos(phi) * qy - home[1], -phi]
    np.testing.assert_allclose(offset[1], expected, atol=1e-9)


def test_a_too_short_duration_is_one_line_and_exit_2(capsys):
    assert demo_mobile.main(["--duration", "0.5"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--duration 0.5 s is too short" in err


@pytest.mark.integration
def test_the_shortened_scenario_shows_the_compliant_arm_holding_the_grasp_best(ros_domain, tmp_path):
    """make demo-mobile with 4 s of base motion per run, against the real limb_driver and controller."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    summary = tmp_path / "summary.json"
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "demo_mobile.py"), "--duration", "4",
                           "--out", str(tmp_path), "--summary", str(summary)],
                          capture_output=True, text=True, timeout=240, env=env)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    record = json.loads(summary.read_text())
    assert record["shown"], record["verdict"]
    assert "verdict: shown: " + record["verdict"] in done.stdout
    assert (tmp_path / "mobile_base.png").stat().st_size > 10_000
    compliant, stiff, still = record["runs"]
    # the base error reaches the object: up to |E| + |A| in the plane, ramped in over 2 s
    assert 3.0 < compliant["base_max_mm"] < 1e3 * math.hypot(0.008, 0.006) + 0.5
    # and the grasp force error is what K does to that offset (eq 33), within 20 % (0.4-6 % measured), each arm
    for run in (compliant, stiff, still):
        assert run["force_rms"] == pytest.approx(run["predicted_force_rms"], rel=0.2), run
