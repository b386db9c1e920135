"""The simulated arm: three servo + spring + end-mass limbs, the mechanism, its environment and sensors.

State: end-effector pose X and twist X' (arm_base), and per limb the servo position r = q - d and
velocity (eq 26–27). One `step()` advances `step` seconds (the sample and control period, 1 ms by
default) with the actuator setpoints held (zero-order hold, as the embedded motor controllers get them)
and returns the sensor sample at the new time.

Integration, per substep h = step / substeps:
- servos: exact discretisation of the linear loop (matrix exponential, ZOH of the rate-limited
  reference), evaluated at h/2 and h — no step-size limit from the stiff 24 Hz servo (servo.py);
- mechanism: classical 4th-order Runge-Kutta on (X, X') with the servo positions and velocities at the
  stage times taken from that exact solution. The fastest mechanism modes are the limbs (8.4 Hz), the
  default operator/grasp couplings (about 30 Hz) and the default wall (about 20 Hz); with h = 1 ms,
  omega h <= 0.3, where RK4's per-step amplitude error is ~(omega h)^6/144 and it is dissipative
  (energy never grows by integration). Stiffer environments want more substeps (rule of thumb:
  omega_max h < 0.5);
- kinematic environments (clamped, rigid operator) prescribe X, X' exactly and skip the RK4.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from compliant_arm_control.arm_config import ArmConfig

from .environment import Environment, EnvironmentSettings, FreeSpace, build_environment
from .mechanism import Mechanism
from .sensors import LimbSensors, SensorReading, SensorSettings
from .servo import ServoBank

_NONE_CLAMPED = (False, False, False)


class SimulationError(RuntimeError):
    """The simulated state became invalid (non-finite, or a limb of zero length)."""


class Energy(NamedTuple):
    """Mechanical energy [J]: kinetic (end effector + end masses), limb springs, environment springs."""

    kinetic: float
    springs: float
    environment: float

    @property
    def total(self) -> float:
        return self.kinetic + self.springs + self.environment


def _triple(values: Sequence[float], name: str) -> tuple[float, float, float]:
    try:  # the 1 kHz setpoints: three finite numbers, checked without building a generator
        a, b, c = values
        out = (float(a), float(b), float(c))
        if -math.inf < out[0] < math.inf and -math.inf < out[1] < math.inf and -math.inf < out[2] < math.inf:
            return out
    except (TypeError, ValueError):
        pass
    return _checked_triple(values, name)


def _checked_triple(values: Sequence[float], name: str) -> tuple[float, float, float]:
    """_triple's error path: say what is wrong with `values`."""
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers, got {values!r}") from None
    if len(out) != 3:
        raise ValueError(f"{name} must be 3 numbers, got {len(out)}: {list(out)}")
    for i, v in enumerate(out):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{i}] = {v} is not finite")
    return out  # type: ignore[return-value]


class Simulator:
    """Arm + environment + sensors, advanced in fixed steps; pure Python/numpy, no ROS."""

    def __init__(self, config: ArmConfig | None = None, *, step: float = 1e-3, substeps: int = 1,
                 sensors: SensorSettings | None = None,
                 environment: Environment | EnvironmentSettings | None = None,
                 pose: Sequence[float] | None = None,
                 actuator_positions: Sequence[float] = (0.0, 0.0, 0.0)):
        self.config = config or ArmConfig.default()
        if not (math.isfinite(step) and step > 0.0):
            raise ValueError(f"step must be a positive number of seconds, got {step}")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
        self.step_size = float(step)
        self.substeps = int(substeps)
        lp = self.config.limbs
        self.mechanism = Mechanism(self.config)
        self.servos = ServoBank(lp.servo_mass, lp.servo_damping, lp.servo_stiffness, lp.stroke_min,
                                lp.stroke_max, lp.max_speed, self.step_size / self.substeps,
                                _triple(actuator_positions, "actuator_positions"))
        self.sensors = LimbSensors(lp.spring_stiffness, lp.free_length, lp.encoder_resolution, self.step_size,
                                   sensors)
        self.t = 0.0
        self.steps = 0
        start = self.config.geometry.home_pose if pose is None else pose
        self._state = [*_triple(start, "pose"), 0.0, 0.0, 0.0]
        self.external_wrench = (0.0, 0.0, 0.0)
        self.environment: Environment = FreeSpace()
        self._env_wrench: tuple[float, float, float] | None = None
        self._motion_acc = (0.0, 0.0, 0.0)
        self.set_environment(environment if environment is not None else FreeSpace())
        self._reading = self.sensors.measure(self.t, self.limb_lengths, self.servos.positions)

    # --- inputs -------------------------------------------------------------------------------------
    def set_actuator_setpoints(self, setpoints: Sequence[float]) -> tuple[bool, bool, bool]:
        """Hold r_des [m] from now on (clamped to the stroke); returns which limbs were clamped."""
        return self.servos.set_setpoints(_triple(setpoints, "actuator setpoints"))

    def set_checked_setpoints(self, setpoints: tuple[float, float, float]) -> tuple[bool, bool, bool]:
        """set_actuator_setpoints for three finite floats, checked by the caller (the driver's 1 kHz path)."""
        servos = self.servos
        r1, r2, r3 = setpoints
        lo, hi = servos.stroke_min, servos.stroke_max
        if lo <= r1 <= hi and lo <= r2 <= hi and lo <= r3 <= hi:  # the servos' stroke: nothing to clamp
            servos.set_in_stroke(r1, r2, r3)
            return _NONE_CLAMPED
        return servos.set_setpoints(setpoints)

    def set_external_wrench(self, wrench: Sequence[float]) -> None:
        """Wrench (fx, fy, mz) [N, N, N m] on the end effector at the reference point, arm_base, held."""
        self.external_wrench = _triple(wrench, "external wrench")

    def set_environment(self, environment: Environment | EnvironmentSettings) -> None:
        """Switch the environment now; it starts (trajectories, ramps, clamp pose) from the current state."""
        if isinstance(environment, EnvironmentSettings):
            environment = build_environment(environment)
        if not isinstance(environment, Environment):
            raise TypeError(f"environment must be an Environment or EnvironmentSettings, got {environment!r}")
        environment.enter(self.t, self.pose)
        self.environment = environment
        self._env_wrench = None
        if environment.kinematic:
            self._apply_motion(self.t)

    # --- state --------------------------------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        """End-effector pose X = (x, y, theta) [m, m, rad] in arm_base (ground truth)."""
        s = self._state
        return s[0], s[1], s[2]

    @property
    def twist(self) -> tuple[float, float, float]:
        """X' = (vx, vy, omega) [m/s, m/s, rad/s] (ground truth)."""
        s = self._state
        return s[3], s[4], s[5]

    @property
    def actuator_positions(self) -> tuple[float, float, float]:
        """Servo positions r_i [m] (ground truth)."""
        r = self.servos.positions
        return r[0], r[1], r[2]

    @property
    def actuator_velocities(self) -> tuple[float, float, float]:
        r = self.servos.velocities
        return r[0], r[1], r[2]

    @property
    def actuator_setpoints(self) -> tuple[float, float, float]:
        """r_des being tracked, after stroke clamping [m]."""
        r = self.servos.setpoints
        return r[0], r[1], r[2]

    @property
    def limb_lengths(self) -> tuple[float, float, float]:
        """True l_i [m]."""
        return self.mechanism.limb_lengths(*self.pose)

    @property
    def spring_forces(self) -> tuple[float, float, float]:
        """True spring forces F_i = -K_act (l - r - d) [N] (eq 23)."""
        lengths = self.limb_lengths
        r = self.servos.positions
        return tuple(-k * (lengths[i] - r[i] - d) for i, (_, _, _, _, k, d) in enumerate(self.mechanism.limbs))

    @property
    def environment_wrench(self) -> tuple[float, float, float]:
        """Wrench the environment (clamp, wall, hand, fixture) applies to the end effector now."""
        if self._env_wrench is None:
            if self.environment.kinematic:
                self._env_wrench = self._reaction()
            else:
                self._env_wrench = self.environment.wrench(self.t, *self._state)
        return self._env_wrench

    @property
    def reading(self) -> SensorReading:
        """The latest sensor sample (at time t)."""
        return self._reading

    def energy(self) -> Energy:
        """Kinetic + limb spring + environment spring energy [J] (servo energy excluded: it is a source)."""
        x, y, th, vx, vy, w = self._state
        return Energy(self.mechanism.kinetic_energy(th, vx, vy, w),
                      self.mechanism.spring_energy(x, y, th, self.servos.positions),
                      self.environment.potential_energy(self.t, x, y, th))

    # --- integration --------------------------------------------------------------------------------
    def _apply_motion(self, t: float) -> None:
        pose, vel, acc = self.environment.motion(t)
        self._state = [pose[0], pose[1], pose[2], vel[0], vel[1], vel[2]]
        self._motion_acc = acc

    def _reaction(self) -> tuple[float, float, float]:
        """Wrench a kinematic environment applies: M X'' - centripetal - B f - W_ext."""
        x, y, th, vx, vy, w = self._state
        r, rd = self.servos.positions, self.servos.velocities
        _, (fx, fy, mz) = self.mechanism.limb_forces(x, y, th, vx, vy, w, r, rd)
        m = self.mechanism
        # accelerations the limbs and external wrench alone would give, then M times the difference
        free = m.accelerations(x, y, th, vx, vy, w, r, rd, *self.external_wrench)
        acc = self._motion_acc
        delta = np.array([acc[0] - free[0], acc[1] - free[1], acc[2] - free[2]])
        return tuple(float(v) for v in m.mass_matrix(th) @ delta)

    def step(self) -> SensorReading:
        """Advance one step with the setpoints held; return the sensor sample at the new time."""
        n = self.substeps
        h = self.step_size / n
        env = self.environment
        servos = self.servos
        rk4 = self._rk4_free if type(env) is FreeSpace else self._rk4_environment
        for k in range(n):
            t0 = self.t + k * h
            r0 = servos.positions
            v0 = servos.velocities
            r_mid, v_mid, r_end, v_end = servos.advance()
            if env.kinematic:
                self._apply_motion(t0 + h)
            else:
                self._state = rk4(h, t0, r0, v0, r_mid, v_mid, r_end, v_end)
        self.steps += 1
        self.t = self.steps * self.step_size
        return self._sample()

    def _rk4_free(self, h, _t0, r0, v0, r_mid, v_mid, r_end, v_end) -> list[float]:
        """One classical RK4 step of (X, X') with the external wrench alone (free space)."""
        accel = self.mechanism.fast_accelerations
        ex, ey, em = self.external_wrench
        x, y, th, vx, vy, w = self._state
        hh = 0.5 * h
        a1 = accel(x, y, th, vx, vy, w, r0, v0, ex, ey, em)
        x2, y2, t2 = x + hh * vx, y + hh * vy, th + hh * w
        vx2, vy2, w2 = vx + hh * a1[0], vy + hh * a1[1], w + hh * a1[2]
        a2 = accel(x2, y2, t2, vx2, vy2, w2, r_mid, v_mid, ex, ey, em)
        x3, y3, t3 = x + hh * vx2, y + hh * vy2, th + hh * w2
        vx3, vy3, w3 = vx + hh * a2[0], vy + hh * a2[1], w + hh * a2[2]
        a3 = accel(x3, y3, t3, vx3, vy3, w3, r_mid, v_mid, ex, ey, em)
        x4, y4, t4 = x + h * vx3, y + h * vy3, th + h * w3
        vx4, vy4, w4 = vx + h * a3[0], vy + h * a3[1], w + h * a3[2]
        a4 = accel(x4, y4, t4, vx4, vy4, w4, r_end, v_end, ex, ey, em)
        h6 = h / 6.0
        return [x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4), y + h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4),
                th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4), vx + h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
                vy + h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]), w + h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])]

    def _rk4_environment(self, h, t0, r0, v0, r_mid, v_mid, r_end, v_end) -> list[float]:
        """One classical RK4 step of (X, X') with the environment's wrench evaluated at every stage."""
        accel = self.mechanism.fast_accelerations
        wr = self.environment.wrench
        ex, ey, em = self.external_wrench
        x, y, th, vx, vy, w = self._state
        hh = 0.5 * h
        e1 = wr(t0, x, y, th, vx, vy, w)
        a1 = accel(x, y, th, vx, vy, w, r0, v0, ex + e1[0], ey + e1[1], em + e1[2])
        x2, y2, t2 = x + hh * vx, y + hh * vy, th + hh * w
        vx2, vy2, w2 = vx + hh * a1[0], vy + hh * a1[1], w + hh * a1[2]
        e2 = wr(t0 + hh, x2, y2, t2, vx2, vy2, w2)
        a2 = accel(x2, y2, t2, vx2, vy2, w2, r_mid, v_mid, ex + e2[0], ey + e2[1], em + e2[2])
        x3, y3, t3 = x + hh * vx2, y + hh * vy2, th + hh * w2
        vx3, vy3, w3 = vx + hh * a2[0], vy + hh * a2[1], w + hh * a2[2]
        e3 = wr(t0 + hh, x3, y3, t3, vx3, vy3, w3)
        a3 = accel(x3, y3, t3, vx3, vy3, w3, r_mid, v_mid, ex + e3[0], ey + e3[1], em + e3[2])
        x4, y4, t4 = x + h * vx3, y + h * vy3, th + h * w3
        vx4, vy4, w4 = vx + h * a3[0], vy + h * a3[1], w + h * a3[2]
        e4 = wr(t0 + h, x4, y4, t4, vx4, vy4, w4)
        a4 = accel(x4, y4, t4, vx4, vy4, w4, r_end, v_end, ex + e4[0], ey + e4[1], em + e4[2])
        h6 = h / 6.0
        return [x + h6 * (vx + 2.0 * vx2 + 2.0 * vx3 + vx4), y + h6 * (vy + 2.0 * vy2 + 2.0 * vy3 + vy4),
                th + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4), vx + h6 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0]),
                vy + h6 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1]), w + h6 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])]

    def _sample(self) -> SensorReading:
        """Check the new state and sample the sensors at it."""
        state = self._state
        if not math.isfinite(state[0] + state[1] + state[2] + state[3] + state[4] + state[5]):
            raise SimulationError(f"simulated state became non-finite at t = {self.t:.6f} s: {state}")
        try:
            lengths = self.mechanism.fast_limb_lengths(state[0], state[1], state[2])
        except (ValueError, OverflowError) as exc:
            raise SimulationError(f"limb lengths undefined at t = {self.t:.6f} s: {exc}") from exc
        self._env_wrench = None  # computed when asked for
        self._reading = self.sensors.measure(self.t, lengths, self.servos.positions)
        return self._reading
