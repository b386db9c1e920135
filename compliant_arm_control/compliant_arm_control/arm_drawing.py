"""What a picture of the arm shows, as plain geometry in `arm_base` (numpy only): the markers and the reports draw it.

Every point comes from the estimator's own kinematics (controller_core.PoseWrenchEstimator: forward
kinematics, Sugar & Kumar 2002 eq 1–5, and W = -B F, eq 41), so the picture is the pose and wrench that
`ee_pose` / `ee_wrench` carry, not a second implementation.

Stiffness ellipse: the translational force ellipse {K_tt u : |u| = 1} of the 2x2 block K_tt = K[:2, :2]
(symmetric part), i.e. the force change for every unit displacement of the reference point with θ held.
Its semi-axes lie along the eigenvectors of K_tt with lengths |λ_i| (N/m), times a drawing scale [m per
N/m]. The block (not the Schur complement with θ free) is drawn because it is what Kxx, Kxy and Kyy of
Table 1 and of `cartesian_stiffness` are, so the picture reads the same numbers the user sets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .arm_config import ArmConfig
from .kinematics import ForwardKinematics, moving_pivot_positions
from .pose_wrench import PoseWrenchEstimator
from .transmission import DEFAULT_MAX_CONDITION, condition_number

# Colours (r, g, b) of the force map: zero force grey, compression red, extension blue (eq 23 signs).
ZERO_FORCE_COLOUR = (0.62, 0.62, 0.62)
COMPRESSION_COLOUR = (0.86, 0.12, 0.10)
EXTENSION_COLOUR = (0.10, 0.35, 0.90)
SATURATED_COLOUR = (1.0, 0.78, 0.0)  # a limb whose setpoint was clamped (stroke or speed)


@dataclass(frozen=True)
class DrawingScales:
    """How physical quantities become lengths in the picture."""

    force_range: float  # |F| [N] drawn with the full compression / extension colour
    spring_length: float = 0.08  # drawn length of an unloaded spring [m]
    deflection_scale: float = 5.0  # drawn spring shortening per metre of compression [1]
    coils: int = 6  # zig-zags of the drawn spring

    @classmethod
    def for_arm(cls, config: ArmConfig, **overrides) -> DrawingScales:
        """force_range = K_act × half the stroke (the spring force of a half-stroke deflection), unless given."""
        if not overrides.get("force_range", 0.0) > 0.0:
            overrides["force_range"] = default_force_range(config)
        return cls(**overrides)


def default_force_range(config: ArmConfig) -> float:
    """max K_act × (stroke_max - stroke_min) / 2 [N]: the colour map's full scale."""
    limbs = config.limbs
    return float(np.max(limbs.spring_stiffness)) * 0.5 * (limbs.stroke_max - limbs.stroke_min)


@dataclass(frozen=True)
class LimbDrawing:
    """One limb: ground pivot G, moving pivot P, the drawn spring S -> P, the stroke limits on its line."""

    ground: np.ndarray  # (2,) [m]
    moving: np.ndarray  # (2,) [m]
    force: float  # F_i [N], positive in compression (eq 23)
    deflection: float  # F_i / K_act [m], positive in compression
    spring: np.ndarray  # (n, 2) zig-zag from the spring's actuator end to P [m]
    stroke_ends: np.ndarray  # (2, 2) where P sits with an unloaded spring at r_min and r_max [m]


@dataclass(frozen=True)
class ArmPicture:
    """The arm at one limb state."""

    pose: tuple[float, float, float]  # X = (x, y, θ), as ee_pose
    wrench: tuple[float, float, float]  # external wrench (fx, fy, mz), as ee_wrench
    limbs: tuple[LimbDrawing, LimbDrawing, LimbDrawing]
    link: np.ndarray  # (4, 2) closed outline P1 -> P2 -> P3 -> P1 of the moving link [m]


def force_colour(force: float, force_range: float, saturated: bool = False) -> tuple[float, float, float]:
    """Colour of a limb force: grey at 0, red at +force_range (compression), blue at -force_range."""
    if saturated:
        return SATURATED_COLOUR
    t = max(-1.0, min(1.0, force / force_range)) if math.isfinite(force) else 0.0
    end = COMPRESSION_COLOUR if t > 0.0 else EXTENSION_COLOUR
    s = abs(t)
    return tuple(z + s * (e - z) for z, e in zip(ZERO_FORCE_COLOUR, end, strict=True))  # type: ignore[return-value]


def spring_zigzag(start: np.ndarray, end: np.ndarray, coils: int, width: float) -> np.ndarray:
    """Zig-zag line from start to end: 2 coils + 2 points, alternating ±width/2 across the line."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    along = end - start
    length = float(np.hypot(*along))
    normal = np.array([-along[1], along[0]]) / length if length > 0.0 else np.zeros(2)
    steps = 2 * coils
    t = np.concatenate([[0.0], (np.arange(steps) + 0.5) / steps, [1.0]])
    side = np.concatenate([[0.0], np.where(np.arange(steps) % 2 == 0, 0.5, -0.5), [0.0]]) * width
    return start + t[:, None] * along + side[:, None] * normal


class ArmDrawer:
    """Limb states -> ArmPicture with the wrench estimator's own core (one instance per arm config)."""

    def __init__(self, config: ArmConfig, scales: DrawingScales | None = None) -> None:
        self.config = config
        self.scales = scales or DrawingScales.for_arm(config)
        self._estimator = PoseWrenchEstimator(config)
        limbs = config.limbs
        self._k_act = np.asarray(limbs.spring_stiffness, float)
        self._stroke_lengths = np.stack([limbs.free_length + limbs.stroke_min, limbs.free_length + limbs.stroke_max])

    def picture(self, lengths: Sequence[float], forces: Sequence[float]) -> ArmPicture:
        """The arm at limb lengths l [m] and forces F [N]; KinematicsError when no assembly has these lengths."""
        # Sugar & Kumar 2002, eq 1–5 (pose) and eq 41 (wrench), exactly as wrench_estimator computes them
        forces = [float(v) for v in forces]
        pose, wrench = self._estimator.estimate([float(v) for v in lengths], forces)
        return self._compose(pose, wrench, forces)

    def picture_of_state(self, names: Sequence[str], positions: Sequence[float],
                         efforts: Sequence[float]) -> ArmPicture:
        """The arm at one limb_states sample, checked as wrench_estimator checks it (safety.InvalidLimbState)."""
        pose, wrench = self._estimator.from_limb_state(names, positions, efforts)
        order = [list(names).index(n) for n in ("limb_1", "limb_2", "limb_3")]
        return self._compose(pose, wrench, [float(efforts[i]) for i in order])

    def _compose(self, pose: Sequence[float], wrench: Sequence[float], forces: Sequence[float]) -> ArmPicture:
        geometry = self.config.geometry
        moving = moving_pivot_positions(geometry, pose)
        ground = np.asarray(geometry.ground_pivots, float)
        scales = self.scales
        limbs = []
        for i in range(3):
            delta = moving[i] - ground[i]
            u = delta / np.hypot(*delta)
            force = float(forces[i])
            deflection = force / float(self._k_act[i])  # Sugar & Kumar 2002, eq 23: F = K_act (r + d - l)
            drawn = max(0.2 * scales.spring_length, scales.spring_length - scales.deflection_scale * deflection)
            spring = spring_zigzag(moving[i] - drawn * u, moving[i], scales.coils, 0.25 * scales.spring_length)
            ends = ground[i] + self._stroke_lengths[:, i, None] * u
            limbs.append(LimbDrawing(ground[i].copy(), moving[i].copy(), force, deflection, spring, ends))
        link = np.vstack([moving, moving[:1]])
        return ArmPicture(tuple(pose), tuple(wrench), tuple(limbs), link)  # type: ignore[arg-type]


@dataclass(frozen=True)
class StiffnessEllipse:
    """The force ellipse {K_tt u : |u| = 1} about `center`, drawn `scale` metres per N/m."""

    center: np.ndarray  # (2,) [m]
    eigenvalues: np.ndarray  # (2,) of sym(K_tt), ascending [N/m]
    axes: np.ndarray  # (2, 2) columns: unit eigenvectors
    semi_axes: np.ndarray  # (2,) drawn semi-axis lengths |λ_i| × scale [m]
    outline: np.ndarray  # (n, 2) closed outline [m]

    @property
    def definite(self) -> bool:
        """True when K_tt is positive definite (an indefinite estimate is drawn with |λ|)."""
        return bool(np.all(self.eigenvalues > 0.0))


def translational_block(stiffness: Sequence[float] | np.ndarray) -> np.ndarray:
    """Symmetric part of K[:2, :2] from 9 row-major values or a 3x3 array [N/m]."""
    k = np.asarray(stiffness, float).reshape(3, 3)[:2, :2]
    return 0.5 * (k + k.T)


def stiffness_ellipse(stiffness: Sequence[float] | np.ndarray, center: Sequence[float], scale: float,
                      points: int = 48) -> StiffnessEllipse:
    """The translational force ellipse of K (see the module docstring); ValueError if K is not finite."""
    block = translational_block(stiffness)
    if not np.all(np.isfinite(block)):
        raise ValueError(f"stiffness must be finite to draw, got K_tt = {block.tolist()}")
    eigenvalues, axes = np.linalg.eigh(block)
    semi = np.abs(eigenvalues) * scale
    t = np.linspace(0.0, 2.0 * math.pi, points + 1)
    circle = np.stack([np.cos(t), np.sin(t)])
    outline = np.asarray(center, float)[:, None] + axes @ (semi[:, None] * circle)
    if not np.all(np.isfinite(outline)):
        raise ValueError(f"stiffness too large to draw at {scale} m per N/m: K_tt = {block.tolist()}")
    return StiffnessEllipse(np.asarray(center, float), eigenvalues, axes, semi, outline.T)


def moment_arc(center: Sequence[float], moment: float, radius: float, radians_per_newton_metre: float,
               points: int = 24) -> np.ndarray:
    """Arc about center, counter-clockwise for a positive moment, angle ∝ |moment| (at most 1.9 π) [m]."""
    sweep = max(-1.9 * math.pi, min(1.9 * math.pi, moment * radians_per_newton_metre))
    t = np.linspace(0.0, sweep, points)
    return np.asarray(center, float) + radius * np.stack([np.cos(t), np.sin(t)], axis=1)


def is_reachable(config: ArmConfig, pose: Sequence[float], max_condition: float = DEFAULT_MAX_CONDITION,
                 fk: ForwardKinematics | None = None) -> bool:
    """The workspace map's rule at one pose: unloaded limbs within the stroke, home branch, cond B bounded."""
    # as compliant_arm_control.design.workspace_map (Sugar & Kumar 2002, eq 6 and eq 16–22), in plain floats
    geometry, limbs = config.geometry, config.limbs
    fk = ForwardKinematics(geometry) if fk is None else fk
    x, y, theta = (float(v) for v in pose)
    lo, hi = limbs.stroke_min, limbs.stroke_max
    for length, free in zip(fk.lengths(x, y, theta), limbs.free_length, strict=True):
        if not lo <= length - free <= hi:
            return False
    if fk.branch((x, y, theta)) != fk.branch(tuple(float(v) for v in geometry.home_pose)):
        return False
    try:
        return condition_number(np.array(fk.transmission_rows(x, y, theta))) <= max_condition
    except ZeroDivisionError:  # a limb of zero length
        return False


def workspace_outline(config: ArmConfig, theta: float | None = None, rays: int = 90, reach: float = 0.5,
                      tolerance: float = 1e-5) -> np.ndarray:
    """Closed outline (rays + 1, 2) [m] of the reachable (x, y) at θ (default: home θ), by bisection on rays from home.

    Each ray walks out in steps of 2 mm to the first unreachable pose, then bisects to `tolerance`.
    """
    home = np.asarray(config.geometry.home_pose, float)
    theta = float(home[2]) if theta is None else float(theta)
    origin = home[:2]

    fk = ForwardKinematics(config.geometry)

    def inside(point: np.ndarray) -> bool:
        return is_reachable(config, (point[0], point[1], theta), fk=fk)

    outline = []
    for angle in np.linspace(0.0, 2.0 * math.pi, rays, endpoint=False):
        direction = np.array([math.cos(angle), math.sin(angle)])
        low, high = 0.0, 0.002
        while high < reach and inside(origin + high * direction):
            low, high = high, high + 0.002
        while high - low > tolerance:
            mid = 0.5 * (low + high)
            low, high = (mid, high) if inside(origin + mid * direction) else (low, mid)
        outline.append(origin + low * direction)
    outline.append(outline[0])
    return np.array(outline)
