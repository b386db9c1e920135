"""Sine fitting of sampled responses (stepped-sine frequency response from batch runs)."""

import numpy as np


def phasor(t: np.ndarray, y: np.ndarray, frequency: float) -> complex:
    """Complex amplitude P of the best fit y ~ Re(P exp(j 2 pi f t)) + offset (least squares)."""
    w = 2.0 * np.pi * frequency
    design = np.column_stack([np.cos(w * t), -np.sin(w * t), np.ones_like(t)])
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    return complex(coefficients[0], coefficients[1])


def zoh_input_phasor(t: np.ndarray, held: np.ndarray, frequency: float, step: float) -> complex:
    """Fundamental of a zero-order-held sequence: samples at t_k held over [t_k, t_k + step).

    The held staircase's fundamental is the sampled sine delayed by step/2 and scaled by sinc(f step),
    which is what a servo driven by the held setpoints responds to.
    """
    return phasor(t + 0.5 * step, held, frequency) * np.sinc(frequency * step)
