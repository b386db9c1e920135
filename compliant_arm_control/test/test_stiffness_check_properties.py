"""The plain-float stiffness check (what the controller thread runs per update) against its numpy
formulation: the same verdict, the same reason to the character, the same notes and the same joint
stiffness, on random K, poses, equilibria, envelopes and preloads; and the closed-form eigenvalues it
relies on against numpy.linalg.

The oracle below is check_stiffness_request as it was before the check moved to plain floats (3x3
arrays, numpy.linalg), with two changes made to both: the stroke envelope is taken about `home_pose`
(the X_o that K acts about, Sugar & Kumar 2002, eq 47) with B and k there; and the limb a reason names
is the first of those equally (but for rounding) at fault (first_of_equals).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import default_parameters
from compliant_arm_control.kinematics import ForwardKinematics, KinematicsError, inverse_kinematics
from compliant_arm_control.matrix3 import symmetric_eigenvalues
from compliant_arm_control.stiffness import (
    AXES,
    DEFAULT_ENVELOPE,
    DEFAULT_SYMMETRY_TOLERANCE,
    JOINT_STIFFNESS_MARGIN,
    StiffnessCheck,
    _fmt,
    _vector,
    check_stiffness_request,
    first_of_equals,
    joint_stiffness,
)
from compliant_arm_control.transmission import (
    DEFAULT_MAX_CONDITION,
    check_singularity,
    force_transmission_matrix,
)

CONFIG = ArmConfig.default()
HOME = [float(v) for v in CONFIG.geometry.home_pose]
PASSIVE = np.reshape(default_parameters(CONFIG)["cartesian_stiffness"], (3, 3))
FK = ForwardKinematics(CONFIG.geometry)


# ---- the oracle: the numpy formulation ------------------------------------------------------------
def reference_check_stiffness_request(
    K: Any,
    config: ArmConfig,
    pose: Sequence[float] | np.ndarray | None = None,
    *,
    home_pose: Sequence[float] | np.ndarray | None = None,
    envelope: Sequence[float] = DEFAULT_ENVELOPE,
    preload: Sequence[float] | np.ndarray | None = None,
    symmetry_tolerance: float = DEFAULT_SYMMETRY_TOLERANCE,
    max_condition: float = DEFAULT_MAX_CONDITION,
    require_passive: bool = False,
    kinematics: ForwardKinematics | None = None,
) -> StiffnessCheck:
    """Can the arm hold Cartesian stiffness K (SI) about pose (default home)? Reasons are actionable.

    Checks: 9 finite values; symmetric within symmetry_tolerance (relative to sqrt(K_ii K_jj));
    positive definite; pose not singular; each limb's joint stiffness k_ii <= K_act_i (a limb can only
    obtain force-deflection slopes below its spring's, Sugar & Kumar 2002, sec 3.1); and the
    actuator motion Delta r = (I - K_act^-1 k) B^T Delta X for every Delta X in the box +-envelope
    [m, m, rad] (plus the preload offset, limb forces `preload` [N]) stays within the stroke.
    Eigenvalues of K_act^-1/2 k K_act^-1/2 above 1 mean the arm is not passive in every direction;
    the paper's Table 1 experiments 2 and 3 are like that, so it is only a note unless require_passive.
    `kinematics` (a ForwardKinematics of config.geometry) computes B and the limb lengths in plain
    floats: the controller validates every parameter update in its control thread.
    """
    # Sugar & Kumar 2002, eq 34 and eq 47
    try:
        values = np.asarray(K, dtype=float)
    except (TypeError, ValueError):
        values = None
    if values is None or values.size != 9 or values.shape not in ((9,), (3, 3)):
        shape = "not numeric" if values is None else f"shape {values.shape}"
        return StiffnessCheck(False, f"K must be 9 numbers (row-major 3x3, SI) or a 3x3 matrix; got {shape}")
    rows = values.reshape(3, 3).tolist()  # plain floats: element checks without numpy scalars
    for i in range(3):
        for j in range(3):
            if not math.isfinite(rows[i][j]):
                return StiffnessCheck(False, f"K[{i}][{j}] = {rows[i][j]} is not finite; give a finite stiffness")
    for i in range(3):
        for j in range(i + 1, 3):
            kij, kji = rows[i][j], rows[j][i]
            scale = max(math.sqrt(abs(rows[i][i] * rows[j][j])), abs(kij), abs(kji), 1e-12)
            if abs(kij - kji) > symmetry_tolerance * scale:
                return StiffnessCheck(
                    False,
                    f"K[{i}][{j}]={kij:.6g} differs from K[{j}][{i}]={kji:.6g} by more than "
                    f"{symmetry_tolerance:.3g} x {scale:.4g}; a stiffness matrix must be symmetric, give equal "
                    f"{AXES[i]}-{AXES[j]} coupling terms",
                )
    for i in range(3):
        if rows[i][i] <= 0.0:
            return StiffnessCheck(
                False, f"K[{i}][{i}] = {rows[i][i]:.6g} must be > 0: the arm must resist motion along {AXES[i]}"
            )
    K = values.reshape(3, 3)
    K = 0.5 * (K + K.T)
    eigenvalues, eigenvectors = np.linalg.eigh(K)
    if eigenvalues[0] <= 0.0:
        return StiffnessCheck(
            False,
            f"K is not positive definite: it has eigenvalue {eigenvalues[0]:.4g} along direction "
            f"{_fmt(eigenvectors[:, 0])} (x, y, theta); reduce the coupling terms so that every "
            "displacement is resisted",
        )
    geometry, limbs = config.geometry, config.limbs
    x = geometry.home_pose if pose is None else np.asarray(pose, dtype=float)
    try:
        B = _transmission(geometry, x, kinematics)
        check_singularity(B, max_condition)
        k = joint_stiffness(B, K)
    except (KinematicsError, np.linalg.LinAlgError) as exc:
        return StiffnessCheck(False, f"cannot control stiffness at pose {_fmt(x)}: {exc}")
    if not np.all(np.isfinite(k)):
        return StiffnessCheck(False, f"cannot control stiffness at pose {_fmt(x)}: B is singular there (k is not finite)")
    kact = limbs.spring_stiffness
    env = np.asarray(envelope, dtype=float)
    if env.shape != (3,) or not all(math.isfinite(v) and v >= 0.0 for v in env.tolist()):
        raise ValueError(f"envelope must be 3 non-negative numbers (m, m, rad), got {envelope!r}")
    x_o = x if home_pose is None else np.asarray(home_pose, dtype=float)
    try:  # the envelope about X_o, with B and k there (eq 47: K acts about l_o)
        B_o = _transmission(geometry, x_o, kinematics)
        check_singularity(B_o, max_condition)
        k_o = joint_stiffness(B_o, K)
    except (KinematicsError, np.linalg.LinAlgError) as exc:
        return StiffnessCheck(False, f"cannot control stiffness at pose {_fmt(x_o)}: {exc}")
    if not np.all(np.isfinite(k_o)):
        return StiffnessCheck(False, f"cannot control stiffness at pose {_fmt(x_o)}: B is singular there (k is not finite)")
    if kinematics is not None and x_o.shape == (3,):
        l0 = np.array(kinematics.lengths(*x_o.tolist()))
    else:
        l0 = inverse_kinematics(geometry, x_o)
    r0 = l0 - limbs.free_length  # eq 47 at l = l_o
    if preload is not None:
        r0 = r0 + _vector(preload, "preload") / kact
    diag = np.diag(k)
    ratio = (diag / kact).tolist()
    worst = max(ratio)
    if worst > 1.0 + JOINT_STIFFNESS_MARGIN:
        return StiffnessCheck(False, _too_stiff_reason(K, k, B, k_o, B_o, kact, ratio, r0, env, limbs), k)
    notes: list[str] = []
    root = np.sqrt(kact)
    scaled = k / root[:, None] / root[None, :]
    top = float(np.linalg.eigvalsh(0.5 * (scaled + scaled.T))[-1])
    if top > 1.0 + 1e-9:
        message = (
            f"k exceeds K_act in some combination of limb motions (largest eigenvalue of "
            f"K_act^-1/2 k K_act^-1/2 is {top:.3g} > 1): the actuators push back there and the arm is not "
            "passive in every direction"
        )
        if require_passive:
            return StiffnessCheck(False, message + "; lower the stiffness or its coupling terms", k)
        notes.append(message)
    beyond = _stroke_excess(k_o, B_o, kact, r0, env, limbs)
    if beyond is not None:
        i, low, high, fraction = beyond
        return StiffnessCheck(
            False,
            f"limb {i + 1}'s actuator would have to move over [{low:.4g}, {high:.4g}] m to hold K across "
            f"+-{_fmt(env)} (m, m, rad), beyond its stroke [{limbs.stroke_min:.4g}, {limbs.stroke_max:.4g}] m; "
            f"request a stiffness closer to the motors-still one or limit motion to {fraction:.0%} of that "
            "envelope",
            k,
            tuple(notes),
        )
    return StiffnessCheck(True, "", k, tuple(notes))


def _floor_significant(value: float, digits: int = 3) -> float:
    """`value` > 0 rounded down to `digits` significant digits (a bound stated to a user stays true)."""
    scale = 10.0 ** (digits - 1 - math.floor(math.log10(value)))
    return math.floor(value * scale) / scale


def _too_stiff_reason(K, k, B, k_o, B_o, kact, ratio, r0, env, limbs) -> str:
    """Why K needs a limb stiffer than its spring, and the largest multiple of K that would do."""
    worst = max(ratio)
    i = first_of_equals(ratio, worst)
    factor = _floor_significant((1.0 + JOINT_STIFFNESS_MARGIN) / worst)
    reason = (
        f"limb {i + 1} would need joint stiffness k{i + 1}{i + 1} = {k[i, i]:.6g} N/m, more than its spring "
        f"K_act = {kact[i]:.6g} N/m (+{JOINT_STIFFNESS_MARGIN:.1%}); a series-elastic limb can only soften its spring. "
    )
    motors_still = _fmt(np.diag(B @ np.diag(kact) @ B.T))
    if _stroke_excess(factor * k_o, B_o, kact, r0, env, limbs) is None:
        return reason + (f"Scale K by at most {factor:.3g} or move it toward the motors-still stiffness diag "
                         f"{motors_still} (SI)")
    return reason + (f"Scaled by {factor:.3g} it would need more stroke than the actuators have over the envelope; "
                     f"move it toward the motors-still stiffness diag {motors_still} (SI)")


def _stroke_excess(k, B, kact, r0, env, limbs):
    """(limb, low, high, usable fraction of env) of the first limb whose actuator would leave its stroke
    holding joint stiffness k over +-env about r0, or None."""
    motion = (np.eye(3) - k / kact[:, None]) @ B.T  # Delta r = (I - K_act^-1 k) B^T Delta X (eq 47)
    reach = np.abs(motion) @ env
    low, high = r0 - reach, r0 + reach
    bad = (low < limbs.stroke_min - 1e-12) | (high > limbs.stroke_max + 1e-12)
    if not bad.any():
        return None
    room = np.minimum(limbs.stroke_max - r0, r0 - limbs.stroke_min)
    with np.errstate(divide="ignore", invalid="ignore"):
        shrink = np.where(reach > 0.0, room / reach, np.inf)
    i = first_of_equals(shrink.tolist(), float(np.min(shrink)))
    return i, float(low[i]), float(high[i]), max(float(shrink[i]), 0.0)


def _transmission(geometry, pose: np.ndarray, kinematics: ForwardKinematics | None) -> np.ndarray:
    """B at pose: plain-float rows from `kinematics` when given (KinematicsError either way)."""
    if kinematics is None or pose.shape != (3,):
        return force_transmission_matrix(geometry, pose)
    try:
        return np.array(kinematics.transmission_rows(*pose.tolist()))
    except ZeroDivisionError:  # a limb of zero length: let the array path say which
        return force_transmission_matrix(geometry, pose)


# ---- the comparison ---------------------------------------------------------------------------------
unit = st.floats(-1.0, 1.0)


@st.composite
def stiffness_requests(draw):
    """K near what users send: a multiple of the motors-still K (around the springs' limit), a diagonal or
    coupled K over the arm's range (some not positive definite), now and then a little asymmetric."""
    kind = draw(st.sampled_from(["passive", "diagonal", "coupled"]))
    if kind == "passive":
        K = draw(st.floats(0.02, 1.6)) * PASSIVE
    else:
        diag = [10.0 ** draw(st.floats(0.5, 4.0)), 10.0 ** draw(st.floats(0.5, 4.5)), 10.0 ** draw(st.floats(-1.0, 3.0))]
        K = np.diag(diag)
        if kind == "coupled":
            for i, j in ((0, 1), (0, 2), (1, 2)):
                K[i, j] = K[j, i] = draw(st.floats(-1.1, 1.1)) * math.sqrt(diag[i] * diag[j])
    if draw(st.integers(0, 9)) == 0:
        K = K.copy()
        K[0, 1] *= 1.0 + draw(st.floats(-1e-5, 1e-5))
    return K.tolist() if draw(st.booleans()) else K.ravel()


def near_home(draw, size: float, turn: float) -> list[float]:
    return [HOME[0] + size * draw(unit), HOME[1] + size * draw(unit), HOME[2] + turn * draw(unit)]


@st.composite
def situations(draw):
    pose = None if draw(st.integers(0, 3)) == 0 else near_home(
        draw, draw(st.sampled_from([1e-4, 0.01, 0.06])), draw(st.sampled_from([1e-3, 0.05, 0.4])))
    home = None if draw(st.booleans()) else near_home(draw, 0.01, 0.05)
    options = {
        "envelope": draw(st.sampled_from([(0.01, 0.01, 0.05), (0.0, 0.0, 0.0), (0.04, 0.04, 0.1)]))
        if draw(st.booleans()) else (draw(st.floats(0, 0.05)), draw(st.floats(0, 0.05)), draw(st.floats(0, 0.3))),
        "preload": None if draw(st.booleans()) else [60.0 * draw(unit) for _ in range(3)],
        "require_passive": draw(st.booleans()),
        "max_condition": draw(st.sampled_from([math.inf, 100.0, 12.0])),
        "kinematics": FK if draw(st.booleans()) else None,
    }
    return pose, home, options


@settings(max_examples=600, deadline=None)
@given(stiffness_requests(), situations())
def test_the_plain_float_check_says_exactly_what_the_numpy_formulation_says(K, situation):
    pose, home, options = situation
    fast = check_stiffness_request(K, CONFIG, pose, home_pose=home, **options)
    oracle = reference_check_stiffness_request(K, CONFIG, pose, home_pose=home, **options)
    assert (fast.ok, fast.reason, fast.notes) == (oracle.ok, oracle.reason, oracle.notes)
    if oracle.joint_stiffness is None:
        assert fast.joint_stiffness is None
    else:
        k = oracle.joint_stiffness
        np.testing.assert_allclose(fast.joint_stiffness, k, rtol=1e-9, atol=1e-9 * np.abs(k).max())


def test_the_cases_the_random_ones_must_reach_are_reached():
    """The comparison above means something only if it sees each outcome: check them by hand once."""
    outcomes = {
        "accepted": check_stiffness_request(0.5 * PASSIVE, CONFIG).ok,
        "too stiff": "Scale K by at most" in check_stiffness_request(1.5 * PASSIVE, CONFIG).reason,
        "stroke": "beyond its stroke" in check_stiffness_request(0.03 * PASSIVE, CONFIG, envelope=(0.04, 0.04, 0.1)).reason,
        "not definite": "not positive definite" in check_stiffness_request(
            [[500.0, 600.0, 0.0], [600.0, 500.0, 0.0], [0.0, 0.0, 50.0]], CONFIG).reason,
    }
    assert all(outcomes.values()), outcomes


symmetric_entries = st.floats(-1e6, 1e6, allow_subnormal=False)


@settings(max_examples=500, deadline=None)
@given(st.lists(symmetric_entries, min_size=6, max_size=6), st.integers(0, 3), st.floats(-16, -1))
def test_closed_form_eigenvalues_are_numpys_within_the_bound_they_state(entries, degenerate, gap):
    a00, a01, a02, a11, a12, a22 = entries
    A = np.array([[a00, a01, a02], [a01, a11, a12], [a02, a12, a22]])
    if degenerate:  # a nearly double (or triple) eigenvalue, where the closed form is least accurate
        w, V = np.linalg.eigh(A)
        assume(np.all(np.isfinite(w)))
        w[:degenerate] = w[0] * (1.0 + 10.0**gap * np.arange(degenerate))
        A = (V * w) @ V.T
        A = 0.5 * (A + A.T)
    values, bound = symmetric_eigenvalues(A.tolist())
    assert np.all(np.abs(np.array(values) - np.linalg.eigvalsh(A)) <= bound + 1e-300)
    assert list(values) == sorted(values)
