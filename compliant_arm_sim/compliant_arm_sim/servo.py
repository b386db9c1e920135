"""Ball-screw servo of one limb: the paper's closed-loop second-order system, discretised exactly.

q/q_des = K2 / (m2 s^2 + b2 s + K2) with q = r + d (Sugar & Kumar 2002, eq 26–27 and the servo
transfer function after eq 29). The servo is unloaded by the spring, as in the paper's derivation of eq 30:
the embedded position loop is stiff enough that the spring force does not disturb it.

Because d is constant the same equation holds for the actuator position r, which is what is stored.
Limits, applied in this order every step:
- the setpoint r_des is clamped to the stroke [r_min, r_max];
- the reference the loop tracks moves towards r_des at most max_speed (the trajectory generator of an
  embedded motor controller), so large steps become ramps;
- the servo velocity is saturated at max_speed (motor voltage limit) and r is held inside the stroke
  (end stops).
Between steps the reference is held (zero-order hold), and the linear loop is advanced with its exact
discretisation x(t+h) = Phi(h) (x(t) - x_eq) + x_eq, so the 24 Hz loop is exact at any step size.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm


def servo_transfer_function(frequency_hz: float | np.ndarray, servo_mass: float, servo_damping: float,
                            servo_stiffness: float) -> complex | np.ndarray:
    """q(s)/q_des(s) = K2 / (m2 s^2 + b2 s + K2) at s = j 2 pi f."""
    # Sugar & Kumar 2002, servo transfer function (sec 3.1.1, after eq 29)
    s = 2j * np.pi * np.asarray(frequency_hz, dtype=float)
    return servo_stiffness / (servo_mass * s**2 + servo_damping * s + servo_stiffness)


def servo_natural_frequency_hz(servo_mass: float, servo_stiffness: float) -> float:
    """sqrt(K2/m2) / 2 pi: the paper's servo bandwidth (24 Hz), where the phase of q/q_des is -90 deg."""
    # Sugar & Kumar 2002, sec 3.1.1: "the bandwidth of the servo system is 24 Hz"
    return math.sqrt(servo_stiffness / servo_mass) / (2.0 * math.pi)


def transition_matrix(servo_mass: float, servo_damping: float, servo_stiffness: float,
                      step: float) -> tuple[float, float, float, float]:
    """Phi(h) = expm(A h) of m2 r'' + b2 r' + K2 (r - r_ref) = 0, as (phi11, phi12, phi21, phi22)."""
    # Sugar & Kumar 2002, servo transfer function, state space [r - r_ref, r']
    a = np.array([[0.0, 1.0], [-servo_stiffness / servo_mass, -servo_damping / servo_mass]])
    phi = expm(a * step)
    return float(phi[0, 0]), float(phi[0, 1]), float(phi[1, 0]), float(phi[1, 1])


class ServoBank:
    """The three limb servos, advanced with exact ZOH steps of a fixed length (scalar math, fast)."""

    def __init__(self, servo_mass: float, servo_damping: float, servo_stiffness: float,
                 stroke_min: float, stroke_max: float, max_speed: float, step: float,
                 positions: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        if not step > 0.0:
            raise ValueError(f"servo step must be > 0 s, got {step}")
        self.step = step
        self.stroke_min = stroke_min
        self.stroke_max = stroke_max
        self.max_speed = max_speed
        self._phi = transition_matrix(servo_mass, servo_damping, servo_stiffness, step)
        self._phi_half = transition_matrix(servo_mass, servo_damping, servo_stiffness, step / 2.0)
        start = [min(max(float(p), stroke_min), stroke_max) for p in positions]
        self.positions = list(start)  # r [m]
        self.velocities = [0.0, 0.0, 0.0]  # r' [m/s]
        self.references = list(start)  # rate-limited reference the loop tracks [m]
        self.setpoints = list(start)  # last clamped r_des [m]

    def set_setpoints(self, setpoints) -> tuple[bool, bool, bool]:
        """Clamp r_des to the stroke and hold it; returns which limbs were clamped."""
        lo, hi = self.stroke_min, self.stroke_max
        clamped = []
        for i in range(3):
            value = float(setpoints[i])
            if not math.isfinite(value):
                raise ValueError(f"actuator setpoint of limb {i + 1} is {value}; it must be a finite number of metres")
            limited = lo if value < lo else hi if value > hi else value
            clamped.append(limited != value)
            self.setpoints[i] = limited
        return clamped[0], clamped[1], clamped[2]

    def set_in_stroke(self, r1: float, r2: float, r3: float) -> None:
        """set_setpoints for three floats already known finite and within the stroke (nothing to clamp)."""
        setpoints = self.setpoints
        setpoints[0] = r1
        setpoints[1] = r2
        setpoints[2] = r3

    def advance(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """Advance one step; return (r, r') at mid-step and at the end (new lists; the end state is kept)."""
        p11, p12, p21, p22 = self._phi
        h11, h12, h21, h22 = self._phi_half
        h = self.step
        vmax = self.max_speed
        limit = vmax * h
        lo, hi = self.stroke_min, self.stroke_max
        positions, velocities, references, setpoints = self.positions, self.velocities, self.references, self.setpoints
        r_mid = [0.0, 0.0, 0.0]
        v_mid = [0.0, 0.0, 0.0]
        r_end = [0.0, 0.0, 0.0]
        v_end = [0.0, 0.0, 0.0]
        for i in (0, 1, 2):
            # trajectory generator: the reference moves towards r_des at most max_speed
            ref = references[i]
            gap = setpoints[i] - ref
            ref += limit if gap > limit else -limit if gap < -limit else gap
            references[i] = ref
            r0 = positions[i]
            v0 = velocities[i]
            e0 = r0 - ref
            rm = ref + h11 * e0 + h12 * v0
            vm = h21 * e0 + h22 * v0
            re = ref + p11 * e0 + p12 * v0
            ve = p21 * e0 + p22 * v0
            # motor voltage limit: speed saturates, position advances with the saturated speed
            if vm > vmax or vm < -vmax:
                vm = vmax if vm > 0.0 else -vmax
                rm = r0 + 0.25 * (v0 + vm) * h
            if ve > vmax or ve < -vmax:
                ve = vmax if ve > 0.0 else -vmax
                re = r0 + 0.5 * (v0 + ve) * h
            # end stops
            if rm > hi or rm < lo:
                rm = hi if rm > hi else lo
                vm = 0.0
            if re > hi or re < lo:
                re = hi if re > hi else lo
                ve = 0.0
            r_mid[i] = rm
            v_mid[i] = vm
            r_end[i] = re
            v_end[i] = ve
        self.positions = r_end
        self.velocities = v_end
        return r_mid, v_mid, r_end, v_end
