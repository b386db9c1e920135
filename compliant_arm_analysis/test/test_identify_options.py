"""What identify's options do, checked on the sample bags in bags/ (recorded from the running suite):
--no-damping, --min-motion, --k-des and --frequency-response auto against the numbers the bag gives."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from compliant_arm_analysis.identify import main

BAGS = Path(__file__).resolve().parents[2] / "bags"
SLOW_BAG = BAGS / "table1_experiment_1"  # the operator moves the arm slowly: the damping term is small
SWEEP_BAG = BAGS / "sweep_limb_1_clamped"


def run_json(capsys, *args) -> tuple[int, dict | None, str]:
    code = main([*map(str, args), "--json"])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code == 0 else None), captured.err


@pytest.fixture(scope="module")
def damped_fit():
    """The default fit (with the damping term) of the slow-motion bag's only segment."""
    import contextlib
    import io

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(SLOW_BAG), "--json"])
    assert code == 0, err.getvalue()
    segments = json.loads(out.getvalue())["segments"]
    assert len(segments) == 1
    return segments[0]


def test_no_damping_leaves_damping_null_and_k_close_to_the_damped_fit(capsys, damped_fit):
    code, doc, err = run_json(capsys, SLOW_BAG, "--no-damping")
    assert code == 0, err
    (seg,) = doc["segments"]
    assert damped_fit["damping"] is not None and np.shape(damped_fit["damping"]) == (3, 3)
    assert seg.get("damping") is None
    k_free, k_damped = np.array(seg["stiffness"]), np.array(damped_fit["stiffness"])
    assert not np.array_equal(k_free, k_damped)  # the fit did change: a velocity term was dropped
    # slow motion: the diagonal agrees within 2 % and off-diagonals within 1 % of the largest entry
    np.testing.assert_allclose(np.diag(k_free), np.diag(k_damped), rtol=0.02)
    assert np.abs(k_free - k_damped).max() < 0.01 * np.abs(k_damped).max()
    # the samples and the segment are the same: only the model changed
    assert (seg["t_start"], seg["t_end"], seg["samples"]) == (
        damped_fit["t_start"], damped_fit["t_end"], damped_fit["samples"])


@pytest.mark.parametrize("thresholds, direction, axis", [
    (("1", "1e-9", "1e-9"), "x", 0),
    (("1e-9", "1", "1e-9"), "y", 1),
    (("1e-9", "1e-9", "10"), "θ", 2),
])
def test_min_motion_above_the_recorded_motion_refuses_the_segment_naming_the_direction(
        capsys, damped_fit, thresholds, direction, axis):
    code, doc, err = run_json(capsys, SLOW_BAG, "--min-motion", *thresholds)
    assert code == 2 and doc is None
    rms = damped_fit["excitation"]["rms"][axis]
    assert f"too little motion in {direction}: {rms:.3g}" in err, err
    assert f"need {thresholds[axis]}" in err
    assert err.count("\n") == 1  # one line


def test_min_motion_just_below_the_recorded_motion_accepts_the_segment(capsys, damped_fit):
    rms = damped_fit["excitation"]["rms"]
    below = [f"{0.99 * v:.6g}" for v in rms]
    code, doc, err = run_json(capsys, SLOW_BAG, "--min-motion", *below)
    assert code == 0, err
    (seg,) = doc["segments"]
    np.testing.assert_array_equal(seg["stiffness"], damped_fit["stiffness"])  # thresholds gate, not change
    above_x = [f"{1.01 * rms[0]:.6g}", *below[1:]]
    code, _, err = run_json(capsys, SLOW_BAG, "--min-motion", *above_x)
    assert code == 2 and "too little motion in x" in err


def test_frequency_response_auto_picks_the_swept_limb_and_equals_limb_1(capsys):
    code, auto, err = run_json(capsys, SWEEP_BAG, "--frequency-response", "auto")
    assert code == 0, err
    code, one, err = run_json(capsys, SWEEP_BAG, "--frequency-response", "1")
    assert code == 0, err
    assert auto["frequency_response"]["limb"] == 1
    assert auto["frequency_response"]["phase_crossover_hz"] == pytest.approx(24.0, abs=1.0)  # the paper's 24 Hz
    assert auto == one
    for other in ("2", "3"):
        code, _, err = run_json(capsys, SWEEP_BAG, "--frequency-response", other)
        assert code == 2 and "limb 1 is" in err, err


def test_k_des_sets_the_eq30_31_model_stiffness_and_leaves_the_measurement_alone(capsys, tmp_path):
    code, default, err = run_json(capsys, SWEEP_BAG, "--frequency-response", "1")
    assert code == 0, err
    code, given, err = run_json(capsys, SWEEP_BAG, "--frequency-response", "1", "--k-des", "350",
                                "--out", tmp_path / "report", "--no-html")
    assert code == 0, err
    fr0, fr1 = default["frequency_response"], given["frequency_response"]
    assert fr1["model"]["k_des"] == 350.0 and fr1["model"]["k_des_source"] == "argument"
    assert fr0["model"]["k_des"] != 350.0
    # K_des is a model input: the measured responses and bandwidths do not depend on it
    assert {k: v for k, v in fr0.items() if k != "model"} == {k: v for k, v in fr1.items() if k != "model"}
    # the servo model K2/(m2 s^2 + b2 s + K2) does not contain K_des either
    for key in ("natural_frequency_hz", "minus_3db_hz", "damping_ratio"):
        assert fr1["model"][key] == fr0["model"][key]
    assert (tmp_path / "report" / "model_fig11_12.png").stat().st_size > 0
