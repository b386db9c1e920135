"""The driver's 1 kHz input checks: the fast paths (limb order, three finite numbers) decide exactly as the
general checks do, on any input."""
import math
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_sim.driver_core import LIMB_NAMES, in_stroke_setpoints, parse_setpoints
from compliant_arm_sim.simulator import Simulator, _checked_triple, _triple

STROKE = (-0.02, 0.02)
values = st.one_of(st.floats(-0.05, 0.05), st.sampled_from([math.nan, math.inf, -math.inf, 0.02, -0.02]))


@settings(max_examples=500, deadline=None)
@given(st.tuples(values, values, values))
def test_setpoints_in_limb_order_decide_as_in_any_other_order(positions):
    fast = parse_setpoints(LIMB_NAMES, positions, *STROKE)
    general = parse_setpoints(LIMB_NAMES[::-1], positions[::-1], *STROKE)  # not the fast path's order
    assert fast.setpoints == general.setpoints
    assert fast.clamped == general.clamped
    if fast.accepted:  # (a refusal names the first bad value in message order)
        assert fast.reason == general.reason
    else:
        assert "must be a finite number of metres" in fast.reason


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(st.floats(), st.integers(-10, 10), st.text(max_size=3)), max_size=4))
def test_triple_returns_or_refuses_as_the_checked_version(items):
    try:
        expected = _checked_triple(items, "wrench")
    except ValueError as exc:
        with pytest.raises(ValueError, match="^" + re.escape(str(exc)) + "$"):
            _triple(items, "wrench")
    else:
        assert _triple(items, "wrench") == expected


def test_simulator_refuses_a_bad_setpoint_and_keeps_the_last():
    sim = Simulator()
    sim.set_actuator_setpoints((0.001, 0.002, 0.003))
    with pytest.raises(ValueError, match=r"actuator setpoints\[1\] = nan is not finite"):
        sim.set_actuator_setpoints((0.0, math.nan, 0.0))
    assert sim.actuator_setpoints == (0.001, 0.002, 0.003)


@settings(max_examples=500, deadline=None)
@given(st.one_of(st.just(LIMB_NAMES), st.permutations(LIMB_NAMES).map(tuple)),
       st.lists(values, min_size=2, max_size=4))
def test_in_stroke_setpoints_are_the_accepted_unclamped_ones(names, positions):
    """The driver's every-cycle path applies exactly what parse_setpoints accepts without clamping, in
    limb order; everything else is left to parse_setpoints."""
    fast = in_stroke_setpoints(names, positions, *STROKE)
    decision = parse_setpoints(names, positions, *STROKE)
    if fast is not None:
        assert decision.accepted and decision.setpoints == fast and decision.clamped == (False, False, False)
        assert all(type(v) is float for v in fast)
        sim, general = Simulator(), Simulator()
        assert sim.set_checked_setpoints(fast) == general.set_actuator_setpoints(decision.setpoints)
        assert sim.servos.setpoints == general.servos.setpoints
    else:
        assert tuple(names) != LIMB_NAMES or len(positions) != 3 or not decision.accepted or any(decision.clamped)


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)),
       st.floats(0.0, 0.03))
def test_checked_setpoints_hold_what_the_general_setter_holds(setpoints, servo_limit):
    """set_checked_setpoints against set_actuator_setpoints on finite floats, with a servo stroke that may be
    narrower than the driver's (then the servos clamp, as the general setter does)."""
    sim, general = Simulator(), Simulator()
    for s in (sim, general):
        s.servos.stroke_min, s.servos.stroke_max = -servo_limit, servo_limit
    assert sim.set_checked_setpoints(setpoints) == general.set_actuator_setpoints(setpoints)
    assert sim.servos.setpoints == general.servos.setpoints
    for _ in range(3):
        assert sim.step() == general.step()
