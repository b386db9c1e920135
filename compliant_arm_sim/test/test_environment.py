"""Environment modes: validation, wall contact, operator trajectories, base pose error, clamp."""

import math

import numpy as np
import pytest

from compliant_arm_sim.environment import (
    ENVIRONMENT_MODES,
    BaseError,
    Clamp,
    EnvironmentConfigError,
    EnvironmentSettings,
    Operator,
    WallContact,
    build_environment,
)

HOME = (0.254, 0.508, 0.0)


def test_every_mode_builds_and_reports_its_name():
    for mode in ENVIRONMENT_MODES:
        assert build_environment(EnvironmentSettings(mode=mode)).mode == mode


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"environment.mode": "underwater"}, "free, clamped, contact, operator, base_error"),
        ({"operator.amplitude": [0.01, 0.01]}, "operator.amplitude needs exactly 3"),
        ({"contact.wall_normal": [0.0, 0.0]}, "contact.wall_normal must be a non-zero"),
        ({"contact.stiffness": -5.0}, "contact.stiffness must be > 0"),
        ({"contact.points": [0.1, 0.2, 0.3]}, "contact.points must be (x, y) pairs"),
        ({"operator.profile": "ramps", "operator.frequency": [0.5, 0.0, 0.5]}, "ramps profile"),
        ({"base_error.pose": [0.0, float("nan"), 0.0]}, "base_error.pose[1]"),
        ({"base_error.coupling_stiffness": [1.0, 0.0, 1.0]}, "base_error.coupling_stiffness[1]"),
        ({"operator.speed": 3.0}, "unknown environment parameter 'operator.speed'"),
    ],
)
def test_bad_parameters_are_refused_with_a_reason(params, message):
    with pytest.raises(EnvironmentConfigError) as info:
        EnvironmentSettings.from_parameters(params)
    assert message in str(info.value)


def test_parameters_round_trip_and_normal_is_normalised():
    settings = EnvironmentSettings.from_parameters({"environment.mode": "contact", "contact.wall_normal": [0.0, -2.0]})
    assert settings.contact_wall_normal == (0.0, -1.0)
    again = EnvironmentSettings.from_parameters(settings.to_parameters())
    assert again == settings


def test_wall_pushes_only_when_penetrated_and_never_pulls():
    wall = WallContact((0.0, 0.518), (0.0, -1.0), (0.254, 0.0, -0.254, 0.0), 20000.0, 20.0)
    assert wall.wrench(0.0, *HOME, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)
    # 2 mm into the wall at rest: both points push down with k * 2 mm
    fx, fy, mz = wall.wrench(0.0, 0.254, 0.520, 0.0, 0.0, 0.0, 0.0)
    assert (fx, fy, mz) == pytest.approx((0.0, -2 * 20000.0 * 0.002, 0.0), abs=1e-9)
    # leaving faster than the spring can follow: the damper would pull, the wall does not
    assert wall.wrench(0.0, 0.254, 0.5201, 0.0, 0.0, -50.0, 0.0) == (0.0, 0.0, 0.0)
    # entering: the damper adds to the spring
    assert wall.wrench(0.0, 0.254, 0.520, 0.0, 0.0, 0.1, 0.0)[1] == pytest.approx(-2 * (40.0 + 20.0 * 0.1))
    assert wall.potential_energy(0.0, 0.254, 0.520, 0.0) == pytest.approx(2 * 0.5 * 20000.0 * 0.002**2)


def test_tilted_end_effector_touches_with_one_corner_and_feels_a_moment():
    wall = WallContact((0.0, 0.518), (0.0, -1.0), (0.254, 0.0, -0.254, 0.0), 20000.0, 0.0)
    theta = 0.02  # point 1 (x = +0.254) rises by 0.254 sin(0.02) = 5.08 mm
    pen = wall.penetration((0.254, 0.515, theta))
    assert pen[0] == pytest.approx(0.515 + 0.254 * math.sin(theta) - 0.518)
    assert pen[1] < 0.0
    fx, fy, mz = wall.wrench(0.0, 0.254, 0.515, theta, 0.0, 0.0, 0.0)
    f = 20000.0 * pen[0]
    assert fy == pytest.approx(-f)
    # force -f y at the arm (0.254 cos, 0.254 sin) from the reference point: moment -f * 0.254 cos(theta)
    assert mz == pytest.approx(-f * 0.254 * math.cos(theta))


def _finite_difference_check(target, times, h=1e-6):
    """Velocity and acceleration returned by target(tau) are the derivatives of its pose."""
    for tau in times:
        p0, v0, a0 = (np.array(x) for x in target(tau))
        pp, vp, _ = (np.array(x) for x in target(tau + h))
        pm, vm, _ = (np.array(x) for x in target(tau - h))
        np.testing.assert_allclose((pp - pm) / (2 * h), v0, atol=1e-6)
        np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-4)


def test_operator_sine_trajectory_is_consistent_and_fades_in_from_the_entry_pose():
    op = Operator(HOME, (0.005, 0.004, 0.02), (0.3, 0.5, 0.7), "sine", (1e5, 1e5, 5e3), (600, 600, 30), 0.5)
    entry = (0.26, 0.50, 0.01)
    op.enter(2.0, entry)
    pose, vel, _ = op.motion(2.0)
    assert pose == pytest.approx(entry) and vel == pytest.approx((0.0, 0.0, 0.0))
    _finite_difference_check(op.target, [0.1, 0.3, 0.45, 0.8, 3.3])
    tau = 1.7
    pose, _, _ = op.target(tau)
    expected = [HOME[i] + a * math.sin(2 * math.pi * f * tau)
                for i, (a, f) in enumerate(zip((0.005, 0.004, 0.02), (0.3, 0.5, 0.7), strict=True))]
    assert pose == pytest.approx(expected, abs=1e-15)


def test_operator_ramps_move_one_axis_at_a_time():
    op = Operator(HOME, (0.004, 0.003, 0.02), (1.0, 0.5, 0.25), "ramps", (1e5, 1e5, 5e3), (0, 0, 0), 0.0)
    op.enter(0.0, HOME)
    offsets = np.array([np.array(op.target(t)[0]) - HOME for t in np.arange(0.0, 7.0, 0.01)])
    t = np.arange(0.0, 7.0, 0.01)
    moving = np.abs(offsets) > 1e-12
    assert not moving[t < 1.0][:, 1:].any()  # x first (1 s), y and theta still
    assert not moving[(t > 1.0) & (t < 3.0)][:, [0, 2]].any()  # then y (2 s)
    assert not moving[(t > 3.0) & (t < 7.0)][:, :2].any()  # then theta (4 s)
    assert np.max(offsets[:, 0]) == pytest.approx(0.004, abs=1e-4)
    assert np.min(offsets[:, 1]) == pytest.approx(-0.003, abs=1e-4)
    assert np.max(offsets[:, 2]) == pytest.approx(0.02, abs=1e-3)


def _pose_matrix(x, y, th):
    return np.array([[math.cos(th), -math.sin(th), x], [math.sin(th), math.cos(th), y], [0, 0, 1]])


def test_base_error_shows_the_fixture_through_the_inverse_of_the_base_error():
    error = (0.01, -0.005, 0.03)
    env = BaseError(error, 1.0, (1e5, 1e5, 5e3), (600, 600, 30))
    fixture = (0.26, 0.51, 0.02)
    env.enter(5.0, fixture)
    assert env.motion(5.0)[0] == pytest.approx(fixture)
    target, _, _ = env.motion(7.0)  # error fully applied
    seen = np.linalg.inv(_pose_matrix(*error)) @ _pose_matrix(*fixture)
    assert target == pytest.approx((seen[0, 2], seen[1, 2], math.atan2(seen[1, 0], seen[0, 0])), abs=1e-12)
    for tau in (0.2, 0.5, 0.9):
        ahead, behind = np.array(env.target(tau + 1e-6)[0]), np.array(env.target(tau - 1e-6)[0])
        np.testing.assert_allclose((ahead - behind) / 2e-6, env.target(tau)[1], atol=1e-7)


def test_coupling_wrench_is_spring_and_damper_towards_the_target():
    env = BaseError((0.0, 0.0, 0.0), 0.0, (1e5, 2e5, 5e3), (600, 700, 30))
    env.enter(0.0, HOME)
    fx, fy, mz = env.wrench(1.0, HOME[0] - 0.001, HOME[1] + 0.002, 0.01, 0.1, 0.0, -1.0)
    assert (fx, fy, mz) == pytest.approx((100.0 - 60.0, -400.0, -50.0 + 30.0))


def test_clamp_holds_the_entry_pose_or_the_configured_one():
    clamp = Clamp()
    clamp.enter(1.0, (0.3, 0.5, 0.01))
    assert clamp.motion(9.0) == ((0.3, 0.5, 0.01), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    fixed = Clamp(HOME)
    fixed.enter(1.0, (0.3, 0.5, 0.01))
    assert fixed.motion(2.0)[0] == HOME


def test_moving_base_error_is_the_static_error_plus_a_sinusoid_ramped_in():
    error, amplitude, frequency = (0.002, -0.001, 0.01), (0.003, 0.002, 0.02), (0.25, 0.5, 1.0)
    env = BaseError(error, 1.0, (1e5, 1e5, 5e3), (600, 600, 30), amplitude, frequency)
    env.enter(2.0, (0.26, 0.51, 0.02))
    assert env.base_pose_error(0.0) == (0.0, 0.0, 0.0)
    # after the ramp: e = E + A sin(2 pi f tau); at tau = 3 s: sin(1.5 pi) = -1, sin(3 pi) = 0, sin(6 pi) = 0
    assert env.base_pose_error(3.0) == pytest.approx((0.002 - 0.003, -0.001, 0.01), abs=1e-12)
    for tau in (0.3, 0.7, 2.2):  # the velocity is the derivative of the pose, through the ramp too
        ahead, behind = np.array(env.target(tau + 1e-6)[0]), np.array(env.target(tau - 1e-6)[0])
        np.testing.assert_allclose((ahead - behind) / 2e-6, env.target(tau)[1], atol=1e-7)


def test_moving_base_error_parameters_are_validated():
    settings = EnvironmentSettings.from_parameters({"base_error.amplitude": [0.001, 0.0, 0.0]})
    assert settings.base_error_amplitude == (0.001, 0.0, 0.0)
    with pytest.raises(EnvironmentConfigError, match=r"base_error.frequency\[2\]"):
        EnvironmentSettings.from_parameters({"base_error.frequency": [0.1, 0.1, -1.0]})
