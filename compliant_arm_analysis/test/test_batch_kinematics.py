"""Batched forward/inverse kinematics agree with compliant_arm_control.kinematics sample by sample."""

import math

import numpy as np
import pytest

from compliant_arm_analysis.batch_kinematics import BatchForwardKinematics, inverse_kinematics_many
from compliant_arm_analysis.identification import cartesian_samples
from compliant_arm_control.arm_config import ArmConfig, ArmGeometry
from compliant_arm_control.kinematics import ForwardKinematics, KinematicsError, inverse_kinematics

SQUARE = ArmConfig.default().geometry


def geometry(ground, moving, home) -> ArmGeometry:
    return ArmGeometry(np.array(ground, float), np.array(moving, float), np.array(home, float))


def random_shared_pivot_geometry(rng) -> ArmGeometry:
    """Limbs 2 and 3 share a moving pivot (closed form); pivots anywhere, home in any quadrant."""
    ground = rng.uniform(-1, 1, (3, 2))
    s, p = rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.4, 0.4, 2)
    home = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi)])
    return geometry(ground, [p, s, s], home)


def poses_around(g: ArmGeometry, rng, n: int, spread=(0.05, 0.05, 0.3)) -> np.ndarray:
    return g.home_pose + rng.uniform(-1, 1, (n, 3)) * np.array(spread)


def test_inverse_kinematics_many_is_inverse_kinematics():
    rng = np.random.default_rng(0)
    for _ in range(20):
        g = random_shared_pivot_geometry(rng)
        x = poses_around(g, rng, 50, (1.0, 1.0, math.pi))
        np.testing.assert_allclose(inverse_kinematics_many(g, x), [inverse_kinematics(g, p) for p in x],
                                   rtol=0, atol=1e-14)


@pytest.mark.parametrize("seed", range(8))
def test_closed_form_matches_the_scalar_solver_on_random_geometries(seed):
    """Ground/moving pivots and home poses in every quadrant; theta wraps near the home theta."""
    rng = np.random.default_rng(seed)
    g = random_shared_pivot_geometry(rng)
    x = poses_around(g, rng, 400)
    lengths = inverse_kinematics_many(g, x)
    scalar = ForwardKinematics(g)
    poses, valid, error = BatchForwardKinematics(g)(lengths)
    checked = 0
    for n in range(len(x)):
        try:
            expected = scalar.solve(*lengths[n])
        except KinematicsError:
            assert not valid[n] and np.isnan(poses[n]).all()
            continue
        assert valid[n]
        np.testing.assert_allclose(poses[n], expected, rtol=0, atol=1e-11)
        if scalar.branch(x[n]) == scalar.branch(g.home_pose):  # same assembly: the true pose comes back
            np.testing.assert_allclose(poses[n], x[n], rtol=0, atol=1e-9)
            checked += 1
    assert checked > 100
    assert (error is None) == bool(valid.all())


def test_every_quadrant_of_the_limb_directions_is_covered():
    """The law-of-cosines angles must work with limbs pointing into all four quadrants."""
    rng = np.random.default_rng(3)
    quadrants = set()
    for seed in range(8):
        g = random_shared_pivot_geometry(np.random.default_rng(seed))
        x = poses_around(g, rng, 400)
        body = x[:, None, :2] + np.einsum("nij,kj->nki", np.stack(
            [np.stack([np.cos(x[:, 2]), -np.sin(x[:, 2])], 1), np.stack([np.sin(x[:, 2]), np.cos(x[:, 2])], 1)], 1),
            g.moving_pivots)
        d = body - g.ground_pivots
        quadrants |= set(zip(np.sign(d[..., 0]).ravel().tolist(), np.sign(d[..., 1]).ravel().tolist(), strict=True))
    assert {(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)} <= quadrants


def test_square_arm_recovers_poses_and_reports_unreachable_lengths():
    rng = np.random.default_rng(4)
    x = poses_around(SQUARE, rng, 1000, (0.02, 0.02, 0.1))
    lengths = inverse_kinematics_many(SQUARE, x)
    lengths[10] = [0.1, 0.1, 0.1]  # limbs 2 and 3 cannot meet limb 1's pivot
    lengths[20, 1] = np.nan
    lengths[30, 2] = -0.5
    poses, valid, error = BatchForwardKinematics(SQUARE)(lengths)
    assert np.flatnonzero(~valid).tolist() == [10, 20, 30]
    keep = valid
    np.testing.assert_allclose(poses[keep], x[keep], rtol=0, atol=1e-10)
    with pytest.raises(KinematicsError) as exc:
        ForwardKinematics(SQUARE).solve(*lengths[10])
    assert error == str(exc.value)


def test_newton_path_matches_the_scalar_solver_without_a_shared_pivot():
    """Three separate moving pivots (Fig 6 case): Newton, vectorised, from the home pose."""
    g = geometry([[0.6, 0.0], [0.3, 0.0], [0.0, 0.0]], [[0.25, 0.0], [0.0, 0.1], [-0.25, 0.0]], [0.35, 0.4, 0.3])
    rng = np.random.default_rng(5)
    x = poses_around(g, rng, 300, (0.03, 0.03, 0.2))
    lengths = inverse_kinematics_many(g, x)
    poses, valid, error = BatchForwardKinematics(g)(lengths)
    scalar = ForwardKinematics(g)
    assert valid.all() and error is None
    for n in range(len(x)):
        np.testing.assert_allclose(poses[n], scalar(lengths[n]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(poses, x, rtol=0, atol=1e-9)


def test_cartesian_samples_use_the_batch_and_keep_the_first_kinematics_error():
    rng = np.random.default_rng(6)
    x = poses_around(SQUARE, rng, 500, (0.01, 0.01, 0.05))
    lengths = inverse_kinematics_many(SQUARE, x)
    lengths[7] = [0.1, 0.1, 0.1]
    forces = rng.normal(size=lengths.shape)
    cart = cartesian_samples(SQUARE, lengths, forces)
    assert np.flatnonzero(~cart.valid).tolist() == [7]
    assert "cannot meet" in cart.first_error
    fk = ForwardKinematics(SQUARE)
    for n in (0, 100, 499):
        np.testing.assert_allclose(cart.poses[n], fk.solve(*lengths[n]), rtol=0, atol=1e-12)


def test_samples_newton_misses_from_home_are_solved_by_continuation_like_the_scalar_solver():
    """A long excursion: Newton from the home pose fails on some samples; the scalar solver, continuing
    from the previous sample, takes them, and every returned pose has the measured lengths."""
    g = geometry([[0.6, 0.0], [0.3, 0.0], [0.0, 0.0]], [[0.25, 0.0], [0.0, 0.1], [-0.25, 0.0]], [0.35, 0.4, 0.3])
    t = np.linspace(0.0, 1.0, 3000)
    x = g.home_pose + 0.6 * np.column_stack([0.3 * np.sin(6 * t), 0.3 * np.sin(4 * t), 3 * np.sin(5 * t)])
    lengths = inverse_kinematics_many(g, x)
    fk = BatchForwardKinematics(g)
    _, converged = fk._newton(lengths)
    assert 0 < np.sum(~converged) < len(t)
    poses, valid, _ = fk(lengths)
    assert valid.all()
    np.testing.assert_allclose(inverse_kinematics_many(g, poses), lengths, rtol=0, atol=1e-11)
    scalar = ForwardKinematics(g)
    np.testing.assert_allclose(poses, [scalar.solve(*row) for row in lengths], rtol=0, atol=1e-9)
