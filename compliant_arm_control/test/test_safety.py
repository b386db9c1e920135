"""Safety functions of the controller, one behaviour each."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.safety import (
    InvalidLimbState,
    blend_setpoints,
    check_implied_actuators,
    clamp_to_stroke,
    is_near_singular,
    is_out_of_order,
    is_stale,
    limit_speed,
    measured_actuator_positions,
    ordered_limb_state,
    plausible_actuator_range,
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


# Default arm: K_act = 1751 N/m, d = (a, a sqrt 2, a) with a = 0.508 m, stroke [-0.05, 0.05] m.
# Plain floats, as the controller node passes them (numpy would warn on inf - inf).
LIMBS = ArmConfig.default().limbs
K_DEFAULT = tuple(float(v) for v in LIMBS.spring_stiffness)
D_DEFAULT = tuple(float(v) for v in LIMBS.free_length)
R_RANGE = plausible_actuator_range(LIMBS.stroke_min, LIMBS.stroke_max)


def state_implying(r, F):
    """Limb lengths that, with forces F, imply actuator positions r on the default arm (by hand from eq 23)."""
    return [r[i] + D_DEFAULT[i] - F[i] / K_DEFAULT[i] for i in range(3)], list(F)


def test_plausible_range_is_the_stroke_widened_by_ten_percent_of_its_width():
    assert R_RANGE == pytest.approx((-0.06, 0.06), abs=1e-15)  # 0.1 m stroke -> 0.01 m each side
    assert plausible_actuator_range(0.0, 0.2) == pytest.approx((-0.02, 0.22), abs=1e-15)
    assert plausible_actuator_range(-0.05, 0.05, margin=0.0) == (-0.05, 0.05)


def test_implied_actuators_just_inside_the_margin_are_accepted():
    # r = (0.0599, -0.0599, 0.0) m from lengths alone, from forces alone, and from both
    check_implied_actuators(*state_implying([0.0599, -0.0599, 0.0], [0.0, 0.0, 0.0]), K_DEFAULT, D_DEFAULT, R_RANGE)
    check_implied_actuators([0.508, 0.508 * math.sqrt(2.0), 0.508], [0.0599 * 1751.0, -0.0599 * 1751.0, 0.0],
                            K_DEFAULT, D_DEFAULT, R_RANGE)
    check_implied_actuators(*state_implying([0.05, -0.05, 0.0599], [-300.0, 80.0, 12.0]), K_DEFAULT, D_DEFAULT, R_RANGE)


@pytest.mark.parametrize("limb", [0, 1, 2])
@pytest.mark.parametrize("r_bad", [0.0601, -0.0601, 0.2])
def test_implied_actuator_just_outside_the_margin_is_implausible_and_named(limb, r_bad):
    r = [0.0, 0.0, 0.0]
    r[limb] = r_bad
    l, F = state_implying(r, [10.0, -20.0, 5.0])
    with pytest.raises(InvalidLimbState) as err:
        check_implied_actuators(l, F, K_DEFAULT, D_DEFAULT, R_RANGE)
    assert err.value.kind == "implausible"
    assert f"limb {limb + 1}:" in str(err.value)


def test_force_sign_follows_eq_23_compression_positive():
    # eq 23 F = -K_act (l - r - d): limb 1 stretched 0.04 m past d. With F = +0.03 K_act the implied
    # r = 0.04 + 0.03 = 0.07 m (implausible); with F = -0.03 K_act, r = 0.01 m (fine). The opposite
    # sign convention would swap the two verdicts.
    l = [0.508 + 0.04, 0.508 * math.sqrt(2.0), 0.508]
    check_implied_actuators(l, [-0.03 * 1751.0, 0.0, 0.0], K_DEFAULT, D_DEFAULT, R_RANGE)
    with pytest.raises(InvalidLimbState, match="limb 1:"):
        check_implied_actuators(l, [0.03 * 1751.0, 0.0, 0.0], K_DEFAULT, D_DEFAULT, R_RANGE)


def test_each_limb_uses_its_own_free_length():
    # At home with no force limb 2 is 0.718 m long, r = 0; measured against limb 1's d it would be r = 0.21 m.
    home = [0.508, 0.508 * math.sqrt(2.0), 0.508]
    check_implied_actuators(home, [0.0, 0.0, 0.0], K_DEFAULT, D_DEFAULT, R_RANGE)
    with pytest.raises(InvalidLimbState, match="limb 2:"):
        check_implied_actuators(home, [0.0, 0.0, 0.0], K_DEFAULT, [0.508, 0.508, 0.508], R_RANGE)


def test_range_bounds_are_inclusive():
    l, F = [0.5625, 0.4375, 0.5], [0.0, 0.0, 0.0]  # exact binary fractions: r = (0.0625, -0.0625, 0) with d = 0.5
    check_implied_actuators(l, F, [1751.0] * 3, [0.5] * 3, (-0.0625, 0.0625))
    with pytest.raises(InvalidLimbState):
        check_implied_actuators(l, F, [1751.0] * 3, [0.5] * 3, (-0.0625, 0.0624))


@pytest.mark.parametrize(
    "l1, F1",
    [(math.nan, 0.0), (0.508, math.nan), (math.inf, 0.0), (-math.inf, 0.0), (0.508, math.inf), (0.508, -math.inf),
     (math.inf, -math.inf), (1e30, 0.0), (0.508, 1e30)],
)
def test_non_finite_or_absurd_states_imply_no_actuator_in_reach(l1, F1):
    # inf - inf gives NaN, which fails every comparison and must still be dropped.
    with pytest.raises(InvalidLimbState) as err:
        check_implied_actuators([l1, 0.508 * math.sqrt(2.0), 0.508], [F1, 0.0, 0.0], K_DEFAULT, D_DEFAULT, R_RANGE)
    assert err.value.kind == "implausible"
