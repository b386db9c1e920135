"""The controller core's streamed targets: validation like the parameters, ramps at the configured rates."""

import math

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, joint_preload
from compliant_arm_control.kinematics import inverse_kinematics

CONFIG = ArmConfig.default()
HOME = tuple(float(v) for v in CONFIG.geometry.home_pose)
HOME_LENGTHS = tuple(float(v) for v in inverse_kinematics(CONFIG.geometry, HOME))
IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _quaternion_z(theta):
    return (0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0))


def _run(core, t0, seconds, dt=1e-3):
    """Step the core at 1 kHz with the arm held at home (zero forces); return the end time."""
    n = int(round(seconds / dt))
    for i in range(1, n + 1):
        core.step(HOME_LENGTHS, (0.0, 0.0, 0.0), int((t0 + i * dt) * 1e9), t0 + i * dt)
    return t0 + n * dt


@pytest.fixture
def core():
    c = StiffnessControllerCore(CONFIG)
    _run(c, 0.0, 0.01)
    return c


def test_target_pose_moves_the_equilibrium_at_max_target_speed(core):
    target = (HOME[0] + 0.01, HOME[1] - 0.005, 0.02)  # 11.18 mm: 0.2236 s at 0.05 m/s; 0.04 s at 0.5 rad/s
    assert core.request_target_pose("arm_base", (target[0], target[1], 0.0), _quaternion_z(0.02), 1).successful
    t = _run(core, 0.01, 0.001)  # the first cycle starts the ramp's clock
    t = _run(core, t, 0.1)
    x = np.array(core.stream_status()["equilibrium_pose"])
    moved = np.hypot(*(x[:2] - HOME[:2]))
    assert moved == pytest.approx(0.05 * 0.1, rel=1e-6)
    assert x[2] == pytest.approx(0.02)
    _run(core, t, 0.2)
    assert core.stream_status()["equilibrium_pose"] == pytest.approx(list(target), abs=1e-12)
    # l_o of eq 47 is the inverse kinematics of the target
    assert core._home_lengths == pytest.approx(inverse_kinematics(CONFIG.geometry, target), abs=1e-12)
    assert core.streams["target_pose"].accepted == 1 and core.streams["target_pose"].refused == 0


@pytest.mark.parametrize("frame, position, orientation, words", [
    ("world", (0.26, 0.5, 0.0), IDENTITY, "frame_id 'world'"),
    ("arm_base", (5.0, 0.5, 0.0), IDENTITY, "outside its stroke"),
    ("arm_base", (0.254, 0.57, 0.0), IDENTITY, "stroke"),
    ("arm_base", (0.254, math.nan, 0.0), IDENTITY, "finite"),
    ("arm_base", (0.254, 0.5, 0.0), (0.1, 0.0, 0.0, 1.0), "plane"),
])
def test_refused_target_pose_changes_nothing_and_says_why(core, frame, position, orientation, words):
    before = core.stream_status()
    result = core.request_target_pose(frame, position, orientation, 1)
    assert not result.successful and words in result.reason
    _run(core, 0.01, 0.05)
    status = core.stream_status()
    assert status["equilibrium_pose"] == before["equilibrium_pose"] == list(HOME)
    assert status["streams"]["target_pose"] == (0, 1, result.reason)


def test_near_singular_target_pose_is_refused(core):
    assert core.request_update({"max_condition_number": 1.5}, 0.01).successful  # cond(B) at home is above
    result = core.request_target_pose("arm_base", (HOME[0] + 0.001, HOME[1], 0.0), IDENTITY, 1)
    assert not result.successful and "near-singular" in result.reason


def test_a_stamp_going_back_is_dropped_and_the_last_target_stays(core):
    first = (HOME[0] + 0.002, HOME[1], 0.0)
    assert core.request_target_pose("arm_base", first, IDENTITY, 2_000).successful
    late = core.request_target_pose("arm_base", (HOME[0] - 0.002, HOME[1], 0.0), IDENTITY, 1_000)
    assert not late.successful and "older" in late.reason
    _run(core, 0.01, 0.2)  # the stream stopped: the last accepted target holds
    assert core.stream_status()["equilibrium_pose"] == pytest.approx(list(first), abs=1e-12)


def test_force_mode_wrench_ramps_to_the_preload_of_eq47(core):
    assert core.request_update({"mode": "force"}, 0.01).successful
    w = (3.0, -4.0, 0.2)  # |f| = 5 N at 50 N/s: 0.1 s; 0.2 N m at 5 N m/s: 0.04 s
    assert core.request_target_wrench("arm_base", (w[0], w[1], 7.0), (1.0, 1.0, w[2]), 1).successful
    t = _run(core, 0.01, 0.001)
    t = _run(core, t, 0.05)
    assert core.stream_status()["preload_wrench"] == pytest.approx([1.5, -2.0, 0.2], abs=1e-9)
    _run(core, t, 0.1)
    assert core.stream_status()["preload_wrench"] == pytest.approx(list(w))
    assert core._joint_preload == pytest.approx(joint_preload(CONFIG, HOME, w), abs=1e-9)


def test_target_wrench_validated_like_preload_wrench(core):
    result = core.request_target_wrench("arm_base", (2000.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1)
    assert not result.successful and "preload_wrench[0] = 2000.0 is above the maximum" in result.reason
    assert core.request_update({"mode": "force"}, 0.01).successful
    # 200 N along y: limbs 1 and 3 (vertical at home) take 100 N each, 100/1751 = 57 mm > the 50 mm stroke
    result = core.request_target_wrench("arm_base", (0.0, 200.0, 0.0), (0.0, 0.0, 0.0), 2)
    assert not result.successful and "stroke" in result.reason
    assert core.streams["target_wrench"].refused == 2


def test_a_home_pose_parameter_replaces_the_streamed_target(core):
    assert core.request_target_pose("arm_base", (HOME[0] + 0.01, HOME[1], 0.0), IDENTITY, 1).successful
    _run(core, 0.01, 0.05)
    new_home = [HOME[0], HOME[1] + 0.002, 0.0]
    assert core.request_update({"home_pose": new_home}, 0.06).successful
    status = core.stream_status()
    assert status["equilibrium_pose"] == status["target_pose"] == new_home
    assert core._home_lengths == pytest.approx(inverse_kinematics(CONFIG.geometry, new_home), abs=1e-12)


def test_max_target_speed_changes_at_runtime(core):
    assert core.request_update({"max_target_speed": [0.01, 0.1]}, 0.01).successful
    assert core.request_target_pose("arm_base", (HOME[0] + 0.01, HOME[1], 0.0), IDENTITY, 1).successful
    t = _run(core, 0.01, 0.001)
    _run(core, t, 0.1)
    assert core.stream_status()["equilibrium_pose"][0] == pytest.approx(HOME[0] + 0.001, rel=1e-6)


def test_a_steady_stream_repeating_the_target_in_force_is_not_revalidated(core):
    target = (HOME[0] + 0.002, HOME[1], 0.0)
    assert core.request_target_pose("arm_base", target, IDENTITY, 1).successful
    assert core.request_update({"max_condition_number": 1.5}, 0.01).successful  # any new target is refused now
    assert core.request_target_pose("arm_base", target, IDENTITY, 2).successful
    moved = core.request_target_pose("arm_base", (HOME[0] + 0.003, HOME[1], 0.0), IDENTITY, 3)
    assert not moved.successful and "near-singular" in moved.reason
    assert (core.streams["target_pose"].accepted, core.streams["target_pose"].refused) == (2, 1)
