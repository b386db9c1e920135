"""B matrix against eq 35–40, J = B^-T against finite differences, determinant and singularities."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.design import geometry_from_design
from compliant_arm_control.kinematics import (
    ForwardKinematics,
    forward_kinematics,
    inverse_kinematics,
    limb_unit_vectors,
    moving_pivot_positions,
)
from compliant_arm_control.transmission import (
    SingularityError,
    check_singularity,
    condition_number,
    force_transmission_matrix,
    is_singular,
    jacobian,
    limbs_wrench,
    singular_motion,
    transmission_determinant,
)

A = 0.508
SQUARE = ArmConfig.default().geometry
GENERAL = geometry_from_design(  # Fig 6 mechanism, three distinct moving pivots
    np.radians([180.0, 300.0, 60.0]), [0.1] * 3, np.radians([90.0, 210.0, 330.0]), 0.3, home_pose=[0.3, 0.35, 0.2]
)
POSES = [SQUARE.home_pose, np.array([0.2, 0.45, 0.15]), np.array([0.33, 0.55, -0.2]), np.array([0.1, 0.3, 1.2])]


def paper_b_matrix(a, lengths, pose):
    """Sugar & Kumar 2002, eq 35–40 as printed, angles taken from the pose."""
    (x1, y1), (x2, y2), _ = moving_pivot_positions(SQUARE, pose)
    alpha = [math.atan2(u[1], u[0]) for u in limb_unit_vectors(SQUARE, pose)]
    assert x1 == pytest.approx(lengths[0] * math.cos(alpha[0]) + a)  # eq 39
    assert (x2, y2) == pytest.approx((lengths[2] * math.cos(alpha[2]), lengths[2] * math.sin(alpha[2])))  # eq 40
    c1 = 0.5 * (x1 - x2) * math.sin(alpha[0]) - 0.5 * (y1 - y2) * math.cos(alpha[0])
    c2 = 0.5 * (x2 - x1) * math.sin(alpha[1]) - 0.5 * (y2 - y1) * math.cos(alpha[1])
    c3 = 0.5 * (x2 - x1) * math.sin(alpha[2]) - 0.5 * (y2 - y1) * math.cos(alpha[2])
    return np.array([[math.cos(t) for t in alpha], [math.sin(t) for t in alpha], [c1, c2, c3]])


@pytest.mark.parametrize("pose", POSES)
def test_b_matches_paper_equations_35_to_40(pose):
    lengths = inverse_kinematics(SQUARE, pose)
    np.testing.assert_allclose(force_transmission_matrix(SQUARE, pose), paper_b_matrix(A, lengths, pose), atol=1e-12)


def test_b_at_home_and_its_determinant():
    s = math.sqrt(0.5)
    B = force_transmission_matrix(SQUARE, SQUARE.home_pose)
    np.testing.assert_allclose(B, [[0, -s, 0], [1, s, 1], [A / 2, -A / 2 * s, -A / 2]], atol=1e-15)
    assert transmission_determinant(B) == pytest.approx(-A / math.sqrt(2.0))


@pytest.mark.parametrize("pose", POSES)
def test_determinant_equals_eq_16(pose):
    alpha = [math.atan2(u[1], u[0]) for u in limb_unit_vectors(SQUARE, pose)]
    a1, a2, a3 = alpha
    t = pose[2]
    eq16 = (A / 2) * (
        math.sin(a2 - a1) * math.sin(t - a3) + math.sin(a3 - a2) * math.sin(a1 - t) + math.sin(a1 - a3) * math.sin(t - a2)
    )
    assert transmission_determinant(force_transmission_matrix(SQUARE, pose)) == pytest.approx(eq16, abs=1e-12)


@pytest.mark.parametrize("geometry", [SQUARE, GENERAL], ids=["square", "general"])
def test_jacobian_is_finite_difference_of_forward_kinematics(geometry):
    rng = np.random.default_rng(7)
    for pose in geometry.home_pose + rng.uniform(-1, 1, (5, 3)) * [0.04, 0.04, 0.15]:
        lengths = inverse_kinematics(geometry, pose)
        h = 1e-6
        numeric = np.column_stack(
            [
                (forward_kinematics(geometry, lengths + h * e, guess=pose) - forward_kinematics(geometry, lengths - h * e, guess=pose))
                / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(jacobian(geometry, pose), numeric, atol=1e-6)
        # and B^T is the derivative of the inverse kinematics (Delta l = B^T Delta X)
        dl = np.column_stack(
            [
                (inverse_kinematics(geometry, pose + h * e) - inverse_kinematics(geometry, pose - h * e)) / (2 * h)
                for e in np.eye(3)
            ]
        )
        np.testing.assert_allclose(force_transmission_matrix(geometry, pose).T, dl, atol=1e-8)


def test_virtual_work_limb_forces_and_wrench():
    rng = np.random.default_rng(8)
    pose = POSES[1]
    B = force_transmission_matrix(SQUARE, pose)
    forces = rng.normal(size=3) * 10
    twist = rng.normal(size=3) * 1e-3
    # power of the limb forces on the limb rates = power of their wrench on the end-effector twist
    assert forces @ (B.T @ twist) == pytest.approx(limbs_wrench(B, forces) @ twist)


def test_scalar_rows_match_matrix():
    fk = ForwardKinematics(GENERAL)
    pose = GENERAL.home_pose + [0.01, -0.02, 0.1]
    np.testing.assert_allclose(fk.transmission_rows(*pose), force_transmission_matrix(GENERAL, pose), atol=1e-15)


def eq21_pose():
    """Limb 1 along the moving link (eq 21): P1, P2 and G1 collinear."""
    p2 = np.array([0.1, 0.45])
    direction = (p2 - SQUARE.ground_pivots[0]) / np.linalg.norm(p2 - SQUARE.ground_pivots[0])
    centre = p2 + A / 2 * direction
    return np.array([centre[0], centre[1], math.atan2(direction[1], direction[0])]), p2 - centre


def test_singularity_eq21_is_detected_and_explained():
    pose, rotation_centre = eq21_pose()
    B = force_transmission_matrix(SQUARE, pose)
    assert abs(transmission_determinant(B)) < 1e-12
    assert is_singular(B)
    twist, why = singular_motion(B)
    np.testing.assert_allclose([-twist[1] / twist[2], twist[0] / twist[2]], rotation_centre, atol=1e-9)
    assert f"({rotation_centre[0]:.4g} m, {rotation_centre[1]:.4g} m)" in why
    assert "meet" in why
    with pytest.raises(SingularityError, match="cond"):
        check_singularity(B)
    with pytest.raises(SingularityError):
        jacobian(SQUARE, pose)
    # nearby the margin decides
    near = pose + [0.0, 0.0, 0.01]
    cond = condition_number(force_transmission_matrix(SQUARE, near))
    assert check_singularity(force_transmission_matrix(SQUARE, near), max_condition=2 * cond) == pytest.approx(cond)
    with pytest.raises(SingularityError):
        check_singularity(force_transmission_matrix(SQUARE, near), max_condition=cond / 2)


def test_parallel_limbs_eq20_are_explained():
    B = np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [0.1, 0.2, 0.3]])
    _, why = singular_motion(B)
    assert "parallel" in why
    with pytest.raises(SingularityError, match="parallel"):
        check_singularity(B)


def test_condition_number_scaling():
    B = force_transmission_matrix(SQUARE, SQUARE.home_pose)
    assert condition_number(B) == pytest.approx(np.linalg.cond(B))
    scaled = B.copy()
    scaled[2] /= A
    assert condition_number(B, length_scale=A) == pytest.approx(np.linalg.cond(scaled))
