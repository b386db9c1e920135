"""The fits from one moments pass and one score pass (stiffness_least_squares) give what the original
formulation (three fits, two passes each; kept in identification_reference.py) gave, to 1e-9 relative, on
the sample bags and on synthetic autocorrelated data with and without the damping term."""
from __future__ import annotations

from pathlib import Path

import identification_reference as reference  # this folder is on pytest's pythonpath
import numpy as np
import pytest

from compliant_arm_analysis import identification
from compliant_arm_analysis.recording import find_segments, load_recording
from compliant_arm_control.arm_config import ArmConfig

BAGS = Path(__file__).resolve().parents[2] / "bags"
FIELDS = ("stiffness", "stderr", "stderr_iid", "offset_wrench", "offset_stderr", "damping", "damping_stderr",
          "reference_pose", "residual_rms")


def assert_same(new, old, where: str) -> None:
    for name in FIELDS:
        a, b = getattr(new, name), getattr(old, name)
        if b is None:
            assert a is None, f"{where}.{name}"
            continue
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * (np.max(np.abs(b)) or 1.0),
                                   err_msg=f"{where}.{name}")
    assert new.correlation_lag == old.correlation_lag and new.samples == old.samples
    assert new.effective_samples == pytest.approx(old.effective_samples, rel=1e-9)


def _segment_samples(bag: Path):
    config = ArmConfig.default()
    rec = load_recording(bag)
    cart = identification.cartesian_samples(config.geometry, rec.lengths, rec.forces, rec.rates)
    segment = find_segments(rec, 1.0)[0][0]
    m = segment.mask(rec.t) & cart.valid
    return cart.poses[m], cart.wrenches[m], cart.velocities[m]


@pytest.mark.parametrize("bag", ["table1_experiment_1", "table1_experiment_2", "table1_experiment_3"])
def test_a_sample_bag_identifies_as_before(bag):
    x, w, v = _segment_samples(BAGS / bag)
    new, old = identification.identify_stiffness(x, w, v), reference.identify_stiffness(x, w, v)
    assert_same(new.symmetric, old.symmetric, f"{bag} symmetric")
    assert_same(new.full, old.full, f"{bag} full")


@pytest.mark.parametrize("damping", [True, False])
def test_synthetic_autocorrelated_data_as_before(damping):
    rng = np.random.default_rng(8)
    n = 300_000  # more than the 200 000 stored batches: batches of 2 samples
    t = np.arange(n) / 1000.0
    x = np.column_stack([0.254 + 0.004 * np.sin(2.1 * t), 0.508 + 0.003 * np.sin(3.3 * t + 1),
                         0.02 * np.sin(1.3 * t + 2)])
    v = np.gradient(x, t, axis=0)
    k = np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [30.0, 106.0, 113.0]])
    noise = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 1e-3 + rng.normal(size=(n, 3)) * [0.05, 0.05, 0.005]
    w = (x - x.mean(axis=0)) @ k.T + v @ np.diag([9.0, 9.0, 0.4]).T + noise
    velocities = v if damping else None
    new = identification.identify_stiffness(x, w, velocities)
    old = reference.identify_stiffness(x, w, velocities)
    assert_same(new.symmetric, old.symmetric, "symmetric")
    assert_same(new.full, old.full, "full")
    fit_new = identification.fit_stiffness(x, w, velocities, symmetric=False)
    fit_old = reference.fit_stiffness(x, w, velocities, symmetric=False)
    assert_same(fit_new, fit_old, "fit_stiffness")
