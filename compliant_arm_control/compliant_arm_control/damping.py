"""Cartesian damping D beside K: joint damping, effective mass, damping ratio, and whether D is achievable.

Damping is a velocity term in the actuator setpoints: eq 47 with f_des gaining -B^-1 D X' (X' = J l' =
B^-T l', eq 42 and eq 44), i.e. the joint law F - f_des = -k (l - l_o) - c l' with the joint damping
c = B^-1 D B^-T (the damping analogue of eq 34). It is delivered through the 24 Hz servo (eq 30–31),
the spring K_act and the velocity filter, all of which lag; above some c the limbs' port impedance
has a negative real part at some frequency (the arm is no longer passive) or the stroke / speed would
saturate. docs/damping.md derives the limit; `check_damping_request` applies it and, like
stiffness.check_stiffness_request, says why and by how much to scale D when it refuses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .arm_config import ArmConfig, LimbParameters
from .kinematics import inverse_kinematics
from .refusal_advice import first_asymmetry, matrix_values, scale_advice
from .stiffness import AXES, DEFAULT_ENVELOPE, DEFAULT_SYMMETRY_TOLERANCE, joint_stiffness
from .transmission import force_transmission_matrix
from .velocity_filter import DEFAULT_CUTOFF_HZ, LowPassDifferentiator

DEFAULT_SAMPLE_PERIOD = 1e-3  # limb_states period [s] (1 kHz)
# Sample -> servo: half a period of zero-order hold plus up to half a period of transport [s].
DEFAULT_LOOP_DELAY = 1e-3
# Limb speed and acceleration up to which D must be delivered within stroke and speed limits: the
# stiffness envelope's 1 cm swung at the arm's own 2-3 Hz (m/s, m/s^2).
DEFAULT_SPEED_ENVELOPE = 0.1
DEFAULT_ACCELERATION_ENVELOPE = 2.5
MAX_DAMPING = 1.0e6  # |D_ij| above this is refused before any analysis (SI)
# Frequencies over which passivity is checked: 0.1 Hz to the 1 kHz loop's Nyquist frequency.
FREQUENCIES_HZ = np.logspace(-1.0, math.log10(500.0), 300)


def _matrix(value: Any, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.size != 9:
        raise ValueError(f"{name} must be 3x3 (or 9 values row-major), got shape {np.shape(value)}")
    return array.reshape(3, 3)


def joint_damping(B: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Joint damping c = B^-1 D B^-T [N s/m] realising Cartesian damping D (as k = B^-1 K B^-T)."""
    # Sugar & Kumar 2002, eq 34 with D for K (from eq 42–44: F = -c l' gives W = -B c B^T X')
    return joint_stiffness(B, D)


def effective_mass(config: ArmConfig, pose: Sequence[float] | np.ndarray | None = None) -> np.ndarray:
    """Cartesian mass at pose: M_x = diag(m_e, m_e, I_e) + m1 sum_i J_i^T J_i, J_i = dP_i/dX.

    The end effector is a rigid body (mass m_e, inertia I_e about the reference point, the arm's
    effector_mass / effector_inertia); each limb's end mass m1 is a point mass at its moving pivot
    P_i = c + R(theta) p_i. Along the limb that is eq 28's m1 (the J^-T m1 J^-1 = B m1 B^T of eq 42,
    eq 44); across it, it stands for the limb turning about its ground pivot, whose inertia the paper does
    not give. It is the mass the simulator integrates, so damping_ratio means the same ratio there.
    """
    # Sugar & Kumar 2002, eq 3–5 (P_i) and 42 (velocities)
    geometry = config.geometry
    x = geometry.home_pose if pose is None else np.asarray(pose, dtype=float)
    c, s = math.cos(x[2]), math.sin(x[2])
    offsets = geometry.moving_pivots @ np.array([[c, s], [-s, c]])  # R(theta) p_i, rows
    M = np.diag([config.effector_mass, config.effector_mass, config.effector_inertia])
    for rx, ry in offsets:
        J = np.array([[1.0, 0.0, -ry], [0.0, 1.0, rx]])  # dP_i/dX
        M = M + config.limbs.end_mass * (J.T @ J)
    return M


def _spd_power(A: np.ndarray, power: float) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (A + A.T))
    return (V * w**power) @ V.T


def damping_from_ratio(zeta: Sequence[float], K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """D = 2 Z (M # K) Z with Z = diag(sqrt(zeta)) and M # K = M^1/2 (M^-1/2 K M^-1/2)^1/2 M^1/2.

    M # K is the matrix geometric mean, the matrix sqrt(K M): for diagonal M and K, D_ii = 2 zeta_i
    sqrt(K_ii M_ii); for equal zeta every mode of M X'' + D X' + K X = 0 has damping ratio zeta exactly
    (M^-1/2 D M^-1/2 = 2 zeta (M^-1/2 K M^-1/2)^1/2 shares its eigenvectors). D is symmetric and
    positive semi-definite for any zeta >= 0. K and M must be symmetric positive definite.
    """
    z = np.asarray(zeta, dtype=float)
    if z.shape != (3,) or not np.all(np.isfinite(z)) or np.any(z < 0.0):
        raise ValueError(f"damping_ratio must be 3 finite values >= 0 (x, y, theta), got {list(np.ravel(z))}")
    K, M = _matrix(K, "K"), _matrix(M, "M")
    root, inv_root = _spd_power(M, 0.5), _spd_power(M, -0.5)
    mean = root @ _spd_power(inv_root @ K @ inv_root, 0.5) @ root
    scale = np.sqrt(z)
    D = 2.0 * scale[:, None] * mean * scale[None, :]
    return 0.5 * (D + D.T)


def inherent_damping(limbs: LimbParameters, k: np.ndarray, loop_delay: float = DEFAULT_LOOP_DELAY) -> np.ndarray:
    """Joint damping the limbs already have at low frequency: c_0 = theta (K_act - k) + b1 K_act^-1 k.

    theta = b2 / K2 + loop delay is the servo's lag at low frequency (q = G q_des, G ~ 1 - theta s);
    the actuator trails the limb, so the spring's K_act - k share acts through a lag like a damper,
    and the bearings damp the k / K_act share the actuator does not follow. Re Z_k(j w) as w -> 0.
    """
    # Sugar & Kumar 2002, eq 28, eq 30 and eq 47 to first order in s
    kact = np.asarray(limbs.spring_stiffness, dtype=float)
    theta = limbs.servo_damping / limbs.servo_stiffness + loop_delay
    c0 = theta * (np.diag(kact) - k) + limbs.bearing_damping * k / kact[:, None]
    return 0.5 * (c0 + c0.T)


# ---- the passivity limit ----------------------------------------------------------------------------
_TERMS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _frequency_terms(limbs: LimbParameters, frequencies_hz: np.ndarray, cutoff_hz: float, sample_period: float,
                     loop_delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The K- and c-independent factors of Z (cached: an update is validated in the control thread).

    Z(s) = -f / (s l) with f the limbs' force on their moving pivots (eq 28 left side) and
    q = G e^{-s tau} q_des, q_des = l - K_act^-1 (k l + c H s l): the servo G of eq 30–31, the loop
    delay tau, the velocity filter H. Then Z = Z_k + diag(z_c) c with
    Z_k(s) = diag((K_act + b1 s) / s) ((1 - G e) I + G e K_act^-1 k) and z_c = (K_act + b1 s) G e H / K_act.
    Returns spring = (K_act + b1 s) / s (n, 3), G e (n,) and z_c (n, 3).
    """
    # Sugar & Kumar 2002, eq 28, eq 30–31 and eq 47 (with the damping term)
    kact = tuple(float(v) for v in limbs.spring_stiffness)
    key = (kact, limbs.bearing_damping, limbs.servo_mass, limbs.servo_damping, limbs.servo_stiffness,
           float(cutoff_hz), float(sample_period), float(loop_delay), frequencies_hz.tobytes())
    terms = _TERMS.get(key)
    if terms is None:
        s = 2j * np.pi * frequencies_hz
        G = limbs.servo_stiffness / (limbs.servo_mass * s**2 + limbs.servo_damping * s + limbs.servo_stiffness)
        Ge = G * np.exp(-s * loop_delay)
        H = LowPassDifferentiator(cutoff_hz).frequency_response(frequencies_hz, sample_period)
        k_act = np.array(kact)
        spring = (k_act[None, :] + limbs.bearing_damping * s[:, None]) / s[:, None]
        terms = (spring, Ge, spring * (Ge * s * H)[:, None] / k_act[None, :])
        if len(_TERMS) >= 8:
            _TERMS.pop(next(iter(_TERMS)))
        _TERMS[key] = terms
    return terms


def _stiffness_hermitian(limbs: LimbParameters, k: np.ndarray, spring: np.ndarray, Ge: np.ndarray) -> np.ndarray:
    """Hermitian part of Z_k at each frequency, (n, 3, 3)."""
    kact = np.asarray(limbs.spring_stiffness, dtype=float)
    Zk = spring[:, :, None] * ((1.0 - Ge)[:, None, None] * np.eye(3)[None] + Ge[:, None, None] * (k / kact[:, None]))
    return 0.5 * (Zk + np.conj(np.swapaxes(Zk, 1, 2)))


def _damping_hermitian(zc: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Hermitian part of diag(z_c) c at each frequency, (n, 3, 3)."""
    Zc = zc[:, :, None] * c[None]
    return 0.5 * (Zc + np.conj(np.swapaxes(Zc, 1, 2)))


@dataclass(frozen=True)
class PassivityLimit:
    """Largest scale s of c keeping Z_k + s Z_c passive (inf when damping never hurts), and where."""

    scale: float
    frequency_hz: float
    stiffness_passive: bool  # Z_k alone is passive at every checked frequency


def passivity_limit(c: np.ndarray, k: np.ndarray, limbs: LimbParameters, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                    sample_period: float = DEFAULT_SAMPLE_PERIOD, loop_delay: float = DEFAULT_LOOP_DELAY,
                    frequencies_hz: np.ndarray = FREQUENCIES_HZ) -> PassivityLimit:
    """Largest s with Herm Z_k(jw) + s Herm Z_c(jw) >= 0 at every frequency where Herm Z_k > 0."""
    spring, Ge, zc = _frequency_terms(limbs, frequencies_hz, cutoff_hz, sample_period, loop_delay)
    k, c = np.asarray(k, dtype=float), np.asarray(c, dtype=float)
    kact = np.asarray(limbs.spring_stiffness, dtype=float)
    if np.all(kact == kact[0]):
        return _equal_springs_limit(c, k, float(kact[0]), spring[:, 0], Ge, zc[:, 0], frequencies_hz)
    Pk = _stiffness_hermitian(limbs, k, spring, Ge)
    w, V = np.linalg.eigh(Pk)
    positive = w[:, 0] > 0.0
    if not np.any(positive):
        return PassivityLimit(math.inf, math.nan, False)
    w, V, zc = w[positive], V[positive], zc[positive]
    inv_root = (V * (w**-0.5)[:, None, :]) @ np.conj(np.swapaxes(V, 1, 2))  # (Herm Z_k)^-1/2
    worst = np.linalg.eigvalsh(inv_root @ -_damping_hermitian(zc, c) @ inv_root)[:, -1]
    i = int(np.argmax(worst))
    scale = 1.0 / float(worst[i]) if worst[i] > 1e-300 else math.inf
    return PassivityLimit(scale, float(frequencies_hz[positive][i]), bool(np.all(positive)))


def _equal_springs_limit(c: np.ndarray, k: np.ndarray, kact: float, spring: np.ndarray, Ge: np.ndarray,
                         zc: np.ndarray, frequencies_hz: np.ndarray) -> PassivityLimit:
    """passivity_limit when every limb has the same K_act (the paper's arm): all real and symmetric.

    Herm Z_k = a0 I + ak k and Herm(z_c c) = Re(z_c) c with scalar a0, ak, z_c, so one eigen-decomposition
    k = V diag(lambda) V^T serves every frequency, and only frequencies with Re z_c < 0 can bind.
    """
    a0 = (spring * (1.0 - Ge)).real
    ak = (spring * Ge).real / kact
    lam, V = np.linalg.eigh(0.5 * (k + k.T))
    p = a0[:, None] + ak[:, None] * lam[None, :]  # eigenvalues of Herm Z_k, (n, 3)
    positive = np.all(p > 0.0, axis=1)
    binding = positive & (zc.real < 0.0)
    if not np.any(binding):
        return PassivityLimit(math.inf, math.nan, bool(np.all(positive)))
    r = p[binding] ** -0.5
    rotated = V.T @ (0.5 * (c + c.T)) @ V
    worst = -zc.real[binding] * np.linalg.eigvalsh(r[:, :, None] * rotated[None] * r[:, None, :])[:, -1]
    i = int(np.argmax(worst))
    scale = 1.0 / float(worst[i]) if worst[i] > 1e-300 else math.inf
    return PassivityLimit(scale, float(frequencies_hz[binding][i]), bool(np.all(positive)))


def limb_damping_limits(k_diagonal: Sequence[float], limbs: LimbParameters, *, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                        sample_period: float = DEFAULT_SAMPLE_PERIOD, loop_delay: float = DEFAULT_LOOP_DELAY,
                        frequencies_hz: np.ndarray = FREQUENCIES_HZ) -> tuple[np.ndarray, np.ndarray]:
    """Per limb: the largest joint damping c_ii keeping that limb alone passive, and the frequency [Hz].

    The single-limb case of passivity_limit (k = k_ii, c = c_ii): c_max = min over w of
    Re Z_k(jw) / (-Re Z_c(jw)) where the damping term's real part is negative (above the servo's 24 Hz
    the servo and filter lag more than 90 degrees and velocity feedback pushes instead of resists).
    """
    spring, Ge, zc = _frequency_terms(limbs, frequencies_hz, cutoff_hz, sample_period, loop_delay)
    kact = np.asarray(limbs.spring_stiffness, dtype=float)
    k = np.asarray(k_diagonal, dtype=float)
    p = (spring * ((1.0 - Ge)[:, None] + Ge[:, None] * (k / kact)[None, :])).real  # Re Z_k,ii (n, 3)
    n = zc.real
    bad = n < 0.0
    ratio = np.where(bad, p / np.where(bad, -n, 1.0), np.inf)
    j = np.argmin(ratio, axis=0)
    limits = np.maximum(ratio[j, np.arange(3)], 0.0)
    where = np.where(np.isfinite(limits), frequencies_hz[j], math.nan)
    return limits, where


# ---- the request check -----------------------------------------------------------------------------
@dataclass(frozen=True)
class DampingCheck:
    """Verdict on a requested Cartesian damping: ok, why not, c when computed, the largest scale of D."""

    ok: bool
    reason: str
    joint_damping: np.ndarray | None = None
    max_scale: float = math.inf
    notes: tuple[str, ...] = field(default=())

    def __bool__(self) -> bool:
        return self.ok


def _fmt(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.4g}" for v in values) + ")"


def _check_values(D: Any, symmetry_tolerance: float) -> tuple[np.ndarray | None, str]:
    """D as a symmetric 3x3 array, or the reason it is not one (finite, symmetric, PSD)."""
    D, reason = matrix_values(D, "D")
    if D is None:
        return None, reason
    for i, j in zip(*np.nonzero(~np.isfinite(D)), strict=True):
        return None, f"D[{i}][{j}] = {D[i, j]} is not finite; give a finite damping"
    for i, j in zip(*np.nonzero(np.abs(D) > MAX_DAMPING), strict=True):
        return None, (f"D[{i}][{j}] = {D[i, j]:.4g} is beyond any damping a limb can deliver (|D_ij| <= {MAX_DAMPING:g} "
                      "SI is checked; the passive limit is tens of N s/m)")
    asymmetry = first_asymmetry(D.tolist(), symmetry_tolerance)
    if asymmetry is not None:
        i, j, _ = asymmetry
        return None, (
            f"D[{i}][{j}]={D[i, j]:.6g} differs from D[{j}][{i}]={D[j, i]:.6g}; a damping matrix must be "
            f"symmetric, give equal {AXES[i]}-{AXES[j]} coupling terms"
        )
    given = D
    D = 0.5 * D + 0.5 * D.T
    size = float(np.abs(D).max())
    try:  # normalised: entries near the float limit would overflow inside the eigen-solver
        w, V = np.linalg.eigh(D / size) if size > 0.0 else (np.zeros(3), np.eye(3))
    except np.linalg.LinAlgError:
        return None, f"D = {given.ravel().tolist()} has no eigen-decomposition; give a damping of sensible size"
    w = w * size
    if w[0] < -1e-9 * max(abs(w[-1]), 1e-12):
        return None, (
            f"D is not positive semi-definite: eigenvalue {w[0]:.4g} along {_fmt(V[:, 0])} (x, y, theta) "
            "would push the arm along its own velocity; reduce the coupling terms"
        )
    return D, ""


def _saturation_scale(c: np.ndarray, k: np.ndarray, config: ArmConfig, r0: np.ndarray, B: np.ndarray,
                      envelope: np.ndarray, speed: float, acceleration: float) -> tuple[float, str]:
    """Largest scale of c keeping stroke and actuator speed within limits over the envelopes, and why."""
    limbs = config.limbs
    kact = np.asarray(limbs.spring_stiffness, dtype=float)
    reach_k = np.abs((np.eye(3) - k / kact[:, None]) @ B.T) @ envelope  # eq 47 for K (as check_stiffness_request)
    row = np.abs(c).sum(axis=1) / kact  # actuator offset per unit limb speed: r gains -c l' / K_act
    room = np.minimum(limbs.stroke_max - r0 - reach_k, r0 - reach_k - limbs.stroke_min)
    speed_k = speed * np.abs(np.eye(3) - k / kact[:, None]).sum(axis=1)  # r' of the stiffness law alone
    headroom = limbs.max_speed - speed_k
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        stroke_scale = np.where(row > 0.0, np.maximum(room, 0.0) / (row * speed), np.inf)
        speed_scale = np.where(row > 0.0, np.maximum(headroom, 0.0) / (row * acceleration), np.inf)
    i, j = int(np.argmin(stroke_scale)), int(np.argmin(speed_scale))
    if stroke_scale[i] <= speed_scale[j]:
        return float(stroke_scale[i]), (
            f"limb {i + 1}'s actuator would need {row[i] * speed * 1e3:.3g} mm for the damping force at limb speed "
            f"{speed:g} m/s beside {reach_k[i] * 1e3:.3g} mm for K over the envelope, beyond its stroke "
            f"[{limbs.stroke_min:.4g}, {limbs.stroke_max:.4g}] m"
        )
    return float(speed_scale[j]), (
        f"limb {j + 1}'s actuator would need {row[j] * acceleration:.3g} m/s for the damping force at limb "
        f"acceleration {acceleration:g} m/s^2 beside {speed_k[j]:.3g} m/s for K at {speed:g} m/s, beyond "
        f"max_speed {limbs.max_speed:g} m/s"
    )


def check_damping_request(
    D: Any,
    config: ArmConfig,
    K: Any,
    pose: Sequence[float] | np.ndarray | None = None,
    *,
    envelope: Sequence[float] = DEFAULT_ENVELOPE,
    preload: Sequence[float] | np.ndarray | None = None,
    symmetry_tolerance: float = DEFAULT_SYMMETRY_TOLERANCE,
    speed_envelope: float = DEFAULT_SPEED_ENVELOPE,
    acceleration_envelope: float = DEFAULT_ACCELERATION_ENVELOPE,
    cutoff_hz: float = DEFAULT_CUTOFF_HZ,
    sample_period: float = DEFAULT_SAMPLE_PERIOD,
    loop_delay: float = DEFAULT_LOOP_DELAY,
) -> DampingCheck:
    """Can the arm add Cartesian damping D (SI) beside the accepted stiffness K about pose (default home)?

    Checks, in order: 9 finite values; symmetric (as K); positive semi-definite; per limb, the joint
    damping c_ii = (B^-1 D B^-T)_ii within the single-limb passivity limit (limb_damping_limits); the
    whole c within the multi-limb passivity limit (passivity_limit), skipped with a note where K alone
    is already not passive; stroke and actuator speed over the stiffness envelope and the speed /
    acceleration envelopes. A refusal names the limit and the largest scale of D that would pass.
    K must already be accepted by stiffness.check_stiffness_request.
    """
    D, reason = _check_values(D, symmetry_tolerance)
    if D is None:
        return DampingCheck(False, reason)
    if not np.any(D):
        return DampingCheck(True, "", np.zeros((3, 3)))
    geometry, limbs = config.geometry, config.limbs
    x = geometry.home_pose if pose is None else np.asarray(pose, dtype=float)
    B = force_transmission_matrix(geometry, x)
    k, c = joint_stiffness(B, _matrix(K, "K")), joint_damping(B, D)
    options = dict(cutoff_hz=cutoff_hz, sample_period=sample_period, loop_delay=loop_delay)
    limits, where = limb_damping_limits(np.diag(k), limbs, **options)
    limit = passivity_limit(c, k, limbs, **options)
    notes: list[str] = []
    if not limit.stiffness_passive:
        notes.append("K alone is not passive in every direction (k > K_act in some limb combination): D was "
                     "checked per limb and where K is passive only")
    saturation, why = _saturation_scale(c, k, config, _actuator_home(config, x, preload), B,
                                        np.asarray(envelope, dtype=float), speed_envelope, acceleration_envelope)
    ratio = np.diag(c) / limits
    i = int(np.argmax(ratio))
    limb_scale = 1.0 / float(ratio[i]) if ratio[i] > 1e-300 else math.inf
    scale = min(limb_scale, limit.scale, saturation)
    if scale >= 1.0:
        return DampingCheck(True, "", c, scale, tuple(notes))
    if saturation == scale:
        return DampingCheck(False, f"{why}; {scale_advice('D', scale)}", c, scale, tuple(notes))
    servo_hz = math.sqrt(limbs.servo_stiffness / limbs.servo_mass) / (2.0 * math.pi)
    filters = f"the {servo_hz:.3g} Hz servo and the {cutoff_hz:g} Hz velocity filter"
    if ratio[i] > 1.0:
        reason = (f"limb {i + 1} would need joint damping c{i + 1}{i + 1} = {c[i, i]:.4g} N s/m, above the "
                  f"{limits[i]:.4g} N s/m {filters} can deliver passively (the limb would push back at "
                  f"{where[i]:.3g} Hz)")
    else:
        reason = (f"the joint damping c = B^-1 D B^-T, with its coupling terms, makes the limbs push back together "
                  f"at {limit.frequency_hz:.3g} Hz: more than {filters} can deliver passively")
    return DampingCheck(False, f"{reason}; {scale_advice('D', scale)}", c, scale, tuple(notes))


def check_damping_values(D: Any, symmetry_tolerance: float = DEFAULT_SYMMETRY_TOLERANCE) -> str:
    """Why D is not a damping matrix at all (shape, finite, size, symmetric, PSD), or "" when it is one."""
    return _check_values(D, symmetry_tolerance)[1]


def _actuator_home(config: ArmConfig, pose: np.ndarray, preload: Sequence[float] | np.ndarray | None) -> np.ndarray:
    """Actuator positions r_o at pose with the joint preload (eq 47 at l = l_o) [m]."""
    r0 = inverse_kinematics(config.geometry, pose) - config.limbs.free_length
    if preload is not None:
        r0 = r0 + np.asarray(preload, dtype=float) / np.asarray(config.limbs.spring_stiffness, dtype=float)
    return r0
