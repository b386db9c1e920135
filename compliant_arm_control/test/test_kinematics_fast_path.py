"""The 1 kHz forward kinematics (ForwardKinematics.solve, written out with the geometry's constants) gives
the same floats as the general closed form and as forward_kinematics, and the same refusals, on any lengths;
the wrench estimator's plain-float pose and wrench against the numpy formulation; the unrolled inverse
kinematics against the pivots' formulation."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig, ArmGeometry
from compliant_arm_control.kinematics import ForwardKinematics, KinematicsError, forward_kinematics

SQUARE = ArmConfig.default().geometry
# the shared pivot on limbs 2 and 3 instead of 1 and 2, a tilted base: another plan of the closed form
OTHER = ArmGeometry(ground_pivots=np.array([[0.0, 0.0], [0.6, 0.1], [0.3, -0.05]]),
                    moving_pivots=np.array([[0.2, 0.0], [-0.2, 0.0], [-0.2, 0.0]]),
                    home_pose=np.array([0.3, 0.5, 0.1]))
lengths = st.floats(0.01, 1.5)


def _general(fk: ForwardKinematics, l1: float, l2: float, l3: float):
    """The general path the fast one replaces: _closed_form on the home branch."""
    return ForwardKinematics._closed_form(fk, (l1, l2, l3), fk._home_branch, fk._home[2])


@pytest.mark.parametrize("geometry", [SQUARE, OTHER], ids=["square", "other"])
@settings(max_examples=400, deadline=None)
@given(l1=lengths, l2=lengths, l3=lengths)
def test_fast_solve_is_the_general_closed_form(geometry, l1, l2, l3):
    fk = ForwardKinematics(geometry)
    try:
        expected = _general(fk, l1, l2, l3)
    except KinematicsError as exc:
        with pytest.raises(KinematicsError) as raised:
            fk.solve(l1, l2, l3)
        assert str(raised.value) == str(exc)
        return
    assert fk.solve(l1, l2, l3) == expected  # the same operations: the same floats
    reference = forward_kinematics(geometry, [l1, l2, l3])  # the validating numpy entry point
    np.testing.assert_allclose(expected[:2], reference[:2], rtol=1e-12, atol=1e-15)
    assert math.remainder(expected[2] - reference[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_fast_solve_refuses_bad_lengths_with_the_limb_named():
    fk = ForwardKinematics(SQUARE)
    with pytest.raises(KinematicsError, match="limb 2 length"):
        fk.solve(0.5, 0.0, 0.5)
    with pytest.raises(KinematicsError, match="limb 1 length"):
        fk.solve(math.nan, 0.5, 0.5)


@settings(max_examples=300, deadline=None)
@given(st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
       st.tuples(st.floats(-500.0, 500.0), st.floats(-500.0, 500.0), st.floats(-500.0, 500.0)))
def test_estimator_pose_and_wrench_are_the_numpy_formulation(dpose, forces):
    """PoseWrenchEstimator.estimate (plain floats) against X = forward_kinematics(l), W = -B(X) F (eq 41)."""
    from compliant_arm_control.kinematics import inverse_kinematics
    from compliant_arm_control.pose_wrench import PoseWrenchEstimator
    from compliant_arm_control.transmission import force_transmission_matrix

    config = ArmConfig.default()
    pose = config.geometry.home_pose + np.multiply(dpose, [0.03, 0.03, 0.2])
    lengths = inverse_kinematics(config.geometry, pose)
    estimated_pose, wrench = PoseWrenchEstimator(config).estimate(tuple(lengths), forces)
    reference = forward_kinematics(config.geometry, lengths)
    np.testing.assert_allclose(estimated_pose, reference, rtol=1e-12, atol=1e-15)
    expected = -force_transmission_matrix(config.geometry, reference) @ np.asarray(forces)
    np.testing.assert_allclose(wrench, expected, rtol=1e-12, atol=1e-12 * max(1.0, float(np.max(np.abs(forces)))))


@pytest.mark.parametrize("geometry", [SQUARE, OTHER], ids=["square", "other"])
@settings(max_examples=400, deadline=None)
@given(x=st.floats(-2.0, 2.0), y=st.floats(-2.0, 2.0), theta=st.floats(-math.pi, math.pi))
def test_unrolled_inverse_kinematics_is_the_pivots_formulation(geometry, x, y, theta):
    """lengths() (the moving equilibrium's IK, every cycle) gives |P_i - G_i| of pivots() float for float,
    and inverse_kinematics' numbers."""
    from compliant_arm_control.kinematics import inverse_kinematics

    fk = ForwardKinematics(geometry)
    expected = tuple(math.hypot(px - gx, py - gy)
                     for (px, py), (gx, gy) in zip(fk.pivots(x, y, theta), fk._ground, strict=True))
    assert fk.lengths(x, y, theta) == expected
    np.testing.assert_allclose(fk.lengths(x, y, theta), inverse_kinematics(geometry, [x, y, theta]), rtol=1e-12,
                               atol=1e-15)
