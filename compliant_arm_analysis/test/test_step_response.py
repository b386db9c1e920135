"""The demo's damping experiment, analysis core: steps found in a held wrench stream, responses cut and
referenced, overshoot against the analytic mass-spring-damper step response."""

import math

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from compliant_arm_analysis.step_response import (
    WrenchStep,
    plot_step_responses,
    step_metrics,
    step_response,
    value_at,
    wrench_steps,
)

M, K = 2.39, 175.0  # the arm's x mass at home [kg] and Table 1 experiment 1's Kxx [N/m]


def analytic_step(t, zeta, force=1.0):
    """x(t) of M x'' + D x' + K x = F from rest, D = 2 zeta sqrt(K M), zeta < 1."""
    wn = math.sqrt(K / M)
    wd = wn * math.sqrt(1.0 - zeta**2)
    return force / K * (1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))


def test_steps_of_a_held_wrench_stream_are_its_changes():
    t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    w = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0.5, 0], [0, 0.5, 0], [0, 0.5, 0]], float)
    assert wrench_steps(t, w, 0) == [WrenchStep(0.5, 0, 0.0, 1.0), WrenchStep(2.0, 0, 1.0, 0.0)]
    assert wrench_steps(t, w, 1) == [WrenchStep(1.5, 1, 0.0, 0.5)]
    assert wrench_steps(t, w, 2) == []
    assert wrench_steps([0.0], np.array([[2.0, 0, 0]]), 0) == [WrenchStep(0.0, 0, 0.0, 2.0)]  # from zero


def test_value_at_is_the_last_recorded_at_or_before():
    times, values = [1.0, 2.0, 3.0], np.array([[0.0], [10.0], [20.0]])
    assert value_at(times, values, 0.5) is None
    assert value_at(times, values, 2.0)[0] == 10.0 and value_at(times, values, 2.9)[0] == 10.0
    assert value_at(times, values, 9.0)[0] == 20.0


def test_step_response_is_the_pose_less_the_mean_before_the_step_in_the_window():
    t = np.arange(0.0, 3.0, 0.01)
    poses = np.column_stack([np.where(t < 1.0, 0.25, 0.26), np.full_like(t, 0.5), np.zeros_like(t)])
    rel, d = step_response(t, poses, 1.0, 1.5)
    assert rel[0] == pytest.approx(0.0, abs=1e-9) and rel[-1] == pytest.approx(1.49, abs=1e-9)
    np.testing.assert_allclose(d[:, 0], 0.01, atol=1e-12)
    np.testing.assert_allclose(d[:, 1:], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="before"):
        step_response(t, poses, 0.0, 1.0)
    with pytest.raises(ValueError, match="after"):
        step_response(t, poses, 3.1, 1.0)


@pytest.mark.parametrize("zeta", [0.05, 0.16, 0.3, 0.5])
def test_overshoot_of_the_analytic_response_is_exp_of_minus_pi_zeta_over_sqrt(zeta):
    t = np.arange(0.0, 12.0, 0.001)  # long enough for the tail to sit at F/K
    m = step_metrics(t, analytic_step(t, zeta))
    expected = math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert m.final == pytest.approx(1.0 / K, rel=0.01)
    assert m.overshoot == pytest.approx(expected, rel=0.02, abs=2e-3)
    assert m.peak_time == pytest.approx(math.pi / (math.sqrt(K / M) * math.sqrt(1 - zeta**2)), rel=0.01)


def test_a_negative_step_measures_the_same_overshoot():
    t = np.arange(0.0, 12.0, 0.001)
    up, down = step_metrics(t, analytic_step(t, 0.2)), step_metrics(t, -analytic_step(t, 0.2))
    assert down.overshoot == pytest.approx(up.overshoot) and down.final == pytest.approx(-up.final)


def test_metrics_refuse_what_is_no_step():
    with pytest.raises(ValueError, match="no step"):
        step_metrics(np.arange(10.0), np.zeros(10))
    with pytest.raises(ValueError, match="at least 4"):
        step_metrics([0.0, 1.0], [0.0, 1.0])


def test_the_plot_draws_every_curve(tmp_path):
    t = np.arange(0.0, 2.0, 0.01)
    curves = {f"zeta {z}": (t, np.column_stack([analytic_step(t, z), 0 * t, 0 * t])) for z in (0.1, 0.3)}
    path = plot_step_responses(tmp_path / "step.png", curves, 0, "x step")
    assert path.stat().st_size > 10_000
