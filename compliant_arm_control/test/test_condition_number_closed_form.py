"""transmission.condition_number_of_rows (plain floats, the status's cond(B) at 50 Hz) against the SVD's
condition_number: the same number to 1e-7 wherever it gives its own, the SVD's above
CLOSED_FORM_MAX_CONDITION, on random matrices of any scale and on the arm's own poses."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.transmission import (
    CLOSED_FORM_MAX_CONDITION,
    condition_number,
    condition_number_of_rows,
    force_transmission_matrix,
)

entries = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
matrices = st.lists(entries, min_size=9, max_size=9).map(lambda v: [v[0:3], v[3:6], v[6:9]])


@settings(max_examples=2000, deadline=None)
@given(rows=matrices, scale=st.sampled_from([1e-6, 1e-2, 1.0, 1e4]))
def test_the_closed_form_is_the_svds_number(rows, scale):
    rows = [[scale * v for v in row] for row in rows]
    svd = condition_number(np.array(rows))
    closed = condition_number_of_rows(rows)
    if math.isinf(svd):
        assert math.isinf(closed) or closed > CLOSED_FORM_MAX_CONDITION
    elif svd <= 0.5 * CLOSED_FORM_MAX_CONDITION:
        assert closed == pytest.approx(svd, rel=1e-7)
    else:  # around and above the switch: the SVD's own value, or the closed form's within 1e-7
        assert closed == svd or closed == pytest.approx(svd, rel=1e-7)


@settings(max_examples=300, deadline=None)
@given(rows=matrices, column=st.integers(0, 2), mix=st.floats(-2.0, 2.0), eps=st.floats(0.0, 1e-9))
@example(rows=[[0.0, 1.0, 0.0], [1.492913190049765e-219, 0.0, 0.0], [0.0, 479.0, 0.0]], column=2,
         mix=3.2405829253137756e-08, eps=0.0)  # the closed form underflowed to cond 0 (found by hypothesis)
def test_near_singular_matrices_get_the_svds_number(rows, column, mix, eps):
    """A column made (nearly) a combination of the others: cond(B) huge, the SVD decides."""
    B = np.array(rows)
    others = [c for c in range(3) if c != column]
    B[:, column] = B[:, others[0]] + mix * B[:, others[1]] + eps * np.abs(B).max()
    svd = condition_number(B)
    closed = condition_number_of_rows(B.tolist())
    if svd > 0.5 * CLOSED_FORM_MAX_CONDITION:
        assert closed == svd or closed == pytest.approx(svd, rel=1e-7)


def test_the_arms_poses():
    geometry = ArmConfig.default().geometry
    rng = np.random.default_rng(1)
    home = np.array([0.254, 0.508, 0.0])
    for _ in range(500):
        pose = home + rng.uniform([-0.05, -0.05, -0.3], [0.05, 0.05, 0.3])
        B = force_transmission_matrix(geometry, pose)
        assert condition_number_of_rows(B.tolist()) == pytest.approx(condition_number(B), rel=1e-7)


def test_non_finite_and_singular_input():
    singular = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]
    assert condition_number_of_rows(singular) == condition_number(np.array(singular)) > 1e15
    assert math.isinf(condition_number_of_rows([[math.nan, 0, 0], [0, 1, 0], [0, 0, 1]]))
    assert condition_number_of_rows([[2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0]]) == 1.0
