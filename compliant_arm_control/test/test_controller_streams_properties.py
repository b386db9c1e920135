"""Hostile streamed targets into the real controller core: it never raises, counts every message, and
whatever it accepts keeps the control law finite and the actuators within their stroke at equilibrium."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore, default_parameters
from compliant_arm_control.kinematics import inverse_kinematics

CONFIG = ArmConfig.default()
HOME = [float(v) for v in CONFIG.geometry.home_pose]
HOME_LENGTHS = tuple(float(v) for v in inverse_kinematics(CONFIG.geometry, HOME))
START_K = [0.8 * v for v in default_parameters(CONFIG)["cartesian_stiffness"]]
LIMBS = CONFIG.limbs

hostile = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-0.05, 0.05).map(lambda d: d),  # small offsets: the plausible, often accepted ones
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, math.nan, math.inf]),
)
frames = st.sampled_from(["arm_base", "arm_base", "arm_base", "", "world", "/arm_base", "arm_base\x00"])
stamps = st.integers(min_value=-(2**63), max_value=2**63 - 1)
pose_message = st.tuples(st.just("pose"), frames, st.tuples(hostile, hostile, hostile),
                         st.tuples(hostile, hostile, hostile, hostile), stamps)
wrench_message = st.tuples(st.just("wrench"), frames, st.tuples(hostile, hostile, hostile),
                           st.tuples(hostile, hostile, hostile), stamps)


def _offset(values, base):
    """Small hostile values become offsets from home (so some targets are reachable), others stay as they are."""
    return tuple(b + v if abs(v) <= 0.05 else v for v, b in zip(values, base, strict=False))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(messages=st.lists(st.one_of(pose_message, wrench_message), min_size=1, max_size=12),
       mode=st.sampled_from(["cartesian_stiffness", "force"]))
def test_hostile_streams_never_break_the_core(messages, mode):
    core = StiffnessControllerCore(CONFIG, {"cartesian_stiffness": START_K, "mode": mode})
    t = 0.0
    for kind, frame, a, b, stamp in messages:
        if kind == "pose":
            position = _offset(a, HOME)
            orientation = (b[0] * 1e-6 if abs(b[0]) <= 0.05 else b[0], b[1] * 1e-6 if abs(b[1]) <= 0.05 else b[1],
                           b[2], b[3] + 1.0 if abs(b[3]) <= 0.05 else b[3])
            result = core.request_target_pose(frame, position, orientation, stamp)
        else:
            result = core.request_target_wrench(frame, tuple(200.0 * v for v in a), b, stamp)
        assert result.successful or result.reason
        for _ in range(20):  # the ramps run: the law must stay finite
            t += 1e-3
            out = core.step(HOME_LENGTHS, (0.0, 0.0, 0.0), int(t * 1e9), t)
            assert out is None or all(math.isfinite(r) and LIMBS.stroke_min <= r <= LIMBS.stroke_max
                                      for r in out.setpoints)
    counted = sum(c.accepted + c.refused for c in core.streams.values())
    assert counted == len(messages)
    status = core.stream_status()
    for name in ("equilibrium_pose", "target_pose", "preload_wrench", "target_wrench"):
        assert all(math.isfinite(v) for v in status[name]), (name, status[name])
    # every accepted equilibrium is one the actuators can hold (eq 47 at l = l_o, with the preload)
    lengths = inverse_kinematics(CONFIG.geometry, status["target_pose"])
    preload = core._preload_at(status["target_pose"], status["target_wrench"]) if mode == "force" else (0, 0, 0)
    for i in range(3):
        r = lengths[i] - LIMBS.free_length[i] + preload[i] / LIMBS.spring_stiffness[i]
        assert LIMBS.stroke_min - 1e-12 <= r <= LIMBS.stroke_max + 1e-12
