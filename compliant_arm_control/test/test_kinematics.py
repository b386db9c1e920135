"""Forward and inverse kinematics against the paper's eq 1–5 and round trips in every quadrant."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig, ArmGeometry
from compliant_arm_control.design import geometry_from_design
from compliant_arm_control.kinematics import (
    ForwardKinematics,
    KinematicsError,
    assembly_branch,
    forward_kinematics,
    inverse_kinematics,
    limb_unit_vectors,
    moving_pivot_positions,
    pivot_labels,
)
from compliant_arm_control.transmission import condition_number, force_transmission_matrix

A = 0.508
SQUARE = ArmConfig.default().geometry

# Fig 6: three distinct moving pivots 120 deg apart, limbs normal to their radii (the eq 11 optimum)
GENERAL = geometry_from_design(
    np.radians([180.0, 300.0, 60.0]), [0.1] * 3, np.radians([90.0, 210.0, 330.0]), 0.3, home_pose=[0.3, 0.35, 0.2]
)


def paper_forward_kinematics(a, l1, l2, l3):
    """Sugar & Kumar 2002, eq 1–5 as printed (all angles positive)."""
    b1 = math.acos((l1**2 + l2**2 - a**2) / (2 * l1 * l2))
    b2 = math.acos((l2**2 + l3**2 - a**2) / (2 * l2 * l3))
    b3 = math.acos((l2**2 + a**2 - l3**2) / (2 * l2 * a))
    x1, y1 = l1 * math.cos(math.pi - b1 - b3) + a, l1 * math.sin(math.pi - b1 - b3)
    x2, y2 = l3 * math.cos(math.pi - b2 - b3), l3 * math.sin(math.pi - b2 - b3)
    return (x1 + x2) / 2, (y1 + y2) / 2, math.atan((y1 - y2) / (x1 - x2))


def random_poses(rng, n, centre, spread):
    return centre + rng.uniform(-1, 1, size=(n, 3)) * spread


def assert_same_pose(actual, expected, tol=1e-9):
    np.testing.assert_allclose(actual[:2], expected[:2], atol=tol)
    assert math.remainder(actual[2] - expected[2], 2 * math.pi) == pytest.approx(0.0, abs=tol)


def test_home_lengths_and_pivots():
    np.testing.assert_allclose(inverse_kinematics(SQUARE, SQUARE.home_pose), [A, A * math.sqrt(2), A])
    np.testing.assert_allclose(moving_pivot_positions(SQUARE, SQUARE.home_pose), [[A, A], [0, A], [0, A]])
    s = math.sqrt(0.5)
    np.testing.assert_allclose(limb_unit_vectors(SQUARE, SQUARE.home_pose), [[0, 1], [-s, s], [0, 1]])
    assert pivot_labels(SQUARE) == (["G1", "G1", "G3"], ["P1", "P2", "P2"])


def test_matches_paper_equations_1_to_5_near_home():
    rng = np.random.default_rng(1)
    for pose in random_poses(rng, 50, SQUARE.home_pose, [0.08, 0.08, 0.3]):
        lengths = inverse_kinematics(SQUARE, pose)
        expected = paper_forward_kinematics(A, *lengths)
        np.testing.assert_allclose(forward_kinematics(SQUARE, lengths), expected, atol=1e-9)
        assert_same_pose(forward_kinematics(SQUARE, lengths), pose)


def test_round_trip_on_home_branch_covers_all_quadrants_of_alpha1():
    rng = np.random.default_rng(2)
    fk = ForwardKinematics(SQUARE)
    home_branch = assembly_branch(SQUARE, SQUARE.home_pose)
    quadrants = set()
    checked = 0
    for pose in random_poses(rng, 2000, [0.25, 0.3, 0.0], [0.9, 0.9, math.pi]):
        if fk.branch(pose) != home_branch:
            continue
        if condition_number(force_transmission_matrix(SQUARE, pose)) > 1e4:
            continue
        lengths = inverse_kinematics(SQUARE, pose)
        assert_same_pose(fk(lengths), pose, tol=1e-7)
        ux, uy = limb_unit_vectors(SQUARE, pose)[0]
        quadrants.add((ux > 0, uy > 0))
        checked += 1
    assert checked > 300
    assert quadrants == {(True, True), (True, False), (False, True), (False, False)}


def test_guess_selects_the_other_assembly_branch():
    rng = np.random.default_rng(3)
    fk = ForwardKinematics(SQUARE)
    mismatched = 0
    for pose in random_poses(rng, 400, [0.25, 0.0, 0.0], [0.8, 0.8, math.pi]):
        if condition_number(force_transmission_matrix(SQUARE, pose)) > 1e4:
            continue
        lengths = inverse_kinematics(SQUARE, pose)
        guess = pose + rng.normal(scale=[0.002, 0.002, 0.005])
        if fk.branch(guess) != fk.branch(pose):
            continue  # pose within noise of a branch boundary
        assert_same_pose(fk(lengths, guess=guess), pose, tol=1e-7)
        if fk.branch(pose) != fk.branch(SQUARE.home_pose):
            mismatched += 1
            unguided = fk(lengths)
            np.testing.assert_allclose(inverse_kinematics(SQUARE, unguided), lengths, atol=1e-9)
            assert np.linalg.norm(unguided - pose) > 1e-3
    assert mismatched > 50


def test_theta_is_returned_near_the_guess():
    pose = np.array([0.3, 0.45, 3.0])
    lengths = inverse_kinematics(SQUARE, pose)
    np.testing.assert_allclose(forward_kinematics(SQUARE, lengths, guess=[0.3, 0.45, 3.1]), pose, atol=1e-9)
    shifted = forward_kinematics(SQUARE, lengths, guess=[0.3, 0.45, 3.0 - 2 * math.pi])
    assert shifted[2] == pytest.approx(3.0 - 2 * math.pi)


def test_limb_order_does_not_matter():
    order = [2, 0, 1]  # the shared moving pivot is now limbs 1 and 3
    permuted = ArmGeometry(SQUARE.ground_pivots[order], SQUARE.moving_pivots[order], SQUARE.home_pose)
    rng = np.random.default_rng(4)
    for pose in random_poses(rng, 50, SQUARE.home_pose, [0.1, 0.1, 0.4]):
        lengths = inverse_kinematics(permuted, pose)
        assert_same_pose(forward_kinematics(permuted, lengths), pose)


def test_general_geometry_round_trip_by_newton():
    rng = np.random.default_rng(5)
    fk = ForwardKinematics(GENERAL)
    for pose in random_poses(rng, 100, GENERAL.home_pose, [0.05, 0.05, 0.2]):
        lengths = inverse_kinematics(GENERAL, pose)
        assert_same_pose(forward_kinematics(GENERAL, lengths), pose)
        assert_same_pose(np.array(fk.solve(*lengths)), pose)


def test_fast_solve_matches_function():
    fk = ForwardKinematics(SQUARE)
    lengths = inverse_kinematics(SQUARE, [0.27, 0.49, 0.05])
    result = fk(lengths)
    assert isinstance(result, np.ndarray)
    np.testing.assert_allclose(fk.solve(*lengths), result, atol=1e-15)
    np.testing.assert_allclose(fk.lengths(*result), lengths, atol=1e-12)


def test_unreachable_lengths_name_the_violated_triangle():
    with pytest.raises(KinematicsError, match=r"limbs 2 and 3 cannot meet: l2 \+ l3 = 0.4 m < \|G1 G3\| = 0.508 m"):
        forward_kinematics(SQUARE, [0.5, 0.2, 0.2])
    with pytest.raises(KinematicsError, match=r"limbs 2 and 3 cannot meet: \|l2 - l3\| = 0.6 m > \|G1 G3\|"):
        forward_kinematics(SQUARE, [0.5, 0.8, 0.2])
    with pytest.raises(KinematicsError, match=r"limb 1 cannot reach P1 .* < \|G1 P2\| = 0.8 m"):
        forward_kinematics(SQUARE, [0.1, 0.8, 0.5])
    with pytest.raises(KinematicsError, match=r"limb 2 length"):
        forward_kinematics(SQUARE, [0.5, -0.1, 0.5])
    with pytest.raises(KinematicsError, match="3 limb lengths"):
        forward_kinematics(SQUARE, [0.5, 0.5])
    with pytest.raises(KinematicsError, match="limb 3 length"):
        ForwardKinematics(SQUARE).solve(0.5, 0.7, float("nan"))
    with pytest.raises(KinematicsError, match="no assembly"):
        forward_kinematics(GENERAL, [2.0, 2.0, 0.01])
