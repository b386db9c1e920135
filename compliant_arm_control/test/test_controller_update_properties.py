"""Property test of the controller core's update path, in process (thousands of updates, fast).

Sequences of hostile updates — wrong lengths and types, NaN, +-inf, 1e308, 0, negative, values at and
past every range of controller_parameters, impossible and singular poses — interleaved with mode
switches, valid updates and limb states. Whatever comes: request_update returns (never raises, no
internal error), every refusal gives a reason naming what is wrong, and a refusal leaves the core's
state bit-identical (its loop then gives the same setpoints as before the refused update).
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.controller_parameters import CONTROL_MODES, STIFFNESS_CONTROLLER_PARAMETERS
from compliant_arm_control.kinematics import inverse_kinematics

CONFIG = ArmConfig.default()
SPECS = {s.name: s for s in STIFFNESS_CONTROLLER_PARAMETERS}
HOME = [float(v) for v in CONFIG.geometry.home_pose]
K_TABLE1 = [175.0, 0.0, 0.0, 0.0, 350.0, 0.0, 0.0, 0.0, 22.6]
NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, -1.0, 1e-300, 5e-324, 1e12]
POSES = [[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.254, 0.508, 3.0], [0.254, -0.508, 0.0], [0.508, 0.0, 0.0],
         [0.26, 0.51, 0.02], HOME, [0.254, 0.508, 2 * math.pi], [-0.254, 0.0, math.pi]]


def edges(spec) -> list[float]:
    """Values at and just past each end of a spec's range."""
    out = []
    for bound in (spec.min_value, spec.max_value):
        if bound is not None:
            out += [float(bound), math.nextafter(float(bound), -math.inf), math.nextafter(float(bound), math.inf),
                    bound * 1.01 if bound else 0.01, bound * 0.99 if bound else -0.01]
    return out


def numbers(spec):
    return st.one_of(st.sampled_from(NASTY + edges(spec)), st.floats(allow_nan=True, allow_infinity=True),
                     st.integers(-10**30, 10**30))


def values_for(name: str):
    spec = SPECS[name]
    junk = st.one_of(st.none(), st.booleans(), st.text(max_size=5), st.binary(max_size=9),
                     st.dictionaries(st.text(max_size=2), st.integers(), max_size=2), st.lists(st.text(max_size=2), max_size=3))
    if spec.type == "string":
        return st.one_of(st.sampled_from(list(CONTROL_MODES) + ["", "stiffest", "PASSIVE", " force"]), junk, numbers(spec))
    if spec.type == "double":
        return st.one_of(numbers(spec), junk)
    length = spec.length or 3
    near_valid = {"cartesian_stiffness": K_TABLE1, "home_pose": HOME}.get(name, [0.0] * length)
    arrays = st.one_of(
        st.lists(numbers(spec), min_size=0, max_size=length + 2),
        st.tuples(st.integers(0, length - 1), st.sampled_from(NASTY + edges(spec))).map(
            lambda iv: [iv[1] if i == iv[0] else v for i, v in enumerate(near_valid)]),
        st.lists(st.floats(-2.0, 2.0), min_size=length, max_size=length),
    )
    if name == "home_pose":
        arrays = st.one_of(arrays, st.sampled_from(POSES),
                           st.tuples(st.floats(-0.02, 0.02), st.floats(-0.02, 0.02), st.floats(-0.3, 0.3)).map(
                               lambda d: [HOME[0] + d[0], HOME[1] + d[1], HOME[2] + d[2]]))
    if name == "cartesian_stiffness":
        arrays = st.one_of(arrays, st.floats(0.1, 40.0).map(lambda s: [s * v for v in K_TABLE1]))
    return st.one_of(arrays, junk, st.builds(np.array, arrays))


NAMES = sorted(SPECS) + ["stifness"]
updates = st.one_of(
    st.sampled_from(list(CONTROL_MODES)).map(lambda m: {"mode": m}),
    st.sampled_from(NAMES[:-1]).flatmap(lambda n: values_for(n).map(lambda v: {n: v})),
    st.dictionaries(st.sampled_from(NAMES), st.just(0.5), min_size=1, max_size=2).flatmap(
        lambda d: st.fixed_dictionaries({n: values_for(n) if n in SPECS else st.just(1.0) for n in d})),
)


def fingerprint(core) -> str:
    """The core's parameter state, exactly: what a refusal must leave alone."""
    return repr((core.params, core._mode, core._home_lengths, core._joint_preload, core._limb_k,
                 core._ramp_time, core._timeout, sorted(core._ramp.__dict__.items(), key=lambda kv: kv[0]),
                 core._blend_from, core._blend_t0, core._t, core.snapshot(1.0)))


def actionable(reason: str, names) -> bool:
    """Names what is wrong: a parameter it concerns, or the K / limb / pose it would need, and a value."""
    concerned = any(n in reason for n in names) or any(w in reason for w in ("K", "limb", "pose", "arm"))
    return bool(reason.strip()) and concerned and "Traceback" not in reason


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(st.tuples(updates, st.integers(0, 3)), min_size=1, max_size=12))
def test_any_update_sequence_is_answered_and_a_refusal_changes_nothing(sequence):
    core = StiffnessControllerCore(CONFIG, {"stiffness_ramp_time": 0.01})
    l = [float(v) for v in inverse_kinematics(CONFIG.geometry, [0.256, 0.507, 0.01])]
    n = 0
    for changes, samples in sequence:
        for _ in range(samples):  # the loop runs between updates (the pose it validates at)
            core.step(l, [0.0, 0.0, 0.0], n * 1_000_000, n * 1e-3)
            n += 1
        before = fingerprint(core)
        result = core.request_update(changes, n * 1e-3)
        assert not result.internal_error, (changes, result.reason)
        if not result.successful:
            assert actionable(result.reason, changes), (changes, result.reason)
            assert fingerprint(core) == before, changes
    assert core.step(l, [0.0, 0.0, 0.0], n * 1_000_000, n * 1e-3) is not None
