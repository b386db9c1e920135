"""Limb velocities from 1 kHz encoder lengths: the first-order low-pass differentiator, allocation-free.

    v_k = v_{k-1} + alpha_k ((l_k - l_{k-1}) / dt_k - v_{k-1}),   alpha_k = 1 - exp(-2 pi f_c dt_k)

A backward difference (exact for a ramp, linear phase, delay dt/2) followed by the exact discretisation
of a first-order low-pass at f_c (the pole e^{-2 pi f_c dt}). One encoder count per 1 ms step is 5 mm/s
of raw difference; the low-pass trades that quantisation noise for a delay. At a fixed period T its
transfer function is

    V(z) / L(z) = (1 - z^-1) / T * alpha / (1 - (1 - alpha) z^-1)

with unit gain to velocity at DC and group delay T (1/2 + (1 - alpha) / alpha) at low frequency
(3.21 ms at f_c = 50 Hz, T = 1 ms; about 1 / (2 pi f_c) + T / 2). The damping limit of damping.py uses
`frequency_response` of this very filter, so the delay is accounted for where it matters.

`update` works on plain floats and writes into one list kept by the filter (no array, no new list per
sample): the controller calls it at 1 kHz. A sample period that is not positive and finite (a repeated
or reordered stamp, a restart) resets the filter instead of differencing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

DEFAULT_CUTOFF_HZ = 50.0  # the simulator's sensor filter uses the same; see docs/damping.md for the trade


class LowPassDifferentiator:
    """Velocities of `channels` signals: backward difference, then a first-order low-pass at cutoff_hz."""

    def __init__(self, cutoff_hz: float = DEFAULT_CUTOFF_HZ, channels: int = 3) -> None:
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0.0):
            raise ValueError(f"velocity filter cut-off must be a positive number of Hz, got {cutoff_hz}")
        if int(channels) != channels or channels < 1:
            raise ValueError(f"channels must be an integer >= 1, got {channels}")
        self.cutoff_hz = float(cutoff_hz)
        self._omega = 2.0 * math.pi * self.cutoff_hz
        self._n = int(channels)
        self._last = [0.0] * self._n
        self.velocities = [0.0] * self._n  # the output, updated in place
        self._primed = False
        self._dt = math.nan
        self._alpha = 0.0

    def reset(self) -> None:
        """Forget the history: the next sample reports zero velocity."""
        self._primed = False
        for i in range(self._n):
            self.velocities[i] = 0.0

    def update(self, values: Sequence[float], dt: float) -> list[float]:
        """Feed one sample taken dt seconds after the previous one; returns `velocities` (same list)."""
        v, last = self.velocities, self._last
        if not self._primed or not (dt > 0.0 and dt < math.inf):
            for i in range(self._n):
                last[i] = float(values[i])
                v[i] = 0.0
            self._primed = True
            return v
        if dt != self._dt:  # recomputed only when the period changes (jitter), not every sample
            self._dt = dt
            self._alpha = 1.0 - math.exp(-self._omega * dt)
        a, inv = self._alpha, 1.0 / dt
        for i in range(self._n):
            x = float(values[i])
            v[i] += a * ((x - last[i]) * inv - v[i])
            last[i] = x
        return v

    def alpha(self, period: float) -> float:
        """Filter coefficient at a fixed sample period."""
        return 1.0 - math.exp(-self._omega * period)

    def frequency_response(self, frequency_hz: float | np.ndarray, period: float) -> complex | np.ndarray:
        """Estimated velocity over true velocity, V(e^{jwT}) / (jw L(e^{jwT})), at a fixed period T."""
        a = self.alpha(period)
        w = 2.0 * np.pi * np.asarray(frequency_hz, dtype=float)
        zinv = np.exp(-1j * w * period)
        return (1.0 - zinv) / period * a / (1.0 - (1.0 - a) * zinv) / (1j * w)

    def group_delay(self, period: float) -> float:
        """Low-frequency group delay [s]: T/2 of the difference plus (1 - alpha)/alpha T of the low-pass."""
        a = self.alpha(period)
        return period * (0.5 + (1.0 - a) / a)
