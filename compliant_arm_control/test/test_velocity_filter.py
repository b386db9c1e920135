"""The low-pass differentiator: exact on a ramp, its lag on a parabola is its group delay, its sine response."""

import math

import numpy as np
import pytest

from compliant_arm_control.velocity_filter import LowPassDifferentiator

T = 1e-3  # 1 kHz
FC = 50.0
ALPHA = 1.0 - math.exp(-2.0 * math.pi * FC * T)


def run(filt, signal, dt=T):
    """Filter output after each sample of `signal` (rows = samples, 3 channels)."""
    out = []
    for k, row in enumerate(signal):
        out.append(list(filt.update(row, dt if k else math.nan)))
    return np.array(out)


def test_ramp_gives_the_exact_rate_after_the_first_order_transient():
    t = np.arange(400) * T
    v0 = np.array([0.02, -0.1, 0.0])
    out = run(LowPassDifferentiator(FC), 0.5 + t[:, None] * v0)
    k = np.arange(400)[:, None]
    # v_k = v0 (1 - (1 - alpha)^k): a first-order step from 0 (the first sample only primes the filter)
    np.testing.assert_allclose(out, v0 * (1.0 - (1.0 - ALPHA) ** k), atol=1e-12)
    np.testing.assert_allclose(out[-1], v0, atol=1e-12)


def test_lag_on_a_parabola_is_the_group_delay():
    """Constant acceleration a: a unit-DC-gain filter lags the true rate a t by its DC group delay."""
    filt = LowPassDifferentiator(FC)
    tau = filt.group_delay(T)
    assert tau == pytest.approx(T * (0.5 + (1.0 - ALPHA) / ALPHA), rel=1e-15)
    assert tau == pytest.approx(3.209e-3, abs=1e-6)  # about 1/(2 pi 50 Hz) + T/2
    a = 3.0
    t = np.arange(1000) * T
    out = run(filt, np.repeat((0.5 * a * t**2)[:, None], 3, axis=1))
    np.testing.assert_allclose(out[-1], a * (t[-1] - tau), rtol=1e-9)


@pytest.mark.parametrize("frequency", [1.0, 8.4, 24.0, 80.0])
def test_sine_response_matches_the_discrete_transfer_function(frequency):
    w = 2.0 * math.pi * frequency
    t = np.arange(4000) * T
    amplitude = 1e-3
    out = run(LowPassDifferentiator(FC), np.repeat((amplitude * np.sin(w * t))[:, None], 3, axis=1))[:, 0]
    # independent: V/L = (1 - z^-1)/T * alpha / (1 - (1 - alpha) z^-1) at z = e^{jwT}
    z = np.exp(1j * w * T)
    expected = amplitude * (1.0 - 1.0 / z) / T * ALPHA / (1.0 - (1.0 - ALPHA) / z)
    tail = slice(1000, None)  # transient gone ((1 - alpha)^1000 ~ 1e-137)
    basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])
    (s, c), *_ = np.linalg.lstsq(basis, out[tail], rcond=None)
    assert complex(s, c) == pytest.approx(expected * 1.0, rel=1e-9)  # sin coefficient + j cos coefficient
    response = LowPassDifferentiator(FC).frequency_response(frequency, T)
    assert response == pytest.approx(expected / (1j * w * amplitude), rel=1e-12)


def test_group_delay_is_the_slope_of_the_phase_at_low_frequency():
    filt = LowPassDifferentiator(FC)
    f = np.array([0.01, 0.02])
    phase = np.unwrap(np.angle(filt.frequency_response(f, T)))
    slope = -(phase[1] - phase[0]) / (2.0 * math.pi * (f[1] - f[0]))
    assert slope == pytest.approx(filt.group_delay(T), rel=1e-4)


def test_a_jittery_period_still_gives_the_exact_ramp_rate():
    rng = np.random.default_rng(1)
    dts = T * (1.0 + 0.3 * rng.uniform(-1, 1, 600))
    t = np.concatenate([[0.0], np.cumsum(dts)])
    filt = LowPassDifferentiator(FC)
    filt.update([0.0, 0.0, 0.0], math.nan)
    for k in range(1, len(t)):
        out = filt.update([0.2 * t[k], 0.0, -0.2 * t[k]], dts[k - 1])
    np.testing.assert_allclose(out, [0.2, 0.0, -0.2], atol=1e-12)


def test_output_is_one_list_updated_in_place_and_a_bad_period_resets():
    filt = LowPassDifferentiator(FC)
    first = filt.update([0.0, 0.0, 0.0], math.nan)
    second = filt.update([1e-3, 1e-3, 1e-3], T)
    assert first is second is filt.velocities
    assert second[0] == pytest.approx(ALPHA * 1.0)
    for bad in (0.0, -T, math.inf, math.nan):
        assert filt.update([5.0, 5.0, 5.0], bad) == [0.0, 0.0, 0.0]  # a jump at a restart is not a velocity
        assert filt.update([5.0, 5.0, 5.0], T) == [0.0, 0.0, 0.0]
    filt.update([5.001, 5.0, 5.0], T)
    filt.reset()
    assert filt.velocities == [0.0, 0.0, 0.0]
    assert filt.update([9.0, 9.0, 9.0], T) == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("cutoff", [0.0, -1.0, math.nan, math.inf])
def test_cutoff_must_be_a_positive_frequency(cutoff):
    with pytest.raises(ValueError, match="cut-off"):
        LowPassDifferentiator(cutoff)
