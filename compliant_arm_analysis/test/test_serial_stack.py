"""Serial stack stiffness (Jung, Crane & Roberts) against the paper, finite differences and analytic cases."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from compliant_arm_analysis.serial_stack import (
    EquilibriumError,
    SerialStack,
    Spring,
    StackError,
    apply_twist,
    body_wrenches,
    check_equilibrium,
    check_stack,
    equilibrium_residual,
    holding_wrench,
    intermediate_residuals,
    move_stack,
    serial_stiffness,
    solve_equilibrium,
    solve_intermediate_bodies,
    spring_force_derivative,
    spring_wrench,
    stage_force_derivative,
    twist_between,
    two_stage_stiffness,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "jung_crane_roberts_2stage.yaml"
# Jung, Crane & Roberts, sec 5, as printed
PAPER_K = np.array([[0.0108, -0.0172, -0.0797], [-0.0172, 0.3447, 0.8351], [-0.0997, 0.8251, 2.6567]])
PAPER_W_EXT = np.array([0.01, -0.02, 0.03])
PAPER_DELTA_W = 1e-4 * np.array([0.5, 0.2, 0.4])
PAPER_TWIST = np.array([0.0077, -0.0012, 0.0007])


def paper_stack() -> SerialStack:
    document = yaml.safe_load(EXAMPLE.read_text())
    return SerialStack(tuple(
        tuple(Spring(s["k"], s["free_length"], s["base"], s["moving"]) for s in stage["springs"])
        for stage in document["stages"]))


BASE_X = np.array([-2.0, 0.0, 2.0])  # pivots of a stage on its lower body ...
MOVING_X = np.array([-0.5, -2.0, 1.5])  # ... and on its upper body: three crossing, inclined springs


def random_stack(rng: np.random.Generator, stages: int) -> SerialStack:
    """Bodies 2 units apart in y, pivots jittered by 0.3, free lengths within 3% of the lengths."""
    result = []
    for j in range(stages):
        stage = []
        for base_x, moving_x in zip(BASE_X, MOVING_X, strict=True):
            base = np.array([base_x, 2.0 * j]) + rng.uniform(-0.3, 0.3, 2)
            moving = np.array([moving_x, 2.0 * (j + 1)]) + rng.uniform(-0.3, 0.3, 2)
            length = np.hypot(*(moving - base))
            stage.append(Spring(rng.uniform(0.5, 2.0), length * rng.uniform(0.97, 1.03), base, moving))
        result.append(tuple(stage))
    return SerialStack(tuple(result))


def loaded_random_stack(seed: int, stages: int) -> tuple[SerialStack, np.ndarray]:
    """A random stack moved to its equilibrium under a random small load; returns it and the load."""
    rng = np.random.default_rng(seed)
    stack = random_stack(rng, stages)
    load = rng.uniform(-0.05, 0.05, 3)
    return move_stack(stack, solve_equilibrium(stack, load)), load


def finite_difference_stiffness(stack: SerialStack, step: float = 1e-5) -> np.ndarray:
    """Central differences of the holding wrench over twists of the last body, intermediates re-solved."""
    columns = []
    rest = np.zeros((stack.body_count, 3))
    for i in range(3):
        twist = np.zeros(3)
        twist[i] = step
        wrenches = []
        for sign in (1.0, -1.0):
            last = apply_twist(np.zeros(3), sign * twist)
            poses = solve_intermediate_bodies(stack, last, guess=rest)
            wrenches.append(holding_wrench(move_stack(stack, poses)))
        columns.append((wrenches[0] - wrenches[1]) / (2 * step))
    return np.array(columns).T


# ---------------------------------------------------------------------------------------------------
# The paper's numerical example


def test_paper_example_stiffness_matches_printed_matrix():
    np.testing.assert_allclose(serial_stiffness(paper_stack()), PAPER_K, rtol=0, atol=2e-4)


def test_paper_example_holds_the_papers_external_wrench_and_body_a_balances():
    stack = paper_stack()
    np.testing.assert_allclose(holding_wrench(stack), PAPER_W_EXT, rtol=0, atol=5e-5)
    (body_a,) = intermediate_residuals(stack)
    assert body_a.force_ratio < 1e-3 and body_a.moment_ratio < 1e-3  # 4-digit tables


def test_paper_example_asymmetry_equals_preload():
    k = serial_stiffness(paper_stack())
    assert k[2, 0] - k[0, 2] == pytest.approx(PAPER_W_EXT[1], abs=5e-5)
    assert k[2, 1] - k[1, 2] == pytest.approx(-PAPER_W_EXT[0], abs=5e-5)


def test_paper_small_wrench_gives_the_printed_twist_and_k_reproduces_it():
    stack = paper_stack()
    stiffness = serial_stiffness(stack)
    loaded = solve_equilibrium(stack, PAPER_W_EXT)
    pushed = solve_equilibrium(stack, PAPER_W_EXT + PAPER_DELTA_W, guess=loaded)
    twist = twist_between(loaded[-1], pushed[-1])
    np.testing.assert_allclose(twist, PAPER_TWIST, rtol=0, atol=5e-5)  # paper rounds to 4 decimals
    error = np.linalg.norm(stiffness @ twist - PAPER_DELTA_W) / np.linalg.norm(PAPER_DELTA_W)
    assert error < 0.03  # second-order terms; the moment row cancels ~40-fold


def test_paper_linearisation_error_shrinks_with_the_wrench():
    stack = paper_stack()
    loaded = solve_equilibrium(stack, PAPER_W_EXT)
    stiffness = serial_stiffness(move_stack(stack, loaded))
    errors = []
    for scale in (1.0, 0.01):
        pushed = solve_equilibrium(stack, PAPER_W_EXT + scale * PAPER_DELTA_W, guess=loaded)
        response = stiffness @ twist_between(loaded[-1], pushed[-1])
        errors.append(np.linalg.norm(response - scale * PAPER_DELTA_W) / (scale * np.linalg.norm(PAPER_DELTA_W)))
    assert errors[1] < 5e-4
    assert errors[1] == pytest.approx(0.01 * errors[0], rel=0.2)  # first-order remainder


# ---------------------------------------------------------------------------------------------------
# One spring: eq 24 against finite differences of eq 4


def test_spring_derivative_matches_finite_differences_of_the_spring_wrench():
    spring = Spring(0.7, 4.0, [0.4, 1.1], [1.3, 5.2])  # stretched: preloaded
    k_f, k_m = spring_force_derivative(spring)
    step = 1e-6

    def wrench_after(base_twist: np.ndarray, moving_twist: np.ndarray) -> np.ndarray:
        moved = move_stack(SerialStack(((spring,), (spring,))),
                           [apply_twist(np.zeros(3), base_twist), apply_twist(np.zeros(3), moving_twist)])
        return spring_wrench(moved.stages[1][0])  # stage 2: base on body 1, moving on body 2

    for i in range(3):
        d = np.zeros(3)
        d[i] = step
        moving_only = (wrench_after(np.zeros(3), d) - wrench_after(np.zeros(3), -d)) / (2 * step)
        rigid = (wrench_after(d, d) - wrench_after(-d, -d)) / (2 * step)  # relative twist zero
        np.testing.assert_allclose(moving_only, k_f[:, i], atol=1e-8)
        np.testing.assert_allclose(rigid, k_m[:, i], atol=1e-8)


def test_spring_matrices_structure():
    spring = Spring(0.5, 3.0, [0.0, 0.0], [0.0, 4.0])
    k_f, k_m = spring_force_derivative(spring)
    np.testing.assert_allclose(k_m, -k_m.T)  # eq 26 is skew
    f = spring_wrench(spring)
    np.testing.assert_allclose(f, [0.0, 0.5, 0.0])
    assert k_f[2, 0] - k_f[0, 2] == pytest.approx(f[1])
    assert k_f[2, 1] - k_f[1, 2] == pytest.approx(-f[0])
    # axial 0.5 along y; transverse k (1 - l0/l) = 0.125 along x
    assert k_f[1, 1] == pytest.approx(0.5) and k_f[0, 0] == pytest.approx(0.125)


# ---------------------------------------------------------------------------------------------------
# N stages


@pytest.mark.parametrize("stages", [1, 2, 3])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_stiffness_matches_finite_differences_of_the_solver(stages, seed):
    stack, _ = loaded_random_stack(seed, stages)
    stiffness = serial_stiffness(stack)
    np.testing.assert_allclose(stiffness, finite_difference_stiffness(stack),
                               rtol=0, atol=1e-8 * np.max(np.abs(stiffness)))
    assert not np.allclose(stiffness, stiffness.T, atol=1e-4)  # preloaded, so it must be asymmetric


@pytest.mark.parametrize("stages", [1, 2, 3])
def test_asymmetry_is_the_holding_wrench_exactly(stages):
    stack, load = loaded_random_stack(10 + stages, stages)
    stiffness = serial_stiffness(stack)
    np.testing.assert_allclose(holding_wrench(stack), load, atol=1e-10)
    assert stiffness[2, 0] - stiffness[0, 2] == pytest.approx(load[1], abs=1e-10)
    assert stiffness[2, 1] - stiffness[1, 2] == pytest.approx(-load[0], abs=1e-10)


def test_two_stages_reduce_to_eq_31():
    stack, _ = loaded_random_stack(4, 2)
    k_f_lower, _ = stage_force_derivative(stack.stages[0])
    k_f_upper, k_m_upper = stage_force_derivative(stack.stages[1])
    np.testing.assert_allclose(serial_stiffness(stack), two_stage_stiffness(k_f_lower, k_f_upper, k_m_upper),
                               rtol=1e-12, atol=1e-12)


def test_one_stage_is_the_sum_of_its_spring_matrices():
    stack, _ = loaded_random_stack(5, 1)
    total = sum(spring_force_derivative(s)[0] for s in stack.stages[0])
    np.testing.assert_allclose(serial_stiffness(stack), total)


def test_unloaded_stages_add_compliances():
    rng = np.random.default_rng(7)
    raw = random_stack(rng, 3)
    relaxed = SerialStack(tuple(tuple(Spring(s.stiffness, np.hypot(*(s.moving - s.base)), s.base, s.moving)
                                      for s in stage) for stage in raw.stages))
    stage_k = [stage_force_derivative(stage)[0] for stage in relaxed.stages]
    expected = np.linalg.inv(sum(np.linalg.inv(k) for k in stage_k))
    stiffness = serial_stiffness(relaxed)
    np.testing.assert_allclose(stiffness, expected, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(stiffness, stiffness.T, atol=1e-12)


# ---------------------------------------------------------------------------------------------------
# Equilibrium solver and poses


def test_solver_balances_every_body_under_the_load():
    rng = np.random.default_rng(21)
    stack = random_stack(rng, 3)
    load = np.array([0.05, -0.08, 0.02])
    moved = move_stack(stack, solve_equilibrium(stack, load))
    wrenches = body_wrenches(moved)
    np.testing.assert_allclose(wrenches[:-1], 0.0, atol=1e-10)
    np.testing.assert_allclose(wrenches[-1], load, atol=1e-10)
    assert np.max(np.abs(body_wrenches(stack)[:-1])) > 0.01  # the start was far from balanced


def test_solver_keeps_a_balanced_stack_where_it_is():
    stack, load = loaded_random_stack(8, 2)
    np.testing.assert_allclose(solve_equilibrium(stack, load), 0.0, atol=1e-10)


def test_solver_reports_a_load_the_stack_cannot_carry():
    # one spring pivoted on the ground has no moment about its ground pivot, whatever its pose
    stack = SerialStack(((Spring(1.0, 1.0, [0.0, 0.0], [0.0, 1.0]),),))
    with pytest.raises(EquilibriumError, match="no static equilibrium found for the stack"):
        solve_equilibrium(stack, [0.0, 0.0, 1.0])


def test_solver_tangent_matches_finite_differences_away_from_the_given_pose():
    rng = np.random.default_rng(31)
    stack = random_stack(rng, 2)
    poses = rng.uniform(-0.2, 0.2, (2, 3))
    load = np.array([0.01, 0.02, -0.03])
    _, jacobian = equilibrium_residual(stack, poses, load, slice(None))
    step = 1e-6
    for i in range(6):
        d = np.zeros(6)
        d[i] = step
        plus, _ = equilibrium_residual(stack, poses + d.reshape(2, 3), load, slice(None))
        minus, _ = equilibrium_residual(stack, poses - d.reshape(2, 3), load, slice(None))
        np.testing.assert_allclose(jacobian[:, i], (plus - minus) / (2 * step), atol=1e-8)


def test_twist_round_trip():
    pose = np.array([0.3, -1.2, 0.4])
    twist = np.array([0.02, 0.05, -0.1])
    np.testing.assert_allclose(twist_between(pose, apply_twist(pose, twist)), twist, atol=1e-15)
    # the body point at the origin moves by (dx, dy): rotation about the origin, then the shift
    point_on_body = np.zeros(2)
    moved = apply_twist(np.zeros(3), twist)
    np.testing.assert_allclose(moved[:2] + point_on_body, twist[:2])


# ---------------------------------------------------------------------------------------------------
# Refusals


def three_springs(points: list[tuple[list[float], list[float]]]) -> SerialStack:
    return SerialStack((tuple(Spring(1.0, 1.0, b, m) for b, m in points),))


def test_zero_length_spring_is_refused_by_name():
    stack = paper_stack()
    bad = stack.stages[1][2]
    stages = (stack.stages[0], stack.stages[1][:2] + (Spring(bad.stiffness, 1.0, bad.base, bad.base),))
    with pytest.raises(StackError, match="stage 2 spring 3: base and moving points coincide"):
        check_stack(SerialStack(stages), 0.005)


def test_parallel_stage_is_refused():
    stack = three_springs([([0, 0], [0, 1]), ([1, 0], [1, 1]), ([2, 0], [2, 1])])
    with pytest.raises(StackError, match="stage 1: all its springs are parallel"):
        check_stack(stack, 0.005)


def test_concurrent_stage_is_refused_with_the_common_point():
    stack = three_springs([([-1, 0], [0, 2]), ([1, 0], [0, 2]), ([0, 0], [0, 3])])
    with pytest.raises(StackError, match=r"stage 1: all its springs pass through one point \(0, 2\)"):
        check_stack(stack, 0.005)


def test_too_few_springs_are_refused():
    stack = SerialStack(((Spring(1, 1, [0, 0], [0, 1]), Spring(1, 1, [1, 0], [0, 1])),))
    with pytest.raises(StackError, match="stage 1 has 2 spring"):
        check_stack(stack, 0.005)


def test_non_positive_stiffness_is_refused():
    stack = SerialStack(((Spring(1, 1, [0, 0], [0, 1]), Spring(0, 1, [1, 0], [0, 1]),
                          Spring(1, 1, [2, 0], [3, 1])),))
    with pytest.raises(StackError, match="stage 1 spring 2: k must be positive"):
        check_stack(stack, 0.005)


def test_unbalanced_intermediate_body_is_refused_with_its_share():
    stack = paper_stack()
    spring = stack.stages[1][0]
    heavier = Spring(2 * spring.stiffness, spring.free_length, spring.base, spring.moving)
    unbalanced = SerialStack((stack.stages[0], (heavier,) + stack.stages[1][1:]))
    (residual,) = intermediate_residuals(unbalanced)
    # doubling spring 4 adds its own force (0.0935) to body A's residual
    assert residual.force_ratio == pytest.approx(np.hypot(*spring_wrench(spring)[:2]) / residual.largest_force,
                                                 rel=0.01)
    with pytest.raises(StackError, match=r"body 1 is not in equilibrium: residual force .* is 50(\.\d+)?% .*"
                                         r"tolerance 0.5%"):
        check_equilibrium(unbalanced, 0.005)
