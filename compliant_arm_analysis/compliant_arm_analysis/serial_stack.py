"""Stiffness of planar compliant parallel stages stacked in series (Jung, Crane & Roberts).

Planar screw coordinates throughout: a wrench is (fx, fy, m) with the moment about the inertial
origin; a twist is (dx, dy, dphi) with (dx, dy) the displacement of the body point that is at the
inertial origin. Their product is work. Stage j joins body j-1 to body j (body 0 is ground); a spring's
base point sits on body j-1 and its moving point on body j. A spring's wrench f = k (l - l0) $ (eq 4)
with S from base to moving point is the wrench the springs of a stage need from outside on their moving
body: stage sums F_j balance as F_1 = F_2 = ... = F_N = w_ext (eq 2).

A pose (x, y, phi) is the rigid motion p -> R(phi) p + (x, y) of a body away from the points as given.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

E3 = np.array([0.0, 0.0, 1.0])
SINGULAR_STAGE_RATIO = 1e-9  # smallest / largest singular value of a stage's scaled line screws
ZERO_LENGTH_RATIO = 1e-9  # spring length / size of the stack below which the spring has no direction
SINGULAR_CONDITION = 1e12  # condition number of the intermediate bodies' tangent that counts as singular
SOLVER_RESIDUAL_RATIO = 1e-10  # converged when every residual is below this share of the largest k * l


class StackError(ValueError):
    """A serial stack that cannot be analysed; the message names the stage, spring or body."""


class EquilibriumError(StackError):
    """The equilibrium solver did not find a static pose."""


@dataclass(frozen=True)
class Spring:
    """Line spring of stiffness k and free length l0 from a base point to a moving point (inertial frame)."""

    stiffness: float
    free_length: float
    base: np.ndarray
    moving: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "stiffness", float(self.stiffness))
        object.__setattr__(self, "free_length", float(self.free_length))
        for name in ("base", "moving"):
            point = np.array(getattr(self, name), dtype=float)
            if point.shape != (2,):
                raise StackError(f"spring {name} must be an (x, y) pair, got shape {point.shape}")
            point.setflags(write=False)
            object.__setattr__(self, name, point)


Stage = tuple[Spring, ...]


@dataclass(frozen=True)
class SerialStack:
    """Stages ground -> body 1 -> ... -> body N, every point in the inertial frame at the current pose."""

    stages: tuple[Stage, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "stages", tuple(tuple(stage) for stage in self.stages))

    @property
    def body_count(self) -> int:
        return len(self.stages)


# ---------------------------------------------------------------------------------------------------
# One spring


def cross2(a: np.ndarray, b: np.ndarray) -> float:
    """z component of the planar cross product a x b."""
    return float(a[0] * b[1] - a[1] * b[0])


def line_screw(point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Planar line screw [S; r x S] along direction through point."""
    # Jung, Crane & Roberts, eq 5
    return np.array([direction[0], direction[1], cross2(point, direction)])


def spring_axis(spring: Spring) -> tuple[float, np.ndarray, np.ndarray]:
    """Length l, unit vector S from base to moving point and its normal dS/dtheta = k x S."""
    # Jung, Crane & Roberts, eq 4, eq 8
    offset = spring.moving - spring.base
    length = float(np.hypot(offset[0], offset[1]))
    axis = offset / length
    return length, axis, np.array([-axis[1], axis[0]])


def spring_wrench(spring: Spring) -> np.ndarray:
    """f = k (l - l0) $: the wrench the spring needs from outside on its moving body."""
    # Jung, Crane & Roberts, eq 4
    length, axis, _ = spring_axis(spring)
    return spring.stiffness * (length - spring.free_length) * line_screw(spring.base, axis)


def spring_force_derivative(spring: Spring) -> tuple[np.ndarray, np.ndarray]:
    """[K_F], [K_M] with delta f = [K_F] (D_moving - D_base) + [K_M] D_base (eq 24)."""
    length, axis, normal = spring_axis(spring)
    axial = line_screw(spring.base, axis)
    transverse = line_screw(spring.base, normal)  # dS/dtheta through the base point, eq 9
    transverse_moving = line_screw(spring.moving, normal)  # the same line through P2, eq 12
    # Jung, Crane & Roberts, eq 25; l dtheta = transverse_moving . (relative twist) by eq 11, so the row
    # factor is the eq 12 screw (moment about P2) - this makes K non-symmetric under preload.
    k_f = spring.stiffness * (np.outer(axial, axial) + (1.0 - spring.free_length / length)
                              * np.outer(transverse, transverse_moving))
    # Jung, Crane & Roberts, eq 26
    moving_base = np.outer(transverse, E3)
    k_m = spring.stiffness * (length - spring.free_length) * (moving_base - moving_base.T)
    return k_f, k_m


# ---------------------------------------------------------------------------------------------------
# Stages and the stack at its current pose


def stage_wrench(stage: Stage) -> np.ndarray:
    """Sum of the stage's spring wrenches: what its moving body needs from above."""
    # Jung, Crane & Roberts, eq 2
    return np.sum([spring_wrench(spring) for spring in stage], axis=0)


def stage_force_derivative(stage: Stage) -> tuple[np.ndarray, np.ndarray]:
    """Stage sums [K_F]_R and [K_M]_R of the spring matrices."""
    # Jung, Crane & Roberts, eq 27, eq 28
    pairs = [spring_force_derivative(spring) for spring in stage]
    return np.sum([p[0] for p in pairs], axis=0), np.sum([p[1] for p in pairs], axis=0)


def holding_wrench(stack: SerialStack) -> np.ndarray:
    """External wrench on the last body that holds the stack at its pose (w_ext)."""
    # Jung, Crane & Roberts, eq 2
    return stage_wrench(stack.stages[-1])


def body_wrenches(stack: SerialStack) -> np.ndarray:
    """(N, 3) external wrench each body needs for equilibrium: F_j - F_{j+1}, and F_N on the last."""
    # Jung, Crane & Roberts, eq 2 (zero rows = intermediate bodies in equilibrium)
    stage_sums = np.array([stage_wrench(stage) for stage in stack.stages])
    above = np.vstack([stage_sums[1:], np.zeros((1, 3))])
    return stage_sums - above


def tangent_stiffness(stack: SerialStack) -> np.ndarray:
    """(3N, 3N) map from the twists of all bodies to the change of their external wrenches."""
    # Jung, Crane & Roberts, eq 24, eq 30: stage j gives delta F_j = K_F (D_j - D_{j-1}) + K_M D_{j-1}
    count = stack.body_count
    tangent = np.zeros((3 * count, 3 * count))
    # 0-based here: stages[j] joins body j-1 (ground for j = 0) to body j, whose rows/columns are 3j..3j+2.
    # Body j needs F_j - F_{j+1} from outside, so delta F_j enters body j's rows with + and body j-1's with -.
    for j, stage in enumerate(stack.stages):
        k_f, k_m = stage_force_derivative(stage)
        upper = slice(3 * j, 3 * j + 3)
        tangent[upper, upper] += k_f
        if j == 0:
            continue
        lower = slice(3 * j - 3, 3 * j)
        tangent[upper, lower] += k_m - k_f
        tangent[lower, upper] -= k_f
        tangent[lower, lower] -= k_m - k_f
    return tangent


def two_stage_stiffness(k_f_lower: np.ndarray, k_f_upper: np.ndarray,
                        k_m_upper: np.ndarray) -> np.ndarray:
    """K = [K_F]_RL ([K_F]_RL + [K_F]_RU - [K_M]_RU)^-1 [K_F]_RU for two stages."""
    # Jung, Crane & Roberts, eq 31
    return k_f_lower @ np.linalg.solve(k_f_lower + k_f_upper - k_m_upper, k_f_upper)


def condense_to_last_body(tangent: np.ndarray) -> np.ndarray:
    """Schur complement that eliminates the twists of the unloaded intermediate bodies."""
    # Jung, Crane & Roberts, sec 6 (eq 31 for any number of stages): rows of bodies 1..N-1 are
    # delta w = 0, solve them for their twists and substitute into the last body's row.
    if tangent.shape[0] == 3:
        return tangent.copy()
    inner, last = slice(0, -3), slice(-3, None)
    inner_block = tangent[inner, inner]
    condition = np.linalg.cond(inner_block)
    if not np.isfinite(condition) or condition > SINGULAR_CONDITION:
        raise StackError(f"the intermediate bodies' tangent stiffness is singular (condition number "
                         f"{condition:.3g}): the stack buckles or has a free motion at this pose")
    return tangent[last, last] - tangent[last, inner] @ np.linalg.solve(inner_block, tangent[inner, last])


def serial_stiffness(stack: SerialStack) -> np.ndarray:
    """3x3 K with delta w_ext = K delta D of the last body, intermediate bodies kept in equilibrium."""
    # Jung, Crane & Roberts, eq 1, eq 31 generalised to N stages (sec 6)
    return condense_to_last_body(tangent_stiffness(stack))


# ---------------------------------------------------------------------------------------------------
# Checks of a given stack


def stack_size(stack: SerialStack) -> float:
    """Largest coordinate magnitude of any point (1 for a stack at the origin)."""
    points = [p for stage in stack.stages for s in stage for p in (s.base, s.moving)]
    return max(1.0, float(np.max(np.abs(points))))


def check_spring_values(stack: SerialStack) -> None:
    """Refuse non-finite or non-physical numbers and zero-length springs, naming the spring."""
    if not stack.stages:
        raise StackError("the stack has no stages")
    named = [(f"stage {j} spring {i}", spring) for j, stage in enumerate(stack.stages, start=1)
             for i, spring in enumerate(stage, start=1)]
    for j, stage in enumerate(stack.stages, start=1):
        if not stage:
            raise StackError(f"stage {j} has no springs")
    for where, spring in named:
        numbers = np.concatenate([[spring.stiffness, spring.free_length], spring.base, spring.moving])
        if not np.all(np.isfinite(numbers)):
            raise StackError(f"{where}: values must be finite numbers")
        if spring.stiffness <= 0.0:
            raise StackError(f"{where}: k must be positive, got {spring.stiffness:g}")
        if spring.free_length < 0.0:
            raise StackError(f"{where}: free_length must be >= 0, got {spring.free_length:g}")
    min_length = ZERO_LENGTH_RATIO * stack_size(stack)
    for where, spring in named:
        if np.hypot(*(spring.moving - spring.base)) <= min_length:
            raise StackError(f"{where}: base and moving points coincide (zero length)")


def pivot_centre_and_radius(points: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
    """Centroid of pivot points and their largest distance from it (a length scale, >= tiny)."""
    stacked = np.asarray(points, dtype=float)
    centre = stacked.mean(axis=0)
    radius = float(np.max(np.hypot(*(stacked - centre).T)))
    return centre, max(radius, np.finfo(float).tiny)


def stage_screw_rank(stage: Stage) -> int:
    """Rank of the stage's line screws (eq 5), moments taken about its pivots' centroid and scaled."""
    centre, radius = pivot_centre_and_radius([p for s in stage for p in (s.base, s.moving)])
    screws = []
    for spring in stage:
        _, axis, _ = spring_axis(spring)
        screw = line_screw(spring.base - centre, axis)
        screws.append(screw / np.array([1.0, 1.0, radius]))
    singular = np.linalg.svd(np.array(screws), compute_uv=False)
    return int(np.sum(singular > SINGULAR_STAGE_RATIO * singular[0]))


def check_stage_geometry(stack: SerialStack) -> None:
    """Refuse a stage whose springs are all parallel or all concurrent (singular stage)."""
    for j, stage in enumerate(stack.stages, start=1):
        if len(stage) < 3:
            raise StackError(f"stage {j} has {len(stage)} spring(s): a planar stage needs at least 3 "
                             "springs that are neither all parallel nor all concurrent")
        if stage_screw_rank(stage) >= 3:
            continue
        axes = np.array([spring_axis(s)[1] for s in stage])
        if np.all(np.abs(axes[:, 0] * axes[0, 1] - axes[:, 1] * axes[0, 0]) < 1e-9):
            raise StackError(f"stage {j}: all its springs are parallel, so the stage is singular "
                             "(no stiffness across them)")
        point = concurrency_point(stage)
        raise StackError(f"stage {j}: all its springs pass through one point ({point[0]:.6g}, "
                         f"{point[1]:.6g}), so the stage is singular (no stiffness about that point)")


def concurrency_point(stage: Stage) -> np.ndarray:
    """Least-squares common point of the springs' lines (normal . p = normal . base)."""
    normals = np.array([spring_axis(s)[2] for s in stage])
    offsets = np.array([n @ s.base for n, s in zip(normals, stage, strict=True)])
    return np.linalg.lstsq(normals, offsets, rcond=None)[0]


@dataclass(frozen=True)
class BodyResidual:
    """Out-of-balance wrench of an intermediate body and its size relative to its spring forces."""

    body: int
    wrench: np.ndarray  # moment about the inertial origin
    force_ratio: float  # |residual force| / largest spring force on the body
    moment_ratio: float  # |residual moment about the pivots' centroid| / (largest force * pivot radius)
    largest_force: float


def intermediate_residuals(stack: SerialStack) -> list[BodyResidual]:
    """Equilibrium residual of bodies 1..N-1, scaled by the spring forces acting on each."""
    wrenches = body_wrenches(stack)
    residuals = []
    for j in range(stack.body_count - 1):  # body j+1 between stage j+1 (below) and stage j+2 (above)
        below, above = stack.stages[j], stack.stages[j + 1]
        points = [s.moving for s in below] + [s.base for s in above]
        centre, radius = pivot_centre_and_radius(points)
        forces = [np.hypot(*spring_wrench(s)[:2]) for s in (*below, *above)]
        largest = max(max(forces), np.finfo(float).tiny)
        wrench = wrenches[j]
        moment_about_centre = wrench[2] - cross2(centre, wrench[:2])
        residuals.append(BodyResidual(body=j + 1, wrench=wrench,
                                      force_ratio=float(np.hypot(*wrench[:2]) / largest),
                                      moment_ratio=float(abs(moment_about_centre) / (largest * radius)),
                                      largest_force=float(largest)))
    return residuals


def check_equilibrium(stack: SerialStack, tolerance: float) -> list[BodyResidual]:
    """Refuse a stack whose intermediate bodies are out of balance by more than tolerance (a ratio)."""
    residuals = intermediate_residuals(stack)
    for r in residuals:
        if r.force_ratio > tolerance:
            raise StackError(
                f"body {r.body} is not in equilibrium: residual force ({r.wrench[0]:.4g}, "
                f"{r.wrench[1]:.4g}) is {100 * r.force_ratio:.3g}% of the largest spring force "
                f"{r.largest_force:.4g} on it (tolerance {100 * tolerance:.3g}%)")
        if r.moment_ratio > tolerance:
            raise StackError(
                f"body {r.body} is not in equilibrium: residual moment is {100 * r.moment_ratio:.3g}% "
                f"of its largest spring force times its pivot radius (tolerance {100 * tolerance:.3g}%)")
    return residuals


def check_stack(stack: SerialStack, tolerance: float) -> list[BodyResidual]:
    """All checks a given stack must pass before its stiffness means anything."""
    check_spring_values(stack)
    check_stage_geometry(stack)
    return check_equilibrium(stack, tolerance)


# ---------------------------------------------------------------------------------------------------
# Poses, twists and the equilibrium solver


def rotation(angle: float) -> np.ndarray:
    """2x2 rotation matrix."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def move_point(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Image R(phi) p + (x, y) of a point under a pose."""
    return rotation(pose[2]) @ point + pose[:2]


def move_stack(stack: SerialStack, poses: np.ndarray) -> SerialStack:
    """The stack with body j moved by poses[j-1] (points as given = all poses zero)."""
    poses = np.asarray(poses, dtype=float).reshape(stack.body_count, 3)
    ground = np.zeros(3)
    stages = []
    for j, stage in enumerate(stack.stages):
        base_pose, moving_pose = (poses[j - 1] if j else ground), poses[j]
        stages.append(tuple(Spring(s.stiffness, s.free_length, move_point(base_pose, s.base),
                                   move_point(moving_pose, s.moving)) for s in stage))
    return SerialStack(tuple(stages))


def pose_jacobian(pose: np.ndarray) -> np.ndarray:
    """d(twist)/d(pose): the body point at the origin moves by d(x, y) + dphi k x (-(x, y))."""
    # Jung, Crane & Roberts, eq 7
    return np.array([[1.0, 0.0, pose[1]], [0.0, 1.0, -pose[0]], [0.0, 0.0, 1.0]])


def twist_between(pose_from: np.ndarray, pose_to: np.ndarray) -> np.ndarray:
    """Finite twist taking pose_from to pose_to: displacement of the body point at the origin, dphi."""
    turn = pose_to[2] - pose_from[2]
    shift = pose_to[:2] - rotation(turn) @ pose_from[:2]
    return np.array([shift[0], shift[1], turn])


def apply_twist(pose: np.ndarray, twist: np.ndarray) -> np.ndarray:
    """Pose after turning by dphi about the origin and shifting by (dx, dy) (inverse of twist_between)."""
    shift = rotation(twist[2]) @ pose[:2] + twist[:2]
    return np.array([shift[0], shift[1], pose[2] + twist[2]])


def spring_force_scale(stack: SerialStack) -> float:
    """Force scale for solver tolerances: the largest k * l of the stack's springs."""
    return max(s.stiffness * np.hypot(*(s.moving - s.base)) for stage in stack.stages for s in stage)


def solve_poses(residual_and_jacobian: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
                guess: np.ndarray, force_scale: float, what: str) -> np.ndarray:
    """Powell hybrid root finder with the analytic tangent, then check the residual ourselves."""
    solution = root(residual_and_jacobian, guess, jac=True, method="hybr", options={"xtol": 1e-14})
    residual, _ = residual_and_jacobian(solution.x)
    worst = float(np.max(np.abs(residual))) if residual.size else 0.0
    if not np.all(np.isfinite(solution.x)) or worst > SOLVER_RESIDUAL_RATIO * force_scale:
        raise EquilibriumError(f"no static equilibrium found for {what}: largest residual {worst:.3g} "
                               f"({solution.message})")
    return solution.x


def equilibrium_residual(stack: SerialStack, poses: np.ndarray, wrench: np.ndarray,
                         free_bodies: slice) -> tuple[np.ndarray, np.ndarray]:
    """Residual body wrenches minus applied ones, and its Jacobian with respect to the free poses."""
    # Jung, Crane & Roberts, eq 2, eq 24
    moved = move_stack(stack, poses)
    applied = np.zeros((stack.body_count, 3))
    applied[-1] = wrench
    residual = (body_wrenches(moved) - applied)[free_bodies].ravel()
    chain = np.zeros((3 * stack.body_count, 3 * stack.body_count))
    for j, pose in enumerate(poses):
        chain[3 * j:3 * j + 3, 3 * j:3 * j + 3] = pose_jacobian(pose)
    jacobian = tangent_stiffness(moved) @ chain
    rows = np.arange(3 * stack.body_count).reshape(-1, 3)[free_bodies].ravel()
    return residual, jacobian[np.ix_(rows, rows)]


def solve_equilibrium(stack: SerialStack, wrench: Sequence[float],
                      guess: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) poses of all bodies in static equilibrium under wrench on the last body (paper sec 5)."""
    # Jung, Crane & Roberts, eq 2 solved numerically, as the paper's check of eq 31
    count, wrench = stack.body_count, np.asarray(wrench, dtype=float)
    start = np.zeros((count, 3)) if guess is None else np.asarray(guess, dtype=float)

    def residual_and_jacobian(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return equilibrium_residual(stack, x.reshape(count, 3), wrench, slice(None))

    found = solve_poses(residual_and_jacobian, start.ravel(), spring_force_scale(stack), "the stack")
    return found.reshape(count, 3)


def solve_intermediate_bodies(stack: SerialStack, last_pose: Sequence[float],
                              guess: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) poses with the last body held at last_pose and bodies 1..N-1 in equilibrium."""
    # Jung, Crane & Roberts, eq 2 for the intermediate bodies only
    count, last_pose = stack.body_count, np.asarray(last_pose, dtype=float)
    if count == 1:
        return last_pose.reshape(1, 3).copy()
    start = np.zeros((count - 1, 3)) if guess is None else np.asarray(guess, dtype=float)[:count - 1]

    def residual_and_jacobian(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = np.vstack([x.reshape(count - 1, 3), last_pose])
        return equilibrium_residual(stack, poses, np.zeros(3), slice(0, count - 1))

    found = solve_poses(residual_and_jacobian, start.ravel(), spring_force_scale(stack),
                        "the intermediate bodies")
    return np.vstack([found.reshape(count - 1, 3), last_pose])
