"""The controller's cartesian_damping / damping_ratio: K-only cycles unchanged, the term, refusals, ramps."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control import impedance
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.damping import damping_from_ratio, effective_mass, joint_damping
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.transmission import force_transmission_matrix

CONFIG = ArmConfig.default()
HOME = CONFIG.geometry.home_pose
B_HOME = force_transmission_matrix(CONFIG.geometry, HOME)
L_HOME = np.array(inverse_kinematics(CONFIG.geometry, HOME))
K_ACT = CONFIG.limbs.spring_stiffness
K_EXP1 = np.diag([175.0, 350.0, 22.6])
D_OK = np.diag([10.0, 10.0, 1.0])  # within the limit at exp 1 (largest scale about 1.05)
T = 1e-3
RATES = B_HOME.T @ np.array([0.02, -0.01, 0.05])  # limb rates l' = B^T X' of a steady twist


def core_with(**params):
    params.setdefault("cartesian_stiffness", K_EXP1.ravel().tolist())
    return StiffnessControllerCore(CONFIG, params)


def drive(core, samples, start=0):
    """Feed a steady twist through home (zero force); the setpoints of each sample."""
    out = []
    for k in range(start, start + samples):
        lengths = (L_HOME + RATES * (k - 300) * T).tolist()
        result = core.step(lengths, [0.0, 0.0, 0.0], k * 1_000_000, k * T)
        out.append(tuple(result.setpoints))
    return np.array(out)


def test_k_only_cycles_run_no_damping_code_and_equal_the_explicit_zero_damping(monkeypatch):
    def forbidden(*args):
        raise AssertionError("the damping term ran in a K-only cycle")

    monkeypatch.setattr(impedance.DampingTerm, "update", forbidden)
    plain = drive(core_with(), 600)
    explicit = drive(core_with(cartesian_damping=[0.0] * 9, damping_ratio=[-1.0] * 3), 600)
    np.testing.assert_array_equal(plain, explicit)


def test_damping_shifts_the_setpoints_by_the_joint_damping_force_over_k_act():
    plain = drive(core_with(stiffness_ramp_time=0.0), 600)
    damped = drive(core_with(stiffness_ramp_time=0.0, cartesian_damping=D_OK.ravel().tolist()), 600)
    expected = -(joint_damping(B_HOME, D_OK) @ RATES) / K_ACT  # eq 47 with f_des gaining -c l'
    np.testing.assert_allclose(damped[-1] - plain[-1], expected, rtol=1e-6)


def test_damping_is_ramped_like_k_and_back_to_zero_is_k_only_again_bit_for_bit():
    plain, damped = core_with(stiffness_ramp_time=0.2), core_with(stiffness_ramp_time=0.2)
    drive(plain, 400)
    drive(damped, 400)
    assert damped.request_update({"cartesian_damping": D_OK.ravel().tolist()}, 400 * T).successful
    expected = -(joint_damping(B_HOME, D_OK) @ RATES) / K_ACT
    a, b = drive(plain, 100, 400), drive(damped, 100, 400)  # half way through the 0.2 s ramp
    np.testing.assert_allclose(b[-1] - a[-1], expected * 99 / 200, rtol=0.02)  # (the filter already settled)
    assert damped.request_update({"cartesian_damping": [0.0] * 9}, 500 * T).successful
    a, b = drive(plain, 400, 500), drive(damped, 400, 500)
    assert not damped._damping.active
    np.testing.assert_array_equal(a[-100:], b[-100:])


def test_damping_ratio_gives_d_from_the_effective_mass_and_follows_k():
    core = core_with(damping_ratio=[0.2, 0.2, 0.2])
    M = effective_mass(CONFIG, HOME)
    np.testing.assert_allclose(core._damping.D, damping_from_ratio([0.2] * 3, K_EXP1, M), rtol=1e-12)
    K2 = np.diag([150.0, 300.0, 20.0])
    assert core.request_update({"cartesian_stiffness": K2.ravel().tolist()}, 0.0).successful
    np.testing.assert_allclose(core._damping.D, damping_from_ratio([0.2] * 3, K2, M), rtol=1e-12)


@pytest.mark.parametrize(("changes", "words"), [
    ({"cartesian_damping": [30.0, 0, 0, 0, 60.0, 0, 0, 0, 2.0]}, "cartesian_damping: limb 2 would need"),
    ({"damping_ratio": [0.7, 0.7, 0.7], "cartesian_damping": [0.0] * 9}, "damping_ratio: limb 2 would need"),
    ({"damping_ratio": [0.7, 0.7, 0.7]}, "both set"),
    ({"damping_ratio": [0.2, 0.2, 0.2], "cartesian_damping": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]}, "both set"),
    ({"damping_ratio": [0.2, -1.0, 0.2]}, "mixes set"),
    ({"cartesian_damping": [1.0, 2.0, 0, 2.0, 1.0, 0, 0, 0, 1.0]}, "not positive semi-definite"),
    ({"cartesian_damping": [1.0, 0.5, 0, 0, 1.0, 0, 0, 0, 1.0]}, "symmetric"),
    ({"cartesian_damping": [1.0] * 8}, "exactly 9 values"),
])
def test_refused_damping_says_why_and_keeps_the_last_good_one(changes, words):
    core = core_with(cartesian_damping=D_OK.ravel().tolist())
    before = dict(core.params)
    result = core.request_update(changes, 1.0)
    assert not result.successful and words in result.reason, result.reason
    assert core.params == before
    np.testing.assert_array_equal(core._damping.D, D_OK)


def test_too_much_damping_names_the_scale_that_would_pass():
    core = core_with()
    D = np.diag([30.0, 60.0, 2.0])
    result = core.request_update({"cartesian_damping": D.ravel().tolist()}, 0.0)
    scale = float(result.reason.split("scale D by at most ")[1].split()[0])
    assert core.request_update({"cartesian_damping": (0.99 * scale * D).ravel().tolist()}, 0.0).successful


def test_stiffer_k_that_leaves_no_room_for_the_damping_in_force_is_refused():
    core = core_with(cartesian_damping=(0.95 * D_OK).ravel().tolist())
    stiffer = core.request_update({"cartesian_stiffness": (5.0 * K_EXP1).ravel().tolist()}, 0.0)
    assert not stiffer.successful and "cartesian_damping" in stiffer.reason
    np.testing.assert_array_equal(np.reshape(core.params["cartesian_stiffness"], (3, 3)), K_EXP1)


def test_force_mode_adds_the_same_damping_term_as_the_stiffness_mode():
    preload = {"mode": "force", "preload_wrench": [2.0, -1.0, 0.1], "stiffness_ramp_time": 0.0}
    plain = drive(core_with(**preload), 600)
    damped = drive(core_with(cartesian_damping=D_OK.ravel().tolist(), **preload), 600)
    expected = -(joint_damping(B_HOME, D_OK) @ RATES) / K_ACT
    np.testing.assert_allclose(damped[-1] - plain[-1], expected, rtol=1e-6)


def test_damping_is_not_applied_in_passive_mode_and_comes_back_with_the_stiffness_mode():
    core = core_with(cartesian_damping=D_OK.ravel().tolist())
    assert core.request_update({"mode": "passive"}, 0.0).successful
    assert not core._damping.active or core._damping._target_zero
    assert core.request_update({"mode": "cartesian_stiffness"}, 0.0).successful
    assert core._damping.active


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(0.0)), min_size=0, max_size=12),
       st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=4))
def test_hostile_damping_values_never_raise_and_a_refusal_changes_nothing(damping, ratio):
    core = core_with(cartesian_damping=D_OK.ravel().tolist())
    for changes in ({"cartesian_damping": damping}, {"damping_ratio": ratio},
                    {"cartesian_damping": damping, "damping_ratio": ratio}):
        before = dict(core.params)
        result = core.request_update(changes, 0.0)
        if not result.successful:
            assert result.reason and core.params == before
    out = core.step(L_HOME.tolist(), [0.0, 0.0, 0.0], 1, 0.0)
    assert out is None or all(math.isfinite(v) for v in out.setpoints)


def test_a_bad_damping_is_refused_in_every_mode_and_a_mode_change_names_itself():
    core = core_with(mode="single_limb")
    result = core.request_update({"cartesian_damping": [0.0, -5.0, 0, 0, 0, 0, 0, 0, 0]}, 0.0)
    assert not result.successful and "symmetric" in result.reason
    assert core.request_update({"cartesian_damping": [30.0, 0, 0, 0, 60.0, 0, 0, 0, 2.0]}, 0.0).successful  # kept
    back = core.request_update({"mode": "cartesian_stiffness"}, 0.0)  # ... but not deliverable at this K
    assert not back.successful and back.reason.startswith("mode: with the cartesian_damping in force")
    assert core.params["mode"] == "single_limb"
