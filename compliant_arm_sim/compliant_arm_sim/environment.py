"""What the end effector touches: free space, a clamp, a compliant wall, an operator, a grasped fixture.

Modes (ENVIRONMENT_MODES), switchable at run time; each starts when entered (`enter`), so trajectories
and ramps begin from the pose the end effector has at that moment:
- free: nothing but the external wrench input.
- clamped: the end effector is fixed at a pose (where it is on entry, or clamp.pose) — the set-up of the
  paper's one-limb force-control bandwidth (Sugar & Kumar 2002, sec 4: 24 Hz with the end effector
  fixed). Kinematic: the simulator does not integrate the mechanism, the clamp takes any wrench.
- contact: a flat frictionless wall (a point on it and its normal pointing to the free side, arm_base)
  pushing on contact points of the end effector (end-effector frame) with a unilateral spring-damper
  per point: f = max(0, k pen - c pen') along the normal; never pulls. Passive.
- operator: a person moves the end effector through a stiff spring-damper coupling (or rigidly) along
  sinusoids of distinct frequencies per axis about a centre, or a sequence of triangular ramps along x,
  then y, then theta — the "arm is moved in three directions" identification runs (sec 3.3). The motion
  blends in from the entry pose over fade_in seconds (smoothstep).
- base_error: the end effector holds a fixture fixed in the world (grasped where it is on entry) while
  the mobile base has a pose error that ramps in over ramp_time; seen from arm_base the fixture moves
  by the inverse of that error, and the compliant arm must accommodate it (sec 4). The error can also
  move: a sinusoid per axis (base_error.amplitude, base_error.frequency) about the static error, ramped
  in with it, as a base that drives and sways while the arm holds on.
Wrenches are in arm_base at the reference point, like the external wrench input.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

ENVIRONMENT_MODES = ("free", "clamped", "contact", "operator", "base_error")
OPERATOR_PROFILES = ("sine", "ramps")


class EnvironmentConfigError(ValueError):
    """An environment parameter is unknown, malformed or outside its physical range."""


def _vector(value: Any, length: int | None, name: str, *, min_value: float | None = None,
            positive: bool = False) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise EnvironmentConfigError(f"{name} must be a list of numbers, got {value!r}") from None
    if length is not None and len(values) != length:
        raise EnvironmentConfigError(f"{name} needs exactly {length} values, got {len(values)}: {list(values)}")
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise EnvironmentConfigError(f"{name}[{i}] = {v} is not finite")
        if positive and v <= 0.0:
            raise EnvironmentConfigError(f"{name}[{i}] = {v} must be > 0")
        if min_value is not None and v < min_value:
            raise EnvironmentConfigError(f"{name}[{i}] = {v} must be >= {min_value}")
    return values


def _number(value: Any, name: str, *, positive: bool = False, non_negative: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise EnvironmentConfigError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise EnvironmentConfigError(f"{name} must be finite, got {number}")
    if positive and number <= 0.0:
        raise EnvironmentConfigError(f"{name} must be > 0, got {number}")
    if non_negative and number < 0.0:
        raise EnvironmentConfigError(f"{name} must be >= 0, got {number}")
    return number


# Parameter name (as the node declares it) -> field of EnvironmentSettings.
PARAMETER_FIELDS = {
    "environment.mode": "mode",
    "clamp.use_current_pose": "clamp_use_current_pose",
    "clamp.pose": "clamp_pose",
    "contact.wall_point": "contact_wall_point",
    "contact.wall_normal": "contact_wall_normal",
    "contact.points": "contact_points",
    "contact.stiffness": "contact_stiffness",
    "contact.damping": "contact_damping",
    "operator.center": "operator_center",
    "operator.amplitude": "operator_amplitude",
    "operator.frequency": "operator_frequency",
    "operator.profile": "operator_profile",
    "operator.coupling_stiffness": "operator_coupling_stiffness",
    "operator.coupling_damping": "operator_coupling_damping",
    "operator.fade_in": "operator_fade_in",
    "operator.rigid": "operator_rigid",
    "base_error.pose": "base_error_pose",
    "base_error.ramp_time": "base_error_ramp_time",
    "base_error.coupling_stiffness": "base_error_coupling_stiffness",
    "base_error.coupling_damping": "base_error_coupling_damping",
    "base_error.amplitude": "base_error_amplitude",
    "base_error.frequency": "base_error_frequency",
}


@dataclass(frozen=True)
class EnvironmentSettings:
    """Every environment parameter (SI); defaults are limb_driver's. Validated on construction."""

    mode: str = "free"
    clamp_use_current_pose: bool = True  # clamp where the end effector is when the mode is entered
    clamp_pose: tuple[float, ...] = (0.254, 0.508, 0.0)  # used when clamp_use_current_pose is false [m, m, rad]
    contact_wall_point: tuple[float, ...] = (0.254, 0.518)  # a point of the wall in arm_base [m]
    contact_wall_normal: tuple[float, ...] = (0.0, -1.0)  # wall normal towards the free side (normalised)
    contact_points: tuple[float, ...] = (0.254, 0.0, -0.254, 0.0)  # (x, y) pairs, end-effector frame [m]
    contact_stiffness: float = 20000.0  # per contact point [N/m]
    contact_damping: float = 20.0  # per contact point [N s/m]
    operator_center: tuple[float, ...] = (0.254, 0.508, 0.0)  # centre of the motion [m, m, rad]
    operator_amplitude: tuple[float, ...] = (0.005, 0.005, 0.02)  # [m, m, rad]
    operator_frequency: tuple[float, ...] = (0.3, 0.5, 0.7)  # per axis [Hz]
    operator_profile: str = "sine"
    operator_coupling_stiffness: tuple[float, ...] = (1.0e5, 1.0e5, 5.0e3)  # [N/m, N/m, N m/rad]
    operator_coupling_damping: tuple[float, ...] = (600.0, 600.0, 30.0)  # [N s/m, N s/m, N m s/rad]
    operator_fade_in: float = 0.5  # [s]
    operator_rigid: bool = False  # true: the pose follows the trajectory exactly (infinitely stiff hand)
    base_error_pose: tuple[float, ...] = (0.01, -0.005, 0.02)  # pose of the base w.r.t. nominal [m, m, rad]
    base_error_ramp_time: float = 1.0  # [s]
    base_error_coupling_stiffness: tuple[float, ...] = (1.0e5, 1.0e5, 5.0e3)  # grasp [N/m, N/m, N m/rad]
    base_error_coupling_damping: tuple[float, ...] = (600.0, 600.0, 30.0)  # [N s/m, N s/m, N m s/rad]
    base_error_amplitude: tuple[float, ...] = (0.0, 0.0, 0.0)  # moving error about base_error.pose [m, m, rad]
    base_error_frequency: tuple[float, ...] = (0.2, 0.3, 0.25)  # of that motion per axis [Hz]

    def __post_init__(self) -> None:
        if self.mode not in ENVIRONMENT_MODES:
            raise EnvironmentConfigError(
                f"environment.mode {self.mode!r} is unknown; choose one of {', '.join(ENVIRONMENT_MODES)}")
        if self.operator_profile not in OPERATOR_PROFILES:
            raise EnvironmentConfigError(
                f"operator.profile {self.operator_profile!r} is unknown; choose one of {', '.join(OPERATOR_PROFILES)}")
        for name in ("clamp_use_current_pose", "operator_rigid"):
            if not isinstance(getattr(self, name), bool):
                raise EnvironmentConfigError(f"{_param(name)} must be true or false, got {getattr(self, name)!r}")
        set_ = object.__setattr__
        set_(self, "clamp_pose", _vector(self.clamp_pose, 3, "clamp.pose"))
        set_(self, "contact_wall_point", _vector(self.contact_wall_point, 2, "contact.wall_point"))
        normal = _vector(self.contact_wall_normal, 2, "contact.wall_normal")
        norm = math.hypot(*normal)
        if norm < 1e-9:
            raise EnvironmentConfigError(f"contact.wall_normal must be a non-zero direction, got {list(normal)}")
        set_(self, "contact_wall_normal", (normal[0] / norm, normal[1] / norm))
        points = _vector(self.contact_points, None, "contact.points")
        if len(points) < 2 or len(points) % 2:
            raise EnvironmentConfigError(
                f"contact.points must be (x, y) pairs in the end-effector frame, got {len(points)} values")
        set_(self, "contact_points", points)
        set_(self, "contact_stiffness", _number(self.contact_stiffness, "contact.stiffness", positive=True))
        set_(self, "contact_damping", _number(self.contact_damping, "contact.damping", non_negative=True))
        set_(self, "operator_center", _vector(self.operator_center, 3, "operator.center"))
        set_(self, "operator_amplitude", _vector(self.operator_amplitude, 3, "operator.amplitude"))
        frequency = _vector(self.operator_frequency, 3, "operator.frequency", min_value=0.0)
        if self.operator_profile == "ramps" and any(f <= 0.0 for f in frequency):
            raise EnvironmentConfigError(
                f"operator.frequency must be > 0 on every axis for the ramps profile, got {list(frequency)}")
        set_(self, "operator_frequency", frequency)
        for prefix in ("operator", "base_error"):
            set_(self, f"{prefix}_coupling_stiffness", _vector(
                getattr(self, f"{prefix}_coupling_stiffness"), 3, f"{prefix}.coupling_stiffness", positive=True))
            set_(self, f"{prefix}_coupling_damping", _vector(
                getattr(self, f"{prefix}_coupling_damping"), 3, f"{prefix}.coupling_damping", min_value=0.0))
        set_(self, "operator_fade_in", _number(self.operator_fade_in, "operator.fade_in", non_negative=True))
        set_(self, "base_error_pose", _vector(self.base_error_pose, 3, "base_error.pose"))
        set_(self, "base_error_amplitude", _vector(self.base_error_amplitude, 3, "base_error.amplitude"))
        set_(self, "base_error_frequency", _vector(self.base_error_frequency, 3, "base_error.frequency",
                                                   min_value=0.0))
        set_(self, "base_error_ramp_time", _number(self.base_error_ramp_time, "base_error.ramp_time",
                                                   non_negative=True))

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any], base: EnvironmentSettings | None = None
                        ) -> EnvironmentSettings:
        """Settings from node parameter names ('environment.mode', 'contact.stiffness', ...) over `base`."""
        changes = {}
        for name, value in params.items():
            if name not in PARAMETER_FIELDS:
                raise EnvironmentConfigError(
                    f"unknown environment parameter {name!r}; known: {', '.join(PARAMETER_FIELDS)}")
            changes[PARAMETER_FIELDS[name]] = value
        return replace(base or cls(), **changes)

    def to_parameters(self) -> dict[str, Any]:
        """Node parameter names -> plain values (lists for vectors)."""
        out = {}
        for name, attr in PARAMETER_FIELDS.items():
            value = getattr(self, attr)
            out[name] = list(value) if isinstance(value, tuple) else value
        return out


def _param(attr: str) -> str:
    return next(name for name, a in PARAMETER_FIELDS.items() if a == attr)


def smoothstep(tau: float, duration: float) -> tuple[float, float, float]:
    """s, s', s'' of 3u^2 - 2u^3 with u = tau/duration clipped to [0, 1] (1 at once if duration is 0)."""
    if duration <= 0.0 or tau >= duration:
        return 1.0, 0.0, 0.0
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    u = tau / duration
    return 3.0 * u * u - 2.0 * u * u * u, 6.0 * u * (1.0 - u) / duration, (6.0 - 12.0 * u) / (duration * duration)


class Environment:
    """Base: no wrench. Force modes implement `wrench`, kinematic ones `motion` (then kinematic = True)."""

    mode = "free"
    kinematic = False

    def __init__(self) -> None:
        self.t_start = 0.0

    def enter(self, t: float, pose: Sequence[float]) -> None:
        """The mode starts at time t with the end effector at pose."""
        self.t_start = t

    def wrench(self, t: float, x: float, y: float, th: float, vx: float, vy: float, w: float
               ) -> tuple[float, float, float]:
        """Wrench on the end effector (fx, fy, mz) at the reference point, arm_base."""
        return 0.0, 0.0, 0.0

    def motion(self, t: float) -> tuple[tuple[float, float, float], tuple[float, float, float],
                                        tuple[float, float, float]]:
        """Prescribed pose, velocity and acceleration (kinematic modes only)."""
        raise NotImplementedError(f"environment mode {self.mode!r} does not prescribe the motion")

    def potential_energy(self, t: float, x: float, y: float, th: float) -> float:
        """Energy stored in the environment's springs [J]."""
        return 0.0


class FreeSpace(Environment):
    """Nothing touches the end effector; only the external wrench input acts."""

    mode = "free"


class Clamp(Environment):
    """End effector fixed at a pose; the clamp absorbs every wrench."""

    mode = "clamped"
    kinematic = True

    def __init__(self, pose: Sequence[float] | None = None):
        super().__init__()
        self._configured = None if pose is None else tuple(float(v) for v in pose)
        self.pose = self._configured or (0.0, 0.0, 0.0)

    def enter(self, t: float, pose: Sequence[float]) -> None:
        super().enter(t, pose)
        self.pose = self._configured or (float(pose[0]), float(pose[1]), float(pose[2]))

    def motion(self, t):
        return self.pose, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


class WallContact(Environment):
    """Unilateral compliant wall: spring-damper per contact point along the wall normal, never pulling."""

    mode = "contact"

    def __init__(self, wall_point: Sequence[float], wall_normal: Sequence[float],
                 points: Sequence[float], stiffness: float, damping: float):
        super().__init__()
        self.wall_point = (float(wall_point[0]), float(wall_point[1]))
        nx, ny = float(wall_normal[0]), float(wall_normal[1])
        norm = math.hypot(nx, ny)
        self.normal = (nx / norm, ny / norm)
        self.points = [(float(points[i]), float(points[i + 1])) for i in range(0, len(points), 2)]
        self.stiffness = float(stiffness)
        self.damping = float(damping)

    def _penetrations(self, x, y, th, vx=0.0, vy=0.0, w=0.0):
        c, s = math.cos(th), math.sin(th)
        nx, ny = self.normal
        wx, wy = self.wall_point
        for px, py in self.points:
            rx = c * px - s * py
            ry = s * px + c * py
            # penetration depth: how far the point is behind the wall along -n
            pen = (wx - x - rx) * nx + (wy - y - ry) * ny
            rate = -((vx - w * ry) * nx + (vy + w * rx) * ny)
            yield rx, ry, pen, rate

    def wrench(self, t, x, y, th, vx, vy, w):
        fx = fy = mz = 0.0
        k, cd = self.stiffness, self.damping
        nx, ny = self.normal
        wx, wy = self.wall_point
        c, s = math.cos(th), math.sin(th)
        for px, py in self.points:
            rx = c * px - s * py
            ry = s * px + c * py
            pen = (wx - x - rx) * nx + (wy - y - ry) * ny
            if pen > 0.0:
                f = k * pen - cd * ((vx - w * ry) * nx + (vy + w * rx) * ny)
                if f > 0.0:
                    fx += f * nx
                    fy += f * ny
                    mz += f * (rx * ny - ry * nx)
        return fx, fy, mz

    def potential_energy(self, t, x, y, th):
        return sum(0.5 * self.stiffness * pen * pen for _, _, pen, _ in self._penetrations(x, y, th) if pen > 0.0)

    def penetration(self, pose: Sequence[float]) -> list[float]:
        """Penetration depth of each contact point at pose [m] (negative: clear of the wall)."""
        return [pen for _, _, pen, _ in self._penetrations(float(pose[0]), float(pose[1]), float(pose[2]))]


class _Coupling(Environment):
    """Spring-damper per axis between the end effector and a moving target pose (or rigid: pose = target)."""

    def __init__(self, stiffness: Sequence[float], damping: Sequence[float], rigid: bool = False):
        super().__init__()
        self.stiffness = tuple(float(v) for v in stiffness)
        self.damping = tuple(float(v) for v in damping)
        self.kinematic = bool(rigid)
        self._cache_time = math.nan
        self._cache = None

    def target(self, tau: float):
        """Target pose, velocity, acceleration at tau seconds after entry."""
        raise NotImplementedError

    def motion(self, t):
        return self.target(t - self.t_start)

    def _cached_target(self, t):
        # Runge-Kutta asks twice for the mid-step time; the target depends on time only
        if t != self._cache_time:
            self._cache_time = t
            self._cache = self.target(t - self.t_start)
        return self._cache

    def enter(self, t, pose):
        super().enter(t, pose)
        self._cache_time = math.nan

    def wrench(self, t, x, y, th, vx, vy, w):
        (tx, ty, tt), (tvx, tvy, tw), _ = self._cached_target(t)
        kx, ky, kt = self.stiffness
        cx, cy, ct = self.damping
        return (kx * (tx - x) + cx * (tvx - vx), ky * (ty - y) + cy * (tvy - vy), kt * (tt - th) + ct * (tw - w))

    def potential_energy(self, t, x, y, th):
        (tx, ty, tt), _, _ = self.target(t - self.t_start)
        kx, ky, kt = self.stiffness
        return 0.5 * (kx * (tx - x) ** 2 + ky * (ty - y) ** 2 + kt * (tt - th) ** 2)


def _triangle(phase: float) -> tuple[float, float]:
    """Unit triangle wave 0 -> 1 -> -1 -> 0 over one period and its slope per period."""
    if phase < 0.25:
        return 4.0 * phase, 4.0
    if phase < 0.75:
        return 2.0 - 4.0 * phase, -4.0
    return 4.0 * phase - 4.0, 4.0


class Operator(_Coupling):
    """A hand moving the end effector about a centre: per-axis sinusoids, or ramps along x, y, theta in turn."""

    mode = "operator"

    def __init__(self, center, amplitude, frequency, profile, stiffness, damping, fade_in, rigid=False):
        super().__init__(stiffness, damping, rigid)
        self.center = tuple(float(v) for v in center)
        self.amplitude = tuple(float(v) for v in amplitude)
        self.frequency = tuple(float(v) for v in frequency)
        self.profile = profile
        self.fade_in = float(fade_in)
        self.entry = self.center
        self._sines = [(a, 2.0 * math.pi * f) for a, f in zip(self.amplitude, self.frequency, strict=True)]

    def enter(self, t, pose):
        super().enter(t, pose)
        self.entry = (float(pose[0]), float(pose[1]), float(pose[2]))

    def trajectory(self, tau: float):
        """Offset from the centre: position, velocity, acceleration per axis."""
        if self.profile == "sine":
            p, v, a = [], [], []
            for amplitude, omega in self._sines:
                sn, cs = math.sin(omega * tau), math.cos(omega * tau)
                p.append(amplitude * sn)
                v.append(amplitude * omega * cs)
                a.append(-amplitude * omega * omega * sn)
            return p, v, a
        # ramps: one triangle period per axis, x then y then theta, repeated
        p, v, a = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        periods = [1.0 / f for f in self.frequency]
        local = math.fmod(tau, sum(periods))
        for i in range(3):
            if local < periods[i] or i == 2:
                value, slope = _triangle(min(local / periods[i], 1.0 - 1e-12))
                p[i] = self.amplitude[i] * value
                v[i] = self.amplitude[i] * slope * self.frequency[i]
                break
            local -= periods[i]
        return p, v, a

    def target(self, tau):
        p, v, a = self.trajectory(tau)
        cx, cy, ct = self.center
        if tau >= self.fade_in:
            return (cx + p[0], cy + p[1], ct + p[2]), (v[0], v[1], v[2]), (a[0], a[1], a[2])
        s, sd, sdd = smoothstep(tau, self.fade_in)
        pose, vel, acc = [0.0] * 3, [0.0] * 3, [0.0] * 3
        for i in range(3):
            span = self.center[i] - self.entry[i] + p[i]
            pose[i] = self.entry[i] + s * span
            vel[i] = sd * span + s * v[i]
            acc[i] = sdd * span + 2.0 * sd * v[i] + s * a[i]
        return tuple(pose), tuple(vel), tuple(acc)


class BaseError(_Coupling):
    """Grasped world-fixed fixture seen from a base whose pose error e ramps in: target = e^-1 * fixture.

    e(tau) = s(tau) (E + A sin(2 pi f tau)) per axis, s the smoothstep over ramp_time: a static error E
    and a moving one of amplitude A and frequency f (zero A: the static error alone).
    """

    mode = "base_error"

    def __init__(self, error_pose, ramp_time, stiffness, damping, amplitude=(0.0, 0.0, 0.0),
                 frequency=(0.0, 0.0, 0.0)):
        super().__init__(stiffness, damping, rigid=False)
        self.error = tuple(float(v) for v in error_pose)
        self.ramp_time = float(ramp_time)
        self.amplitude = tuple(float(v) for v in amplitude)
        self.omega = tuple(2.0 * math.pi * float(f) for f in frequency)
        self.fixture = (0.0, 0.0, 0.0)

    def enter(self, t, pose):
        super().enter(t, pose)
        self.fixture = (float(pose[0]), float(pose[1]), float(pose[2]))

    def error_and_rate(self, tau: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """e(tau) and de/dtau."""
        s, sd, _ = smoothstep(tau, self.ramp_time)
        e, de = [], []
        for static, amplitude, omega in zip(self.error, self.amplitude, self.omega, strict=True):
            raw = static + amplitude * math.sin(omega * tau)
            e.append(s * raw)
            de.append(sd * raw + s * amplitude * omega * math.cos(omega * tau))
        return (e[0], e[1], e[2]), (de[0], de[1], de[2])

    def base_pose_error(self, tau: float) -> tuple[float, float, float]:
        """Pose of arm_base relative to its nominal place in the world at tau after entry."""
        return self.error_and_rate(tau)[0]

    def target(self, tau):
        (ex, ey, phi), (dex, dey, dphi) = self.error_and_rate(tau)
        c, sn = math.cos(phi), math.sin(phi)
        qx, qy = self.fixture[0] - ex, self.fixture[1] - ey
        tx = c * qx + sn * qy
        ty = -sn * qx + c * qy
        vx = dphi * ty - c * dex - sn * dey
        vy = -dphi * tx + sn * dex - c * dey
        # the acceleration is only used by rigid couplings, which this is not
        return (tx, ty, self.fixture[2] - phi), (vx, vy, -dphi), (0.0, 0.0, 0.0)


def build_environment(settings: EnvironmentSettings) -> Environment:
    """The Environment object of settings.mode, configured from settings."""
    mode = settings.mode
    if mode == "free":
        return FreeSpace()
    if mode == "clamped":
        return Clamp(None if settings.clamp_use_current_pose else settings.clamp_pose)
    if mode == "contact":
        return WallContact(settings.contact_wall_point, settings.contact_wall_normal, settings.contact_points,
                           settings.contact_stiffness, settings.contact_damping)
    if mode == "operator":
        return Operator(settings.operator_center, settings.operator_amplitude, settings.operator_frequency,
                        settings.operator_profile, settings.operator_coupling_stiffness,
                        settings.operator_coupling_damping, settings.operator_fade_in, settings.operator_rigid)
    if mode == "base_error":
        return BaseError(settings.base_error_pose, settings.base_error_ramp_time,
                         settings.base_error_coupling_stiffness, settings.base_error_coupling_damping,
                         settings.base_error_amplitude, settings.base_error_frequency)
    raise EnvironmentConfigError(f"environment.mode {mode!r} is unknown; choose one of {', '.join(ENVIRONMENT_MODES)}")


__all__ = [
    "ENVIRONMENT_MODES", "OPERATOR_PROFILES", "PARAMETER_FIELDS", "BaseError", "Clamp", "Environment",
    "EnvironmentConfigError", "EnvironmentSettings", "FreeSpace", "Operator", "WallContact",
    "build_environment", "smoothstep",
]
