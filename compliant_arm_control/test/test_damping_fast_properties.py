"""The controller thread's fast damping test (damping_fast) against check_damping_request (numpy): whenever
the fast test accepts, the full check accepts without a note and gives the same joint damping c, on random
D, K, equilibria, envelopes and preloads; it is not vacuous (it accepts up to the limit's edge); the lower-
left chain it tests stands for every checked frequency; the closed-form cond(B) test agrees with the SVD;
and the controller's damping verdict is cached on exactly its inputs (a changed one is re-checked)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from compliant_arm_control import matrix3
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.damping import check_damping_request
from compliant_arm_control.damping_channel import DampingChannel
from compliant_arm_control.damping_fast import FastDampingCheck, lower_left_chain
from compliant_arm_control.stiffness import check_stiffness_request, limb_forces_for_wrench
from compliant_arm_control.transmission import condition_number, force_transmission_matrix

CONFIG = ArmConfig.default()
HOME = [float(v) for v in CONFIG.geometry.home_pose]
PASSIVE = np.reshape(default_parameters(CONFIG)["cartesian_stiffness"], (3, 3))
K_EXP1 = np.diag([175.0, 350.0, 22.6])
D_SHAPE = np.diag([10.0, 10.0, 1.0])
FAST = FastDampingCheck(CONFIG)
ENVELOPE = (0.01, 0.01, 0.05)


def _full(D, K, pose, envelope=ENVELOPE, wrench=None, tolerance=1e-6):
    preload = None
    if wrench is not None:
        preload = limb_forces_for_wrench(force_transmission_matrix(CONFIG.geometry, pose), wrench)
    return check_damping_request(np.reshape(D, (3, 3)), CONFIG, np.reshape(K, (3, 3)), pose, envelope=envelope,
                                 preload=preload, symmetry_tolerance=tolerance)


def _fast(D, K, pose, envelope=ENVELOPE, wrench=None, tolerance=1e-6):
    return FAST.joint_damping_if_accepted(np.ravel(D).tolist(), np.ravel(K).tolist(), list(pose), envelope,
                                          None if wrench is None else list(wrench), tolerance)


def _assert_agrees(D, K, pose, envelope=ENVELOPE, wrench=None, tolerance=1e-6):
    fast = _fast(D, K, pose, envelope, wrench, tolerance)
    full = _full(D, K, pose, envelope, wrench, tolerance)
    if fast is not None:
        assert full.ok and full.notes == (), (full.reason, full.notes)
        scale = max(float(np.abs(full.joint_damping).max()), 1e-300)
        np.testing.assert_allclose(np.array(fast), full.joint_damping, rtol=1e-9, atol=1e-12 * scale)
    return fast, full


stiffness_scales = st.tuples(*[st.floats(0.05, 1.3)] * 3)
damping_values = st.tuples(st.floats(0.0, 40.0), st.floats(0.0, 40.0), st.floats(0.0, 4.0),
                           st.floats(-0.9, 0.9), st.floats(-0.9, 0.9), st.floats(-0.9, 0.9),
                           st.sampled_from([1e-6, 1e-3, 1.0, 3.0, 30.0]))
offsets = st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03), st.floats(-0.1, 0.1))


def _stiffness(scales, base):
    s = np.sqrt(np.asarray(scales))
    return s[:, None] * base * s[None, :]


def _damping(values):
    dx, dy, dt, cxy, cxt, cyt, scale = values
    d = np.sqrt([dx, dy, dt])
    corr = np.array([[1.0, cxy, cxt], [cxy, 1.0, cyt], [cxt, cyt, 1.0]])
    return scale * d[:, None] * corr * d[None, :]  # PSD only when corr is: both kinds are drawn


@settings(max_examples=300, deadline=None)
@given(scales=stiffness_scales, base=st.sampled_from([PASSIVE, K_EXP1]), values=damping_values, offset=offsets,
       envelope=st.sampled_from([ENVELOPE, (0.0, 0.0, 0.0), (0.03, 0.02, 0.2)]),
       wrench=st.one_of(st.none(), st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-2, 2))))
def test_whatever_the_fast_test_accepts_the_full_check_accepts_with_the_same_joint_damping(
        scales, base, values, offset, envelope, wrench):
    pose = [HOME[i] + offset[i] for i in range(3)]
    K = _stiffness(scales, base)
    assume(check_stiffness_request(K, CONFIG, pose, envelope=envelope).ok)  # the fast test's precondition
    _assert_agrees(_damping(values), K, pose, envelope, wrench)


@pytest.mark.parametrize("fraction, fast_accepts", [(0.0, True), (0.5, True), (0.999, True), (1.001, False),
                                                    (3.0, False)])
def test_the_fast_test_accepts_up_to_the_edge_of_the_limit_and_nothing_beyond(fraction, fast_accepts):
    limit = _full(D_SHAPE, K_EXP1, HOME).max_scale
    fast, full = _assert_agrees(fraction * limit * D_SHAPE, K_EXP1, HOME)
    assert (fast is not None) == fast_accepts and full.ok == (fraction < 1.0)


def test_the_fast_test_leaves_a_k_that_is_not_passive_everywhere_to_the_full_check():
    K = _stiffness((1.0, 1.0, 1.0), PASSIVE)
    K[0, 1] = K[1, 0] = K[0, 1] + 0.4 * np.sqrt(K[0, 0] * K[1, 1])  # coupling the springs alone cannot give
    full = _full(0.01 * D_SHAPE, K, HOME)
    if full.notes:
        assert _fast(0.01 * D_SHAPE, K, HOME) is None


@settings(max_examples=200, deadline=None)
@given(points=st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), min_size=1, max_size=40),
       a=st.floats(0.0, 10.0), b=st.floats(0.0, 10.0))
def test_the_lower_left_chain_has_the_least_of_every_nonnegative_combination(points, a, b):
    # u I + w k - c >= 0 is tested only on the chain: valid because it is monotone in u and w (k > 0), i.e.
    # every point is beaten by a chain vertex in every direction (a, b) >= 0
    chain = lower_left_chain(points)
    assert set(chain) <= set(points)
    least = min(a * u + b * w for u, w in points)
    assert min(a * u + b * w for u, w in chain) <= least + 1e-9 * (1.0 + abs(least))


@settings(max_examples=300, deadline=None)
@given(entries=st.lists(st.floats(-2.0, 2.0), min_size=9, max_size=9), limit=st.floats(1.0, 1e4))
def test_the_closed_form_condition_test_agrees_with_the_svd_whenever_it_answers(entries, limit):
    rows = (tuple(entries[0:3]), tuple(entries[3:6]), tuple(entries[6:9]))
    answer = matrix3.condition_within(rows, limit)
    if answer is not None:
        assert answer == (condition_number(np.array(rows)) <= limit)


def test_the_closed_form_condition_test_answers_at_the_arms_poses():
    B = force_transmission_matrix(CONFIG.geometry, HOME)
    cond = condition_number(B)
    assert matrix3.condition_within(tuple(map(tuple, B.tolist())), 1.01 * cond) is True
    assert matrix3.condition_within(tuple(map(tuple, B.tolist())), 0.99 * cond) is False


# ---- the controller's damping verdict, cached on exactly its inputs --------------------------------
def _candidate(**changes):
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": K_EXP1.ravel().tolist(),
                                            "cartesian_damping": (0.5 * D_SHAPE).ravel().tolist()})
    return dict(core.params, **changes)


@pytest.fixture
def counted_channel(monkeypatch):
    channel = DampingChannel(CONFIG)
    calls = []
    original = channel._verdict
    monkeypatch.setattr(channel, "_verdict", lambda *args: calls.append(1) or original(*args))
    return channel, calls


@pytest.mark.parametrize("name, value, mode", [
    ("cartesian_stiffness", (0.9 * K_EXP1).ravel().tolist(), "cartesian_stiffness"),
    ("cartesian_damping", (0.4 * D_SHAPE).ravel().tolist(), "cartesian_stiffness"),
    ("home_pose", [HOME[0] + 0.01, HOME[1], HOME[2]], "cartesian_stiffness"),
    ("stiffness_envelope", [0.02, 0.01, 0.05], "cartesian_stiffness"),
    ("symmetry_tolerance", 1e-3, "cartesian_stiffness"),
    ("preload_wrench", [5.0, 0.0, 0.0], "force"),
])
def test_a_changed_input_of_the_damping_verdict_is_checked_again(counted_channel, name, value, mode):
    channel, calls = counted_channel
    before = _candidate(mode=mode)
    assert channel.check(before, {name: before[name]}) == (True, "")
    assert channel.check(dict(before), {name: before[name]}) == (True, "") and len(calls) == 1  # same: cached
    after = dict(before, **{name: value})
    channel.check(after, {name: value})
    assert len(calls) == 2


def test_the_preload_wrench_is_no_input_of_the_verdict_outside_force_mode(counted_channel):
    channel, calls = counted_channel
    before = _candidate()
    channel.check(before, {"preload_wrench": before["preload_wrench"]})
    channel.check(dict(before, preload_wrench=[5.0, 0.0, 0.0]), {"preload_wrench": [5.0, 0.0, 0.0]})
    assert len(calls) == 1


def test_a_cached_refusal_is_refused_again_with_the_same_reason_and_its_own_wording(counted_channel):
    channel, calls = counted_channel
    bad = _candidate(cartesian_damping=(30.0 * D_SHAPE).ravel().tolist())
    first = channel.check(bad, {"cartesian_damping": bad["cartesian_damping"]})
    again = channel.check(bad, {"home_pose": bad["home_pose"]})
    assert not first[0] and not again[0] and len(calls) == 1
    assert again[1].endswith(first[1][len("cartesian_damping: "):])
    assert again[1].startswith("home_pose: with the cartesian_damping in force, cartesian_damping: ")
