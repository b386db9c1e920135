"""Determinant optimisation (eq 7–16), the Fig 5 ratio and workspace maps."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.design import (
    equilateral_geometry,
    fig5_comparison,
    general_determinant,
    geometry_from_design,
    maximise_determinant,
    maximise_straight_effector_determinant,
    optimal_thetas,
    reduced_determinant,
    straight_effector_determinant,
    straight_effector_geometry,
    transmission_matrix_from_angles,
    workspace_map,
)
from compliant_arm_control.kinematics import forward_kinematics, inverse_kinematics
from compliant_arm_control.transmission import (
    condition_number,
    force_transmission_matrix,
    transmission_determinant,
)

A = 0.508
CONFIG = ArmConfig.default()


def paper_eq7(alphas, radii, thetas):
    """Sugar & Kumar 2002, eq 7 exactly as printed."""
    (a1, a2, a3), (r1, r2, r3), (t1, t2, t3) = alphas, radii, thetas
    return (
        r1 * math.sin(a2 - a1) * math.sin(a3 - t3)
        + r2 * math.sin(a3 - a2) * math.sin(a1 - t1)
        + r3 * math.sin(a1 - a3) * math.sin(a2 - t2)
    )


def test_eq7_is_the_determinant_of_eq6():
    rng = np.random.default_rng(21)
    for _ in range(20):
        alphas, thetas = rng.uniform(0, 2 * math.pi, (2, 3))
        radii = rng.uniform(0.1, 2.0, 3)
        B = transmission_matrix_from_angles(alphas, radii, thetas)
        assert general_determinant(alphas, radii, thetas) == pytest.approx(np.linalg.det(B), abs=1e-12)
        # the printed eq 7 agrees when the radii are equal (the paper's case) ...
        equal = [radii[0]] * 3
        assert paper_eq7(alphas, equal, thetas) == pytest.approx(
            np.linalg.det(transmission_matrix_from_angles(alphas, equal, thetas)), abs=1e-12
        )
    # ... and not otherwise (index slip in the paper, documented in general_determinant)
    alphas, radii, thetas = np.radians([10.0, 100.0, 250.0]), [0.5, 1.0, 2.0], np.radians([0.0, 170.0, 200.0])
    exact = np.linalg.det(transmission_matrix_from_angles(alphas, radii, thetas))
    assert abs(paper_eq7(alphas, radii, thetas) - exact) > 0.1


def test_eqs_8_to_10_turn_eq7_into_eq11_with_absolute_values():
    rng = np.random.default_rng(22)
    for _ in range(20):
        alphas = rng.uniform(0, 2 * math.pi, 3)
        radii = rng.uniform(0.1, 2.0, 3)
        a1, a2, a3 = alphas
        expected = (
            radii[2] * abs(math.sin(a2 - a1)) + radii[0] * abs(math.sin(a3 - a2)) + radii[1] * abs(math.sin(a1 - a3))
        )
        assert general_determinant(alphas, radii, optimal_thetas(alphas)) == pytest.approx(expected)
        assert reduced_determinant(alphas, radii) <= expected + 1e-12


def test_equal_radii_optimum_is_120_degrees_apart():
    optimum = maximise_determinant((2.0, 2.0, 2.0))
    assert optimum.determinant == pytest.approx(2.0 * 3 * math.sqrt(3) / 2, rel=1e-9)  # twice the unit answer
    gaps = np.degrees(np.diff(np.sort(optimum.alphas)))
    np.testing.assert_allclose(gaps, [120.0, 120.0], atol=1e-4)


def test_unequal_radii_optimum_is_stationary_and_beats_a_grid():
    radii = (1.0, 2.0, 3.0)
    optimum = maximise_determinant(radii)
    x, y = optimum.alphas[1] - optimum.alphas[0], optimum.alphas[2] - optimum.alphas[1]
    # d/dx and d/dy of a3 sin x + a1 sin y - a2 sin(x + y) vanish
    assert radii[2] * math.cos(x) == pytest.approx(radii[1] * math.cos(x + y), abs=1e-6)
    assert radii[0] * math.cos(y) == pytest.approx(radii[1] * math.cos(x + y), abs=1e-6)
    grid = np.radians(np.arange(0.0, 360.0, 2.0))
    gx, gy = np.meshgrid(grid, grid)
    best_grid = np.max(radii[2] * np.sin(gx) + radii[0] * np.sin(gy) - radii[1] * np.sin(gx + gy))
    assert best_grid <= optimum.determinant + 1e-12
    assert optimum.determinant - best_grid < 1e-2


def test_straight_effector_optimum_equals_paper_solution():
    paper = np.radians([90.0, 225.0, 315.0])  # eq 13–15
    assert straight_effector_determinant(paper) == pytest.approx(2.0)
    optimum = maximise_straight_effector_determinant()
    assert optimum.determinant == pytest.approx(straight_effector_determinant(paper), abs=1e-9)
    # eq 12 = eq 7 with a = 1 and theta = (0, 180, 180) deg
    assert straight_effector_determinant(optimum.alphas) == pytest.approx(
        general_determinant(optimum.alphas, [1, 1, 1], optimum.thetas)
    )
    # the optimum is a family: alpha_1 = +-90 deg, limbs 2 and 3 perpendicular
    assert abs(math.sin(optimum.alphas[0])) == pytest.approx(1.0, abs=1e-6)
    assert abs(math.sin(optimum.alphas[2] - optimum.alphas[1])) == pytest.approx(1.0, abs=1e-6)
    assert straight_effector_determinant(np.radians([90.0, 10.0, 100.0])) == pytest.approx(2.0)
    # and smaller than the unconstrained optimum, as the paper says
    assert optimum.determinant < maximise_determinant().determinant


def test_design_builder_reproduces_the_built_arm():
    geometry = geometry_from_design(
        np.radians([90.0, 135.0, 90.0]), [A / 2] * 3, [0.0, math.pi, math.pi], [A, A * math.sqrt(2), A], [A / 2, A, 0]
    )
    np.testing.assert_allclose(geometry.ground_pivots, CONFIG.geometry.ground_pivots, atol=1e-15)
    np.testing.assert_allclose(geometry.moving_pivots, CONFIG.geometry.moving_pivots, atol=1e-15)


@pytest.mark.parametrize("theta", [0.0, 0.4])
def test_designed_geometry_has_the_eq6_matrix(theta):
    alphas, radii, thetas = np.radians([20.0, 150.0, 260.0]), [0.1, 0.15, 0.12], np.radians([80.0, 200.0, 300.0])
    geometry = geometry_from_design(alphas, radii, thetas, 0.4, home_pose=[0.1, 0.2, theta])
    B = force_transmission_matrix(geometry, geometry.home_pose)
    np.testing.assert_allclose(B[2], transmission_matrix_from_angles(alphas, radii, thetas)[2], atol=1e-12)
    assert transmission_determinant(B) == pytest.approx(general_determinant(alphas, radii, thetas), abs=1e-12)


def test_fig5_ratio_is_3_over_sqrt2():
    comparison = fig5_comparison(A)
    assert comparison.built == pytest.approx(A / math.sqrt(2))
    assert comparison.equilateral == pytest.approx(1.5 * A)
    assert comparison.equilateral_ratio == pytest.approx(2.12, abs=0.005)  # paper sec 2.3
    assert comparison.equilateral_ratio == pytest.approx(3 / math.sqrt(2))
    assert comparison.straight_ratio == pytest.approx(math.sqrt(2))
    assert comparison.equilateral_same_radius / comparison.built == pytest.approx(3 * math.sqrt(3) / (2 * math.sqrt(2)))


@pytest.mark.parametrize("geometry", [equilateral_geometry(), straight_effector_geometry()], ids=["equilateral", "straight"])
def test_candidate_geometries_round_trip_kinematics(geometry):
    rng = np.random.default_rng(23)
    for pose in geometry.home_pose + rng.uniform(-1, 1, (20, 3)) * [0.03, 0.03, 0.1]:
        np.testing.assert_allclose(forward_kinematics(geometry, inverse_kinematics(geometry, pose)), pose, atol=1e-9)


def test_straight_candidate_uses_closed_form_shared_pivot():
    geometry = straight_effector_geometry()
    np.testing.assert_array_equal(geometry.moving_pivots[1], geometry.moving_pivots[2])
    assert abs(transmission_determinant(force_transmission_matrix(geometry, geometry.home_pose))) == pytest.approx(A)


def test_workspace_map_matches_pointwise_values():
    xs = np.linspace(0.15, 0.35, 9)
    ys = np.linspace(0.42, 0.58, 7)
    theta = 0.05
    det, cond, reachable = workspace_map(CONFIG, xs, ys, theta)
    assert det.shape == cond.shape == reachable.shape == (7, 9)
    for iy, y in enumerate(ys):
        for ix, x in enumerate(xs):
            B = force_transmission_matrix(CONFIG.geometry, [x, y, theta])
            assert det[iy, ix] == pytest.approx(transmission_determinant(B), abs=1e-12)
            assert cond[iy, ix] == pytest.approx(condition_number(B), rel=1e-9)
            stroke = inverse_kinematics(CONFIG.geometry, [x, y, theta]) - CONFIG.limbs.free_length
            assert reachable[iy, ix] == bool(np.all(np.abs(stroke) <= 0.05))
    assert reachable.any() and not reachable.all()


def test_workspace_excludes_the_folded_branch_and_singular_points():
    # mirror of home across the base line: same limb lengths, other assembly branch
    det, cond, reachable = workspace_map(CONFIG, [A / 2], [A, -A], 0.0)
    assert reachable[0, 0] and not reachable[1, 0]
    assert det[1, 0] == pytest.approx(det[0, 0]) and cond[1, 0] == pytest.approx(cond[0, 0])
    # a general geometry (no shared pivot) maps too
    general = ArmConfig(equilateral_geometry(), CONFIG.limbs)
    _, cond_g, _ = workspace_map(general, [0.0], [0.0], 0.0)
    assert cond_g[0, 0] == pytest.approx(condition_number(force_transmission_matrix(general.geometry, [0, 0, 0])))
