"""Controller core, the update path: every refusal names the real reason and leaves the state
bit-identical; nothing a caller sends raises; an accepted home pose gives the loop its lengths.

Poses are checked against limb lengths worked out here by hand from the square arm's pivots
(Sugar & Kumar 2002, Fig. 4 and eq 3–5), not by the kinematics the core runs.
"""

import dataclasses
import math

import numpy as np
import pytest

from compliant_arm_control import update_checks
from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore

CONFIG = ArmConfig.default()
SIDE = 0.508  # the square arm: G1 = G2 = (a, 0), G3 = (0, 0); moving pivots (+-a/2, 0) about the reference point
D = [float(v) for v in CONFIG.limbs.free_length]


def _ns(t: float) -> int:
    return round(t * 1e9)


def lengths_by_hand(x: float, y: float, theta: float) -> list[float]:
    """l_i = |c + R(theta) p_i - G_i| for the square arm, written out."""
    c, s = math.cos(theta), math.sin(theta)
    p1 = (x + c * SIDE / 2, y + s * SIDE / 2)  # P1: limb 1
    p2 = (x - c * SIDE / 2, y - s * SIDE / 2)  # P2: limbs 2 and 3
    return [math.hypot(p1[0] - SIDE, p1[1]), math.hypot(p2[0] - SIDE, p2[1]), math.hypot(p2[0], p2[1])]


HOME_LENGTHS = lengths_by_hand(0.254, 0.508, 0.0)


def running_core(**params) -> StiffnessControllerCore:
    """A core fed 50 limb states 1 ms apart, a little off home (so its setpoints depend on K and home)."""
    core = StiffnessControllerCore(CONFIG, params)
    feed(core, 0, 50)
    return core


def feed(core, first: int, count: int, forces=(0.0, 0.0, 0.0)):
    l = lengths_by_hand(0.256, 0.507, 0.01)
    return [core.step(l, list(forces), _ns(n * 1e-3), n * 1e-3) for n in range(first, first + count)]


def state(core, t: float = 1.0) -> str:
    """Everything a user can read back, exactly (repr keeps every bit of a float, and NaN equal)."""
    return repr((core.params, core.snapshot(t)))


# (what happened before, the refused update, words the reason must contain)
REFUSED_HOMES = [
    ({"mode": "passive"}, [0.0, 0.0, 0.0], ["[0, 0, 0]", "singular", "parallel"]),
    ({"joint_stiffness": [1.0, 2.0]}, [0.0, 0.0, 0.0], ["[0, 0, 0]", "singular"]),
    ({}, [10.0, 10.0, 0.0], ["[10, 10, 0]", "limb 1", "stroke [-0.05, 0.05] m", "between 0.458 and 0.558 m"]),
    ({}, [0.254, 0.508, 3.0], ["[0.254, 0.508, 3]", "stroke", "another assembly branch"]),
    ({"mode": "single_limb"}, [0.254, -0.508, 0.0], ["another assembly branch", "[0.254, 0.508, 0]"]),
]


@pytest.mark.parametrize("before, home, words", REFUSED_HOMES,
                         ids=["after_passive", "after_refused_joint_stiffness", "far", "turned", "mirrored"])
def test_an_impossible_home_pose_is_refused_with_its_real_reason_and_changes_nothing(before, home, words):
    core, twin = running_core(), running_core()
    for c in (core, twin):
        c.request_update(before, 0.05)
    kept = state(core)
    result = core.request_update({"home_pose": home}, 0.05)
    assert not result.successful and not result.internal_error
    for word in words:
        assert word in result.reason, result.reason
    assert "K_act" not in result.reason  # not the misleading "limb would need joint stiffness"
    assert state(core) == kept
    # ... and the loop goes on exactly as in a core that never saw the refused update
    assert repr(feed(core, 50, 30)) == repr(feed(twin, 50, 30))


def test_a_singular_home_within_the_stroke_is_refused_as_singular():
    """With a 2 m stroke the stroke says nothing: P2 at (0.1, 0.5) and the moving link pointing at
    G1, so limb 1 lies along the link and the three limb lines meet at P2 (eq 21): det B = 0."""
    wide = dataclasses.replace(CONFIG, limbs=dataclasses.replace(CONFIG.limbs, stroke_min=-1.0, stroke_max=1.0))
    theta = math.atan2(0.0 - 0.5, SIDE - 0.1)
    pose = [0.1 + math.cos(theta) * SIDE / 2, 0.5 + math.sin(theta) * SIDE / 2, theta]
    core = StiffnessControllerCore(wide, {})
    kept = state(core)
    result = core.request_update({"home_pose": pose}, 0.0)
    assert not result.successful and "singular pose" in result.reason and "meet" in result.reason, result.reason
    assert "stroke" not in result.reason
    assert state(core) == kept


def test_an_accepted_home_pose_is_where_the_stiffness_pulls():
    """At the new home's limb lengths with no load, eq 47 gives r = l_o - d (any K)."""
    home = [0.258, 0.505, 0.02]
    l_o = lengths_by_hand(*home)
    K1 = np.diag([175.0, 350.0, 22.6]).ravel().tolist()  # Sugar & Kumar 2002, Table 1 experiment 1 (SI)
    for mode in ("cartesian_stiffness", "force", "single_limb"):
        core = running_core(mode=mode, stiffness_ramp_time=0.0, cartesian_stiffness=K1)
        assert core.request_update({"home_pose": home}, 0.05).successful
        out = [core.step(l_o, [0.0] * 3, _ns(0.05 + n * 1e-3), 0.05 + n * 1e-3) for n in range(100)][-1]
        np.testing.assert_allclose(out.setpoints, np.subtract(l_o, D), rtol=0, atol=1e-12, err_msg=mode)


def test_no_exception_leaves_the_update_path_and_a_bug_is_a_refusal_that_restores_the_state(monkeypatch):
    core = running_core()
    kept = state(core)

    def broken(*_args):
        # half-applied on purpose, then failing: the guard must restore what was there
        core._mode = "passive"
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(core, "_commit", broken)
    result = core.request_update({"cartesian_stiffness": np.diag([175.0, 350.0, 22.6]).ravel().tolist()}, 0.05)
    assert not result.successful
    assert result.internal_error == "LinAlgError: Singular matrix"
    assert "cartesian_stiffness" in result.reason and "bug" in result.reason and "Nothing was changed" in result.reason
    monkeypatch.undo()
    assert state(core) == kept


@pytest.mark.parametrize("name, value, words", [
    ("cartesian_stiffness", [1e308] * 9, "maximum"),
    ("cartesian_stiffness", ["a"] * 9, "not a finite number"),
    ("cartesian_stiffness", b"123456789", "list of 9 numbers"),
    ("cartesian_stiffness", {"a": 1}, "list of 9 numbers"),
    ("home_pose", [10**400, 0, 0], "not a finite number"),
    ("preload_wrench", np.array([1.0, math.inf, 0.0]), "not a finite number"),
    ("stiffness_ramp_time", np.float32(31.0), "maximum"),
    ("mode", None, "string"),
    ("mode", "", "one of"),
])
def test_hostile_values_are_refused_by_name(name, value, words):
    core = running_core()
    kept = state(core)
    result = core.request_update({name: value}, 0.05)
    assert not result.successful and not result.internal_error and words in result.reason, result.reason
    assert state(core) == kept


def test_plain_value_never_raises_and_keeps_what_it_cannot_convert():
    assert update_checks.plain_value(np.array([1, 2.5])) == [1.0, 2.5]
    assert update_checks.plain_value([True, 1]) == [True, 1.0]  # a bool is not a number here
    assert update_checks.plain_value(np.float64(2.0)) == 2.0
    assert update_checks.plain_value([10**400]) == [10**400]
    assert update_checks.plain_value(np.array(3.0)) == 3.0


def _scale_limit(reason: str) -> float:
    import re

    found = re.search(r"Scale K by at most ([0-9.e+-]+) ", reason)
    assert found, reason
    return float(found.group(1))


TOO_STIFF = {
    "table1_exp2_x3": 3.0 * np.array([[525.0, 175.0, 22.2], [175.0, 1751.0, 111.0], [22.2, 111.0, 113.0]]),
    "table1_exp1_x8": 8.0 * np.diag([175.0, 350.0, 22.6]),
    "motors_still_x1.5": 1.5 * np.reshape(StiffnessControllerCore(CONFIG).params["cartesian_stiffness"], (3, 3)),
}


@pytest.mark.parametrize("K", TOO_STIFF.values(), ids=TOO_STIFF.keys())
def test_scale_k_by_at_most_x_is_true(K):
    """The refusal's X: X K is accepted, 1.01 X K refused (both at the pose the arm is at)."""
    core = running_core()
    refused = core.request_update({"cartesian_stiffness": K.ravel().tolist()}, 0.05)
    assert not refused.successful
    x = _scale_limit(refused.reason)
    assert 0.0 < x < 1.0
    assert core.request_update({"cartesian_stiffness": (1.01 * x * K).ravel().tolist()}, 0.05).successful is False
    accepted = core.request_update({"cartesian_stiffness": (x * K).ravel().tolist()}, 0.05)
    assert accepted.successful, accepted.reason
