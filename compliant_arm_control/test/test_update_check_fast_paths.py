"""The plain-float fast paths of an update's checks (a stiffness_command's K per message) against the general
code they stand in for: the same verdicts, the same refusal texts, the same rows and committed state, bit for
bit (repr keeps every bit of a float). Each fast path either decides exactly as the general code or hands the
value to it.
"""

import math

import hypothesis.strategies as st
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from compliant_arm_control import controller_parameters, matrix3, stiffness, stiffness_ramp
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.controller_parameters import STIFFNESS_CONTROLLER_PARAMETERS, check_value
from compliant_arm_control.update_checks import _plain_number, plain_value

CONFIG = ArmConfig.default()
PASSIVE = default_parameters(CONFIG)["cartesian_stiffness"]
ARRAY_SPECS = [s for s in STIFFNESS_CONTROLLER_PARAMETERS if s.type == "double_array"]

any_float = st.floats(allow_nan=True, allow_infinity=True)
scaled = st.floats(-1e4, 1e4) | st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e308, -1e308, 1e9, -1e9,
                                                  math.inf, -math.inf, math.nan])


def _near_passive(scale: float, coupling: float, skew: float, index: int) -> list[float]:
    """A K near the passive one: scaled, its coupling scaled, one entry nudged (asymmetric when skew != 0)."""
    K = [scale * v * (1.0 if i in (0, 4, 8) else coupling) for i, v in enumerate(PASSIVE)]
    K[index] *= 1.0 + skew
    return K


stiffness_values = (
    st.builds(_near_passive, st.floats(0.05, 0.95), st.floats(0.0, 1.0), st.just(0.0), st.just(0))  # accepted
    | st.builds(_near_passive, st.floats(-0.2, 1.5), st.floats(-2.0, 2.0),
              st.sampled_from([0.0, 0.0, 1e-7, -1e-7, 1e-5, 0.5]), st.integers(0, 8))
    | st.lists(scaled, min_size=9, max_size=9)
    | st.lists(any_float, min_size=0, max_size=10)
)


def _general_own_checks(K, tolerance):
    rows, reason = stiffness._stiffness_rows(K, tolerance)
    reason = reason or stiffness._definiteness_reason(rows)
    return (None, reason) if reason else (rows, "")


@settings(max_examples=400, deadline=None)
@given(K=stiffness_values, tolerance=st.sampled_from([0.0, 1e-9, 1e-6, 1e-3, 0.1]))
def test_own_checks_of_plain_floats_are_the_general_ones(K, tolerance):
    assert repr(stiffness._own_checks(list(K), tolerance)) == repr(_general_own_checks(list(K), tolerance))
    fast = stiffness._plain_stiffness_rows(list(K), tolerance)
    if fast is not None:  # accepted by the fast path: exactly the general rows
        assert repr(fast) == repr(stiffness._stiffness_rows(list(K), tolerance)[0])


def _general_check_value(spec, value):
    saved = controller_parameters._plain_array_within
    controller_parameters._plain_array_within = lambda spec, values: False
    try:
        return check_value(spec, value)
    finally:
        controller_parameters._plain_array_within = saved


@settings(max_examples=400, deadline=None)
@given(spec=st.sampled_from(ARRAY_SPECS),
       value=st.lists(scaled | st.integers(-10, 10) | st.booleans(), min_size=0, max_size=10)
       | st.lists(st.floats(-2e9, 2e9), min_size=9, max_size=9))
def test_check_value_fast_path_is_the_general_check(spec, value):
    assert check_value(spec, list(value)) == _general_check_value(spec, list(value))
    if controller_parameters._plain_array_within(spec, list(value)):
        assert _general_check_value(spec, list(value)) is None


@settings(max_examples=200, deadline=None)
@given(value=st.lists(any_float | st.integers(-3, 3) | st.booleans(), max_size=10))
def test_plain_value_of_a_list_is_the_general_conversion(value):
    out = plain_value(value)
    expected = [_plain_number(v, False) for v in value]
    assert repr(out) == repr(expected) and [type(v) for v in out] == [type(v) for v in expected]
    assert out is not value  # a copy: the caller's list is never the parameter kept


@settings(max_examples=200, deadline=None)
@given(K=st.lists(any_float, min_size=9, max_size=9))
def test_ramp_rows_of_a_list_are_numpys(K):
    assert repr(stiffness_ramp._rows(list(K))) == repr(stiffness_ramp._rows(np.array(K)))


@settings(max_examples=200, deadline=None)
@given(a=st.lists(any_float, min_size=9, max_size=9))
def test_all_finite_is_the_generator(a):
    rows = (tuple(a[0:3]), tuple(a[3:6]), tuple(a[6:9]))
    assert matrix3.all_finite(rows) == all(math.isfinite(v) for row in rows for v in row)


def _general_paths(monkeypatch) -> None:
    """The core with its update checks' fast paths off (the ramp's and plain_value's are pinned above)."""
    monkeypatch.setattr(stiffness, "_plain_stiffness_rows", lambda K, tolerance: None)
    monkeypatch.setattr(controller_parameters, "_plain_array_within", lambda spec, values: False)
    monkeypatch.setattr(matrix3, "all_finite", lambda a: all(math.isfinite(v) for row in a for v in row))


def _run(updates, mode, two_stages):
    """Verdicts and the state after each update of a running core (a little off home, cycles between)."""
    stiffness._checked_plain_stiffness.cache_clear()
    core = StiffnessControllerCore(CONFIG, {"mode": mode})
    lengths = list(core._fk.lengths(0.256, 0.507, 0.01))
    out = []
    for n, K in enumerate(updates):
        core.step(lengths, [0.0, 0.0, 0.0], (n + 1) * 1_000_000, (n + 1) * 1e-3)
        changes = {"cartesian_stiffness": list(K)}
        verdicts = [core.prevalidate(changes)] if two_stages else []
        verdicts.append(core.request_update(changes, 0.0))
        out.append(repr((verdicts, core.params, core.snapshot(1.0), core._ramp.__dict__, core._damping.D)))
    return out


@pytest.mark.parametrize("mode", ["cartesian_stiffness", "force"])
@pytest.mark.parametrize("two_stages", [False, True])
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(updates=st.lists(stiffness_values, min_size=1, max_size=4))
def test_the_core_verdicts_and_state_are_the_general_codes(monkeypatch, mode, two_stages, updates):
    fast = _run(updates, mode, two_stages)
    with monkeypatch.context() as patch:
        _general_paths(patch)
        general = _run(updates, mode, two_stages)
    assert fast == general
