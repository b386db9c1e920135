"""One-limb frequency response: the paper's model (eq 30–31, servo q/q_des) and estimates from data.

Signals of one limb (Sugar & Kumar 2002, Sec. 3.1.1, eq 23, eq 26–28): length l, spring force
F = -K_act (l - q) with q = r + d, so the servo output q = l + F / K_act is known from limb_states alone,
and q_des = r_des + d from actuator_setpoints.

Setpoints are a staircase (each r_des held until the next one, as the servo interface does), which lags
its own samples by half a hold period; the servo estimate removes that known delay, so it is the servo's
q/q_des and not the command path's. Keep the sweep's setpoint speed 2 pi f A below the actuator speed
limit (0.25 m/s), or the saturated servo lags more than the linear model.

Bandwidth: the paper's 24 Hz servo bandwidth is sqrt(K2/m2) / 2 pi, the frequency where the phase of
q/q_des passes -90 degrees; that is what `phase_crossover_hz` measures. The -3 dB frequency of the same
second-order system is higher (29 Hz at the damping ratio 0.545) and is reported beside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class LimbModel:
    """Constants of one series-elastic limb (SI): K_act, m1, b1 and the servo's m2, b2, K2."""

    spring_stiffness: float = 1751.0  # K_act [N/m]
    end_mass: float = 0.63  # m1 [kg]
    bearing_damping: float = 9.33  # b1 [N s/m]
    servo_mass: float = 1.81  # m2 [kg]
    servo_damping: float = 298.0  # b2 [N s/m]
    servo_stiffness: float = 41223.0  # K2 [N/m]

    @classmethod
    def from_limb_parameters(cls, limbs: Any, limb: int = 0) -> LimbModel:
        """From compliant_arm_control.arm_config.LimbParameters, limb index 0..2."""
        return cls(float(np.asarray(limbs.spring_stiffness)[limb]), float(limbs.end_mass),
                   float(limbs.bearing_damping), float(limbs.servo_mass), float(limbs.servo_damping),
                   float(limbs.servo_stiffness))


def servo_coefficients(m: LimbModel) -> tuple[np.ndarray, np.ndarray]:
    """q/q_des = K2 / (m2 s^2 + b2 s + K2): (num, den), descending powers of s."""
    # Sugar & Kumar 2002, servo transfer function between eq 29 and eq 30
    return np.array([m.servo_stiffness]), np.array([m.servo_mass, m.servo_damping, m.servo_stiffness])


def spring_force_coefficients(m: LimbModel, k_des: float) -> tuple[np.ndarray, np.ndarray]:
    """f_spring/l: (num, den), descending powers of s."""
    # Sugar & Kumar 2002, eq 30
    ka, m2, b2, k2 = m.spring_stiffness, m.servo_mass, m.servo_damping, m.servo_stiffness
    return np.array([-ka * m2, -ka * b2, -k2 * k_des]), np.array([m2, b2, k2])


def total_force_coefficients(m: LimbModel, k_des: float) -> tuple[np.ndarray, np.ndarray]:
    """f_tot/l: (num, den), descending powers of s."""
    # Sugar & Kumar 2002, eq 31
    ka, m1, b1 = m.spring_stiffness, m.end_mass, m.bearing_damping
    m2, b2, k2 = m.servo_mass, m.servo_damping, m.servo_stiffness
    num = np.array([
        -m1 * m2,
        -(m1 * b2 + m2 * b1),
        -(k2 * m1 + b1 * b2 + ka * m2),
        -(ka * b2 + b1 * k2 * k_des / ka),
        -k_des * k2,
    ])
    return num, np.array([m2, b2, k2])


def _evaluate(coefficients: tuple[np.ndarray, np.ndarray], frequency_hz: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * np.asarray(frequency_hz, float)
    num, den = coefficients
    return np.polyval(num, s) / np.polyval(den, s)


def servo_response(m: LimbModel, frequency_hz: np.ndarray) -> np.ndarray:
    """q/q_des at `frequency_hz` (complex)."""
    # Sugar & Kumar 2002, servo transfer function between eq 29 and eq 30
    return _evaluate(servo_coefficients(m), frequency_hz)


def spring_force_response(m: LimbModel, k_des: float, frequency_hz: np.ndarray) -> np.ndarray:
    """f_spring/l [N/m] at `frequency_hz`: -K_des at low frequency, -K_act at high frequency."""
    # Sugar & Kumar 2002, eq 30
    return _evaluate(spring_force_coefficients(m, k_des), frequency_hz)


def total_force_response(m: LimbModel, k_des: float, frequency_hz: np.ndarray) -> np.ndarray:
    """f_tot/l [N/m] at `frequency_hz`: -K_des at low frequency, -m1 s^2 at high frequency (eq 32)."""
    # Sugar & Kumar 2002, eq 31
    return _evaluate(total_force_coefficients(m, k_des), frequency_hz)


def servo_natural_frequency_hz(m: LimbModel) -> float:
    """sqrt(K2/m2) / 2 pi: the servo bandwidth as the paper states it (24 Hz)."""
    return float(np.sqrt(m.servo_stiffness / m.servo_mass) / (2 * np.pi))


def servo_damping_ratio(m: LimbModel) -> float:
    """b2 / (2 sqrt(K2 m2))."""
    return float(m.servo_damping / (2 * np.sqrt(m.servo_stiffness * m.servo_mass)))


def servo_minus_3db_hz(m: LimbModel) -> float:
    """-3 dB frequency of q/q_des (second-order closed form)."""
    z2 = servo_damping_ratio(m) ** 2
    return servo_natural_frequency_hz(m) * float(np.sqrt(1 - 2 * z2 + np.sqrt((1 - 2 * z2) ** 2 + 1)))


@dataclass(frozen=True)
class FrequencyResponse:
    """An estimated transfer function output/input at `frequency` [Hz] with its coherence (0..1)."""

    frequency: np.ndarray
    response: np.ndarray  # complex
    coherence: np.ndarray

    @property
    def magnitude(self) -> np.ndarray:
        return np.abs(self.response)

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.unwrap(np.angle(self.response)))

    def band(self, f_min: float, f_max: float, min_coherence: float = 0.0) -> FrequencyResponse:
        """The part with f_min <= f <= f_max and coherence >= min_coherence."""
        keep = (self.frequency >= f_min) & (self.frequency <= f_max) & (self.coherence >= min_coherence)
        return FrequencyResponse(self.frequency[keep], self.response[keep], self.coherence[keep])


def uniform_resample(times: np.ndarray, *signals: np.ndarray, rate: float | None = None
                     ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Linear interpolation of signals sampled at `times` onto a uniform grid (mean rate by default)."""
    t = np.asarray(times, float)
    if len(t) < 16:
        raise ValueError(f"need at least 16 samples for a frequency response, got {len(t)}")
    if rate is None:  # the mean rate: receive times that arrive in bursts have a tiny median interval
        rate = (len(t) - 1) / float(t[-1] - t[0]) if t[-1] > t[0] else float("nan")
    if not np.isfinite(rate) or rate <= 0:
        raise ValueError("sample times must increase")
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate)) + 1) / rate
    return grid, [np.interp(grid, t, np.asarray(s, float)) for s in signals]


def estimate_transfer_function(u: np.ndarray, y: np.ndarray, rate: float, resolution_hz: float = 0.25,
                               min_input_power: float = 1e-4) -> FrequencyResponse:
    """Cross-spectral estimate H = P_uy / P_uu (Welch, Hann, 50 % overlap) of y/u sampled uniformly at `rate` [Hz].

    Only frequencies the input excites are kept: P_uu at least `min_input_power` times its peak (a sweep's
    band; outside it H is the ratio of two noise floors, with a spuriously high coherence).
    """
    from scipy.signal import coherence, csd, welch  # scipy.signal imports slowly; only needed here

    u = np.asarray(u, float)
    y = np.asarray(y, float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"input and output must be 1-D of equal length, got {u.shape} and {y.shape}")
    nperseg = min(len(u), int(2 ** np.ceil(np.log2(rate / resolution_hz))))
    f, puu = welch(u, fs=rate, nperseg=nperseg)
    _, puy = csd(u, y, fs=rate, nperseg=nperseg)
    _, coh = coherence(u, y, fs=rate, nperseg=nperseg)
    keep = (f > 0) & (puu > 0) & (puu >= min_input_power * float(np.max(puu, initial=0.0)))
    return FrequencyResponse(f[keep], puy[keep] / puu[keep], coh[keep])


def sine_fit_response(times: np.ndarray, u: np.ndarray, y: np.ndarray, frequency_hz: float) -> complex:
    """y/u at one frequency from least-squares sine fits (stepped-sine testing)."""
    t = np.asarray(times, float)
    w = 2 * np.pi * frequency_hz
    a = np.column_stack([np.cos(w * t), np.sin(w * t), np.ones_like(t)])
    cu, *_ = np.linalg.lstsq(a, np.asarray(u, float), rcond=None)
    cy, *_ = np.linalg.lstsq(a, np.asarray(y, float), rcond=None)
    # x(t) = c cos + s sin = Re{(c - j s) e^{jwt}}
    pu, py = cu[0] - 1j * cu[1], cy[0] - 1j * cy[1]
    if abs(pu) == 0:
        raise ValueError(f"the input has no component at {frequency_hz} Hz")
    return complex(py / pu)


def phase_crossover_hz(fr: FrequencyResponse, phase_deg: float = -90.0, min_coherence: float = 0.5) -> float:
    """First frequency where the unwrapped phase falls through `phase_deg` (linear interpolation)."""
    good = fr.band(0.0, np.inf, min_coherence)
    ph = good.phase_deg
    below = np.nonzero(ph <= phase_deg)[0]
    if len(below) == 0 or below[0] == 0:
        raise ValueError(f"the measured phase never crosses {phase_deg} degrees inside "
                         f"{good.frequency[:1]}..{good.frequency[-1:]} Hz; sweep to higher frequency")
    i = below[0]
    f0, f1, p0, p1 = good.frequency[i - 1], good.frequency[i], ph[i - 1], ph[i]
    return float(f0 + (phase_deg - p0) * (f1 - f0) / (p1 - p0))


def minus_3db_hz(fr: FrequencyResponse, min_coherence: float = 0.5) -> float:
    """First frequency where |H| falls below the low-frequency gain / sqrt 2 (interpolated)."""
    good = fr.band(0.0, np.inf, min_coherence)
    mag = good.magnitude
    dc = float(np.median(mag[: max(3, len(mag) // 50)]))
    below = np.nonzero(mag < dc / np.sqrt(2))[0]
    if len(below) == 0 or below[0] == 0:
        raise ValueError("the measured gain never drops 3 dB inside the sweep; sweep to higher frequency")
    i = below[0]
    f0, f1, m0, m1 = good.frequency[i - 1], good.frequency[i], mag[i - 1], mag[i]
    return float(f0 + (dc / np.sqrt(2) - m0) * (f1 - f0) / (m1 - m0))


@dataclass(frozen=True)
class LimbSweep:
    """Estimates from a sweep on one limb; a response is None when its input did not move."""

    limb: int  # 0-based
    servo: FrequencyResponse | None  # q / q_des, half-hold delay removed
    stiffness: FrequencyResponse | None  # F / l, compare with eq 30
    phase_crossover_hz: float | None
    minus_3db_hz: float | None
    hold_delay: float = 0.0  # [s] removed from the servo estimate (half the setpoint period)


def analyse_limb_sweep(times: np.ndarray, lengths: np.ndarray, forces: np.ndarray, limb: int, model: LimbModel,
                       setpoint_times: np.ndarray | None = None, setpoints: np.ndarray | None = None,
                       free_length: float = 0.0, resolution_hz: float = 0.25,
                       min_motion: float = 1e-5, hold_period: float | None = None) -> LimbSweep:
    """Servo q/q_des and stiffness F/l of `limb` from limb_states (N, 3) and actuator_setpoints (M, 3).

    hold_period: how long each setpoint is held [s] (default: the mean setpoint interval).
    """
    t = np.asarray(times, float)
    length = np.asarray(lengths, float)[:, limb]
    force = np.asarray(forces, float)[:, limb]
    q = length + force / model.spring_stiffness  # eq 23 with q = r + d (eq 26)
    servo = crossing = bw3 = None
    delay = 0.0
    if setpoints is not None and setpoint_times is not None and len(setpoint_times) > 1:
        ts = np.asarray(setpoint_times, float)
        q_des = np.interp(t, ts, np.asarray(setpoints, float)[:, limb]) + free_length
        if np.std(q_des) > min_motion:
            # half the mean setpoint interval (robust to setpoints received in bursts)
            delay = 0.5 * (float(ts[-1] - ts[0]) / (len(ts) - 1) if hold_period is None else hold_period)
            grid, (u, y) = uniform_resample(t, q_des, q)
            raw = estimate_transfer_function(u, y, 1.0 / (grid[1] - grid[0]), resolution_hz)
            servo = FrequencyResponse(raw.frequency, raw.response * np.exp(2j * np.pi * raw.frequency * delay),
                                      raw.coherence)
            try:
                crossing = phase_crossover_hz(servo)
                bw3 = minus_3db_hz(servo)
            except ValueError:
                pass
    stiffness = None
    if np.std(length) > min_motion:
        grid, (u, y) = uniform_resample(t, length, force)
        stiffness = estimate_transfer_function(u, y, 1.0 / (grid[1] - grid[0]), resolution_hz)
    if servo is None and stiffness is None:
        raise ValueError(f"limb {limb + 1}: neither its setpoint nor its length moves more than "
                         f"{min_motion} m rms; this is not a sweep of that limb")
    return LimbSweep(limb, servo, stiffness, crossing, bw3, delay)


def plot_bode(path: str | Path, measured: FrequencyResponse, model: dict[str, np.ndarray] | None, title: str,
              magnitude_label: str, min_coherence: float = 0.5, frequency_marks: dict[str, float] | None = None,
              phase_mark: float | None = None) -> Path:
    """Bode plot (magnitude, phase) of a measured response with model curves {label: H(f_measured)};
    `frequency_marks` {label: Hz} are drawn as vertical lines, `phase_mark` [deg] as a horizontal one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    good = measured.band(0.0, np.inf, min_coherence)
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax_m.loglog(good.frequency, good.magnitude, ".", ms=3, label="measured")
    ax_p.semilogx(good.frequency, good.phase_deg, ".", ms=3, label="measured")
    for label, h in (model or {}).items():
        h = np.asarray(h)[np.isin(measured.frequency, good.frequency)]
        ax_m.loglog(good.frequency, np.abs(h), "--", label=label)
        ax_p.semilogx(good.frequency, np.degrees(np.unwrap(np.angle(h))), "--", label=label)
    for (label, f_mark), style in zip((frequency_marks or {}).items(), (":", "-."), strict=False):
        for ax in (ax_m, ax_p):
            ax.axvline(f_mark, color="0.3", ls=style, lw=1.0, label=label if ax is ax_p else None)
    if phase_mark is not None:
        ax_p.axhline(phase_mark, color="0.6", lw=0.8)
    if frequency_marks:
        ax_p.legend(fontsize=8, loc="lower left")
    ax_m.set_ylabel(magnitude_label)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_m.set_title(title)
    ax_m.grid(True, which="both", alpha=0.3)
    ax_p.grid(True, which="both", alpha=0.3)
    ax_m.legend()
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_model_family(path: str | Path, model: LimbModel, k_des_values: np.ndarray,
                      frequency_hz: np.ndarray | None = None) -> Path:
    """Figs 11-12 of the paper: |f_spring/l| (eq 30) and |f_tot/l| (eq 31) for several K_des, in N/m."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = np.logspace(-1, 2, 400) if frequency_hz is None else np.asarray(frequency_hz, float)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for k in np.asarray(k_des_values, float):
        axes[0].loglog(f, np.abs(spring_force_response(model, k, f)), label=f"K_des {k:.0f} N/m ({k / 100:.2f} N/cm)")
        axes[1].loglog(f, np.abs(total_force_response(model, k, f)), label=f"K_des {k:.0f} N/m")
    axes[0].set_title("f_spring / l (eq 30)")
    axes[1].set_title("f_tot / l (eq 31)")
    for ax in axes:
        ax.set_xlabel("frequency [Hz]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|F / l| [N/m]")
    axes[0].legend(fontsize=7)
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sweep_limb(lengths: np.ndarray, setpoints: np.ndarray | None = None, min_motion: float = 1e-5,
               dominance: float = 10.0) -> int | None:
    """The one limb (0-based) whose setpoint (else length) moves `dominance` times more than the others.

    A bag where only one limb is driven is a frequency-response sweep, not a stiffness experiment.
    """
    signal_ = np.asarray(setpoints if setpoints is not None and len(setpoints) > 1 else lengths, float)
    if signal_.ndim != 2 or signal_.shape[1] != 3 or len(signal_) < 2:
        return None
    spread = np.nanstd(signal_, axis=0)
    order = np.argsort(spread)[::-1]
    if spread[order[0]] > min_motion and spread[order[0]] > dominance * spread[order[1]]:
        return int(order[0])
    return None
