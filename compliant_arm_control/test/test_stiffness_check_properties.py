"""The plain-float stiffness check (what the controller thread runs per update) against its numpy
formulation (stiffness_check_reference.py): the same verdict, the same reason to the character, the same
notes and the same joint stiffness, on random K, poses, equilibria, envelopes and preloads; and the
closed-form eigenvalues it relies on against numpy.linalg."""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from stiffness_check_reference import reference_check_stiffness_request

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from compliant_arm_control.kinematics import ForwardKinematics
from compliant_arm_control.matrix3 import symmetric_eigenvalues
from compliant_arm_control.stiffness import check_stiffness_request

CONFIG = ArmConfig.default()
HOME = [float(v) for v in CONFIG.geometry.home_pose]
PASSIVE = np.reshape(default_parameters(CONFIG)["cartesian_stiffness"], (3, 3))
FK = ForwardKinematics(CONFIG.geometry)

unit = st.floats(-1.0, 1.0)


@st.composite
def stiffness_requests(draw):
    """K near what users send: a multiple of the motors-still K (around the springs' limit), a diagonal or
    coupled K over the arm's range (some not positive definite), now and then a little asymmetric."""
    kind = draw(st.sampled_from(["passive", "diagonal", "coupled"]))
    if kind == "passive":
        K = draw(st.floats(0.02, 1.6)) * PASSIVE
    else:
        diag = [10.0 ** draw(st.floats(0.5, 4.0)), 10.0 ** draw(st.floats(0.5, 4.5)), 10.0 ** draw(st.floats(-1.0, 3.0))]
        K = np.diag(diag)
        if kind == "coupled":
            for i, j in ((0, 1), (0, 2), (1, 2)):
                K[i, j] = K[j, i] = draw(st.floats(-1.1, 1.1)) * math.sqrt(diag[i] * diag[j])
    if draw(st.integers(0, 9)) == 0:
        K = K.copy()
        K[0, 1] *= 1.0 + draw(st.floats(-1e-5, 1e-5))
    return K.tolist() if draw(st.booleans()) else K.ravel()


def near_home(draw, size: float, turn: float) -> list[float]:
    return [HOME[0] + size * draw(unit), HOME[1] + size * draw(unit), HOME[2] + turn * draw(unit)]


@st.composite
def situations(draw):
    pose = None if draw(st.integers(0, 3)) == 0 else near_home(
        draw, draw(st.sampled_from([1e-4, 0.01, 0.06])), draw(st.sampled_from([1e-3, 0.05, 0.4])))
    home = None if draw(st.booleans()) else near_home(draw, 0.01, 0.05)
    options = {
        "envelope": draw(st.sampled_from([(0.01, 0.01, 0.05), (0.0, 0.0, 0.0), (0.04, 0.04, 0.1)]))
        if draw(st.booleans()) else (draw(st.floats(0, 0.05)), draw(st.floats(0, 0.05)), draw(st.floats(0, 0.3))),
        "preload": None if draw(st.booleans()) else [60.0 * draw(unit) for _ in range(3)],
        "require_passive": draw(st.booleans()),
        "max_condition": draw(st.sampled_from([math.inf, 100.0, 12.0])),
        "kinematics": FK if draw(st.booleans()) else None,
    }
    return pose, home, options


@settings(max_examples=600, deadline=None)
@given(stiffness_requests(), situations())
def test_the_plain_float_check_says_exactly_what_the_numpy_formulation_says(K, situation):
    pose, home, options = situation
    fast = check_stiffness_request(K, CONFIG, pose, home_pose=home, **options)
    oracle = reference_check_stiffness_request(K, CONFIG, pose, home_pose=home, **options)
    assert (fast.ok, fast.reason, fast.notes) == (oracle.ok, oracle.reason, oracle.notes)
    if oracle.joint_stiffness is None:
        assert fast.joint_stiffness is None
    else:
        k = oracle.joint_stiffness
        np.testing.assert_allclose(fast.joint_stiffness, k, rtol=1e-9, atol=1e-9 * np.abs(k).max())


def test_the_cases_the_random_ones_must_reach_are_reached():
    """The comparison above means something only if it sees each outcome: check them by hand once."""
    outcomes = {
        "accepted": check_stiffness_request(0.5 * PASSIVE, CONFIG).ok,
        "too stiff": "Scale K by at most" in check_stiffness_request(1.5 * PASSIVE, CONFIG).reason,
        "stroke": "beyond its stroke" in check_stiffness_request(0.03 * PASSIVE, CONFIG, envelope=(0.04, 0.04, 0.1)).reason,
        "not definite": "not positive definite" in check_stiffness_request(
            [[500.0, 600.0, 0.0], [600.0, 500.0, 0.0], [0.0, 0.0, 50.0]], CONFIG).reason,
    }
    assert all(outcomes.values()), outcomes


symmetric_entries = st.floats(-1e6, 1e6, allow_subnormal=False)


@settings(max_examples=500, deadline=None)
@given(st.lists(symmetric_entries, min_size=6, max_size=6), st.integers(0, 3), st.floats(-16, -1))
def test_closed_form_eigenvalues_are_numpys_within_the_bound_they_state(entries, degenerate, gap):
    a00, a01, a02, a11, a12, a22 = entries
    A = np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]])
    if degenerate:  # a nearly double (or triple) eigenvalue, where the closed form is least accurate
        w, V = np.linalg.eigh(A)
        assume(np.all(np.isfinite(w)))
        w[:degenerate] = w[0] * (1.0 + 10.0**gap * np.arange(degenerate))
        A = (V * w) @ V.T
        A = 0.5 * (A + A.T)
    values, bound = symmetric_eigenvalues(A.tolist())
    assert np.all(np.abs(np.array(values) - np.linalg.eigvalsh(A)) <= bound + 1e-300)
    assert list(values) == sorted(values)
