"""The limb sensors as on the hardware: quantised encoders, optional noise, force from the spring deflection.

- Limb length l_i: the length encoders, quantised to the encoder step (5000 counts/inch = 5.08 um).
- Spring compression l_i - r_i - d_i (negated): the linear encoder across the spring, same step
  (Sugar & Kumar 2002, sec 2.1). The reported force is K_act * (measured compression) (eq 23), so
  it carries the encoder's quantisation and noise, not the model's internal force.
- Velocity: finite difference of the quantised length, then a first-order low-pass (cut-off
  velocity_cutoff). One count per 1 ms step is 5 mm/s of raw difference; the filter trades that
  quantisation noise for a lag of 1/(2 pi f_c) s (3.2 ms at 50 Hz).
- Noise: zero-mean Gaussian added before quantisation, standard deviations noise_length and
  noise_deflection [m], from a seeded generator, so runs are reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class SensorReading(NamedTuple):
    """One sample of limb_states: time [s], lengths [m], rates [m/s], forces [N] of limbs 1..3."""

    t: float
    lengths: tuple[float, float, float]
    velocities: tuple[float, float, float]
    forces: tuple[float, float, float]


@dataclass(frozen=True)
class SensorSettings:
    """Noise, seed and velocity filter of the limb sensors (the encoder step comes from the arm)."""

    noise_length: float = 0.0  # standard deviation of the length encoder noise [m]
    noise_deflection: float = 0.0  # standard deviation of the spring-deflection encoder noise [m]
    seed: int = 0
    velocity_cutoff: float = 50.0  # low-pass cut-off of the differentiated length [Hz]

    def __post_init__(self) -> None:
        for name in ("noise_length", "noise_deflection"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensor.{name} must be a finite standard deviation >= 0 m, got {value}")
        if not (math.isfinite(self.velocity_cutoff) and self.velocity_cutoff > 0.0):
            raise ValueError(f"sensor.velocity_cutoff must be > 0 Hz, got {self.velocity_cutoff}")


def quantise(value: float, resolution: float) -> float:
    """Nearest encoder count times the encoder step."""
    # Sugar & Kumar 2002, sec 2.1: 5000 counts per inch
    return math.floor(value / resolution + 0.5) * resolution


class LimbSensors:
    """Turns true limb lengths and actuator positions into what the encoders report."""

    _NOISE_BLOCK = 3000

    def __init__(self, spring_stiffness, free_length, resolution: float, period: float,
                 settings: SensorSettings | None = None):
        if not period > 0.0:
            raise ValueError(f"sensor sample period must be > 0 s, got {period}")
        if not resolution > 0.0:
            raise ValueError(f"encoder resolution must be > 0 m, got {resolution}")
        self.settings = settings or SensorSettings()
        self.spring_stiffness = tuple(float(k) for k in spring_stiffness)
        self.free_length = tuple(float(d) for d in free_length)
        self.resolution = float(resolution)
        self.period = float(period)
        self._inverse_resolution = 1.0 / self.resolution
        self._inverse_period = 1.0 / self.period
        self._alpha = 1.0 - math.exp(-2.0 * math.pi * self.settings.velocity_cutoff * period)
        self._rng = np.random.default_rng(self.settings.seed)
        self._noisy = self.settings.noise_length > 0.0 or self.settings.noise_deflection > 0.0
        self._noise: list[float] = []
        self._noise_index = 0
        self._last_lengths: tuple[float, float, float] | None = None
        self._velocities = (0.0, 0.0, 0.0)

    def reset(self) -> None:
        """Forget the velocity filter state (the next sample reports zero velocity)."""
        self._last_lengths = None
        self._velocities = (0.0, 0.0, 0.0)

    def _gauss(self) -> float:
        if self._noise_index >= len(self._noise):
            self._noise = self._rng.standard_normal(self._NOISE_BLOCK).tolist()
            self._noise_index = 0
        value = self._noise[self._noise_index]
        self._noise_index += 1
        return value

    def measure(self, t: float, lengths, actuator_positions) -> SensorReading:
        """Sample the encoders at time t from the true lengths l_i and actuator positions r_i."""
        res = self.resolution
        inv_res = self._inverse_resolution
        floor = math.floor
        k1, k2, k3 = self.spring_stiffness
        d1, d2, d3 = self.free_length
        l1, l2, l3 = lengths
        # compression (positive when the spring is pushed together), eq 23
        c1 = actuator_positions[0] + d1 - l1
        c2 = actuator_positions[1] + d2 - l2
        c3 = actuator_positions[2] + d3 - l3
        if self._noisy:
            sl, sd, gauss = self.settings.noise_length, self.settings.noise_deflection, self._gauss
            l1, l2, l3 = l1 + sl * gauss(), l2 + sl * gauss(), l3 + sl * gauss()
            c1, c2, c3 = c1 + sd * gauss(), c2 + sd * gauss(), c3 + sd * gauss()
        m1 = floor(l1 * inv_res + 0.5) * res
        m2 = floor(l2 * inv_res + 0.5) * res
        m3 = floor(l3 * inv_res + 0.5) * res
        # Sugar & Kumar 2002, eq 23: F = K_act * measured compression
        forces = (k1 * (floor(c1 * inv_res + 0.5) * res), k2 * (floor(c2 * inv_res + 0.5) * res),
                  k3 * (floor(c3 * inv_res + 0.5) * res))
        last = self._last_lengths
        if last is None:
            v = (0.0, 0.0, 0.0)
        else:
            a = self._alpha
            inv = self._inverse_period
            v1, v2, v3 = self._velocities
            v = (v1 + a * ((m1 - last[0]) * inv - v1), v2 + a * ((m2 - last[1]) * inv - v2),
                 v3 + a * ((m3 - last[2]) * inv - v3))
        measured = (m1, m2, m3)
        self._last_lengths = measured
        self._velocities = v
        return SensorReading(t, measured, v, forces)
