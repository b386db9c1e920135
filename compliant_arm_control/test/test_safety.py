"""Safety functions of the controller, one behaviour each."""

import math

import numpy as np
import pytest

from compliant_arm_control.safety import (
    InvalidLimbState,
    blend_setpoints,
    clamp_to_stroke,
    is_near_singular,
    is_out_of_order,
    is_stale,
    limit_speed,
    measured_actuator_positions,
    ordered_limb_state,
    raises_stiffness,
)
from compliant_arm_control.stiffness import limb_forces

NAMES = ["limb_1", "limb_2", "limb_3"]


def test_limb_state_in_order_passes_through():
    l, F = ordered_limb_state(NAMES, [0.5, 0.7, 0.51], [1.0, -2.0, 3.0])
    assert l == (0.5, 0.7, 0.51) and F == (1.0, -2.0, 3.0)


def test_limb_state_in_another_order_is_reordered_by_name():
    l, F = ordered_limb_state(["limb_3", "limb_1", "limb_2"], [0.3, 0.1, 0.2], [3.0, 1.0, 2.0])
    assert l == (0.1, 0.2, 0.3) and F == (1.0, 2.0, 3.0)


@pytest.mark.parametrize(
    "names, position, effort, kind",
    [
        (NAMES[:2], [0.5, 0.7], [0.0, 0.0], "names"),
        ([], [], [], "names"),
        (["limb_1", "limb_2", "limb_4"], [0.5, 0.7, 0.5], [0.0] * 3, "names"),
        (["limb_1", "limb_1", "limb_2"], [0.5, 0.7, 0.5], [0.0] * 3, "names"),
        (NAMES, [0.5, 0.7], [0.0] * 3, "size"),
        (NAMES, [0.5, 0.7, 0.5], [], "size"),
        (NAMES, [0.5, math.nan, 0.5], [0.0] * 3, "not_finite"),
        (NAMES, [0.5, 0.7, 0.5], [0.0, math.inf, 0.0], "not_finite"),
        (NAMES, [0.5, -0.7, 0.5], [0.0] * 3, "implausible"),
        (NAMES, [0.5, 0.7, 0.5], [0.0, 1e7, 0.0], "implausible"),
    ],
)
def test_malformed_limb_states_are_rejected_with_their_kind(names, position, effort, kind):
    with pytest.raises(InvalidLimbState) as err:
        ordered_limb_state(names, position, effort, max_force=2000.0)
    assert err.value.kind == kind
    assert str(err.value)


def test_out_of_order_is_an_older_stamp_than_the_last_accepted():
    assert not is_out_of_order(5, None)
    assert not is_out_of_order(5, 5)
    assert is_out_of_order(4, 5)


def test_stale_after_the_timeout_or_before_any_input():
    assert is_stale(None, 0.0, 0.1)
    assert not is_stale(1.0, 1.1, 0.1 + 1e-12)
    assert is_stale(1.0, 1.2, 0.1)


def test_measured_actuator_position_inverts_eq_23():
    l, r = np.array([0.51, 0.72, 0.5]), np.array([0.01, -0.02, 0.003])
    k, d = np.array([1751.0, 1751.0, 1751.0]), np.array([0.508, 0.718, 0.508])
    F = limb_forces(l, r, k, d)
    np.testing.assert_allclose(measured_actuator_positions(l, F, k, d), r, atol=1e-15)


def test_clamp_to_stroke_limits_and_flags():
    out, hit = clamp_to_stroke([0.06, -0.01, -0.07], -0.05, 0.05)
    assert out == [0.05, -0.01, -0.05] and hit == [True, False, True]


def test_limit_speed_moves_at_most_one_step_and_flags():
    out, hit = limit_speed([0.01, -0.0003, 0.0001], [0.0, 0.0, 0.0], 2.5e-4)
    assert out == [2.5e-4, -2.5e-4, 0.0001] and hit == [True, True, False]


def test_blend_goes_from_start_to_law():
    assert blend_setpoints([0.0, 1.0, 2.0], [1.0, 1.0, 0.0], 0.0) == [0.0, 1.0, 2.0]
    assert blend_setpoints([0.0, 1.0, 2.0], [1.0, 1.0, 0.0], 0.25) == [0.25, 1.0, 1.5]
    assert blend_setpoints([0.0, 1.0, 2.0], [1.0, 1.0, 0.0], 3.0) == [1.0, 1.0, 0.0]


def test_raises_stiffness_when_any_direction_gets_stiffer():
    K = np.diag([100.0, 200.0, 10.0])
    assert not raises_stiffness(0.5 * K, K)
    assert not raises_stiffness(K, K)
    assert raises_stiffness(K + np.diag([0.0, 0.0, 1.0]), K)
    # softer on the diagonal but with new coupling: stiffer along (1, 1, 0)/sqrt(2)
    coupled = np.array([[90.0, 60.0, 0.0], [60.0, 190.0, 0.0], [0.0, 0.0, 10.0]])
    assert raises_stiffness(coupled, K)


def test_near_singular_above_the_limit_and_for_nan():
    assert not is_near_singular(5.0, 100.0)
    assert is_near_singular(101.0, 100.0)
    assert is_near_singular(math.nan, 100.0)
    assert is_near_singular(math.inf, 100.0)
