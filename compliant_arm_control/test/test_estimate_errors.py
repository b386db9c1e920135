"""The online estimate's claimed standard errors against the spread of its estimates over disjoint windows.

A batch simulation of the live suite (the simulated operator moving the arm, the controller core holding
Table 1 experiment 2's K, no ROS): the stiffness estimator's fit over disjoint 4 s windows spaced as the
node's 10 Hz updates pick them, the published error built as the node builds it (estimate_spread). The
claimed error must be within a factor 2 either way of the spread of the estimates, for every entry of K.
The within-window Newey-West error alone is several times too small there (docs/estimate_errors.md), so
the same check fails without the scatter of recent windows.
"""

import numpy as np
import pytest

from compliant_arm_analysis.paper_table1 import TABLE1
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.estimate_spread import (
    SPREAD_WINDOWS,
    EstimateHistory,
    published_stderr,
)
from compliant_arm_control.online_estimator import fit_stiffness
from compliant_arm_control.pose_wrench import PoseWrenchEstimator
from compliant_arm_sim import batch
from compliant_arm_sim.environment import EnvironmentSettings
from compliant_arm_sim.simulator import Simulator

CONFIG = ArmConfig.default()
K2 = TABLE1[1].desired  # full K with x-y, x-theta and y-theta couplings
WINDOW = 4.0  # [s], the node's default window_s
SPACING = WINDOW + 0.1  # disjoint windows one 10 Hz update apart, as the node can pick them
SETTLE = 1.0  # [s] the operator's 0.5 s fade-in, and the controller's start
WINDOWS = 10  # disjoint windows judged
FACTOR = 2.0


@pytest.fixture(scope="module")
def operator_run():
    """t, X, W as stiffness_estimator computes them from limb_states, under the default operator motion."""
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": [float(v) for v in K2.ravel()]})
    measure = PoseWrenchEstimator(CONFIG)
    poses, wrenches = [], []

    def controller(lengths, velocities, forces, t):
        pose, wrench = measure.estimate(lengths, forces)
        poses.append(pose)
        wrenches.append(wrench)
        out = core.step(lengths, forces, int(round(t * 1e9)), t)
        return None if out is None else out.setpoints

    sim = Simulator(CONFIG, environment=EnvironmentSettings(mode="operator"))
    result = batch.run(sim, SETTLE + WINDOWS * SPACING, controller)
    return result.t, np.array(poses), np.array(wrenches)


@pytest.fixture(scope="module")
def window_fits(operator_run):
    """(fit, published stderr) of each disjoint window, the history built as the node builds it."""
    t, X, W = operator_run
    history = EstimateHistory()
    out = []
    for j in range(WINDOWS):
        end = SETTLE + (j + 1) * SPACING
        keep = (t >= end - WINDOW) & (t <= end)
        fit = fit_stiffness(t[keep], X[keep], W[keep], fit_damping=True)  # the node's defaults
        assert fit.valid, fit.message
        history.add(fit.t_start, fit.t_end, WINDOW, fit.stiffness)
        out.append((fit, published_stderr(fit.stderr, history.spread(fit.t_end, WINDOW))))
    return out


def _ratios(window_fits, which):
    """RMS claimed error over the windows with a full history / spread of all the windows' estimates."""
    spread = np.std([fit.stiffness for fit, _ in window_fits], axis=0, ddof=1)
    full = window_fits[SPREAD_WINDOWS - 1:]
    claimed = [fit.stderr if which == "within" else stderr for fit, stderr in full]
    return np.sqrt(np.mean(np.square(claimed), axis=0)) / spread


def test_claimed_errors_are_within_a_factor_two_of_the_spread_over_disjoint_windows(window_fits):
    ratio = _ratios(window_fits, "published")
    assert np.all((ratio > 1 / FACTOR) & (ratio < FACTOR)), np.round(ratio, 2)


def test_the_within_window_error_alone_is_too_small_for_the_operators_systematic_error(window_fits):
    """Why the scatter of recent windows is needed: the window-phase error is invisible inside a window."""
    ratio = _ratios(window_fits, "within")
    assert np.min(ratio) < 1 / FACTOR, np.round(ratio, 2)
    assert np.all(ratio < FACTOR), np.round(ratio, 2)  # never the one that claims too much


def test_estimates_are_the_commanded_stiffness_within_the_claimed_errors(window_fits):
    d = np.sqrt(np.diag(K2))
    for fit, stderr in window_fits:
        assert np.max(np.abs(fit.stiffness - K2) / np.outer(d, d)) < 0.01  # the estimate is good ...
        assert np.all(stderr >= fit.stderr) and np.all(np.isfinite(stderr))  # ... and never claims less


# ---- EstimateHistory: which estimates make the spread -------------------------------------------------

def _k(value: float) -> np.ndarray:
    return np.full((3, 3), value)


def test_spread_uses_the_newest_disjoint_windows_of_the_same_length():
    history = EstimateHistory(windows=3)
    for i in range(100):  # 10 Hz estimates of 4 s windows ending at 4.0, 4.1, ... 13.9 s
        end = 4.0 + 0.1 * i
        history.add(end - 4.0 + 0.001, end, 4.0, _k(end))
    picked = history.disjoint_estimates(13.9, 4.0)
    # 13.9 s, then the newest ending before its first sample at 9.901 s (9.9 s), then before 5.901 s
    np.testing.assert_allclose([k[0, 0] for k in picked], [13.9, 9.9, 5.9])
    np.testing.assert_allclose(history.spread(13.9, 4.0), _k(np.std([13.9, 9.9, 5.9], ddof=1)))
    history.add(10.0, 14.0, 4.0, _k(14.0))  # the next update: the picks move with it
    np.testing.assert_allclose([k[0, 0] for k in history.disjoint_estimates(14.0, 4.0)], [14.0, 9.9, 5.9])
    assert history.disjoint_estimates(13.9, 2.0) == []  # another window length: none of these


def test_spread_needs_two_windows_and_forgets_old_ones():
    history = EstimateHistory(windows=4)
    history.add(0.0, 4.0, 4.0, _k(1.0))
    assert history.spread(4.0, 4.0) is None
    history.add(4.1, 8.1, 4.0, _k(2.0))
    np.testing.assert_allclose(history.spread(8.1, 4.0), _k(np.std([1.0, 2.0], ddof=1)))
    history.add(60.0, 64.0, 4.0, _k(5.0))  # after a pause longer than (windows + 1) window lengths
    assert history.spread(64.0, 4.0) is None
    history.add(1.0, 5.0, 4.0, _k(9.0))  # the clock went back (a replay restarted): newer ones dropped
    assert len(history) == 2 and history.spread(5.0, 4.0) is None


def test_published_error_is_the_larger_of_the_two_entry_by_entry():
    within = np.array([[1.0, 5.0, 1.0]] * 3)
    np.testing.assert_array_equal(published_stderr(within, None), within)
    np.testing.assert_array_equal(published_stderr(within, _k(2.0)), np.array([[2.0, 5.0, 2.0]] * 3))


def test_fewer_than_two_windows_is_refused():
    with pytest.raises(ValueError, match="at least 2"):
        EstimateHistory(windows=1)
