"""K acts about the equilibrium X_o (l_o of Sugar & Kumar 2002, eq 46-47): the stroke a K needs over its
envelope is judged about X_o, not about wherever the arm happens to be pushed to.

The reference is the control law itself: the actuator setpoints eq 47 commands at every corner of the
envelope box about X_o (StiffnessLaw.setpoints, the loop's own arithmetic), not the linearised check.
"""

import itertools

import numpy as np

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.controller_core import StiffnessControllerCore
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.stiffness import check_stiffness_request
from compliant_arm_control.stiffness_law import StiffnessLaw

CONFIG = ArmConfig.default()
HOME = np.array(CONFIG.geometry.home_pose, dtype=float)
STROKE = (CONFIG.limbs.stroke_min, CONFIG.limbs.stroke_max)
SOFT = np.diag([30.0, 30.0, 3.0])  # the actuators follow almost all of a motion
ENVELOPE = (0.02, 0.02, 0.1)
PUSHED = HOME + [0.0, -0.01, 0.0]  # the arm held 1 cm below X_o (an object, a hand)


def commanded_over_envelope(K, x_o, envelope):
    """(lowest, highest) actuator setpoint eq 47 commands over the corners of +-envelope about x_o [m]."""
    law, l_o = StiffnessLaw(CONFIG), inverse_kinematics(CONFIG.geometry, x_o)
    setpoints = []
    for signs in itertools.product((-1.0, 1.0), repeat=3):
        lengths = inverse_kinematics(CONFIG.geometry, x_o + np.array(signs) * envelope)
        setpoints.append(law.setpoints(lengths, K, (0.0, 0.0, 0.0), l_o)[0])
    return np.min(setpoints, axis=0), np.max(setpoints, axis=0)


def test_the_law_holds_the_soft_k_over_the_envelope_about_home():
    low, high = commanded_over_envelope(SOFT, HOME, ENVELOPE)
    assert np.all(low > STROKE[0]) and np.all(high < STROKE[1]), (low, high)  # [-0.0465, 0.0455] m
    assert np.min(low) < 0.9 * STROKE[0]  # and it needs most of the stroke: the case is not trivial


def test_a_k_is_judged_about_its_equilibrium_not_where_the_arm_is_pushed():
    about_home = check_stiffness_request(SOFT, CONFIG, PUSHED, home_pose=HOME, envelope=ENVELOPE)
    assert about_home.ok, about_home.reason
    assert check_stiffness_request(SOFT, CONFIG, HOME, envelope=ENVELOPE).ok  # as with the arm at home
    # centred on the pushed pose instead, the envelope reaches 5.5 cm of stroke the law never commands
    centred_there = check_stiffness_request(SOFT, CONFIG, PUSHED, envelope=ENVELOPE)
    assert not centred_there.ok and "limb 3's actuator would have to move over [-0.05523" in centred_there.reason


def test_an_equilibrium_whose_envelope_leaves_the_stroke_is_refused_wherever_the_arm_is():
    x_o = HOME + [0.0, -0.01, 0.0]
    low, _ = commanded_over_envelope(SOFT, x_o, ENVELOPE)
    assert np.min(low) < STROKE[0]  # the law would drive limb 3 past its stroke about this X_o
    check = check_stiffness_request(SOFT, CONFIG, HOME, home_pose=x_o, envelope=ENVELOPE)
    assert not check.ok and "beyond its stroke" in check.reason


def _limb_state_at(core, pose, count=50):
    lengths = inverse_kinematics(CONFIG.geometry, pose).tolist()
    for n in range(count):
        core.step(lengths, [0.0, 0.0, 0.0], round(n * 1e6), n * 1e-3)


def test_the_controller_accepts_a_k_that_holds_about_its_home_while_the_arm_is_pushed_off_it():
    core = StiffnessControllerCore(CONFIG, {"stiffness_envelope": list(ENVELOPE)})
    _limb_state_at(core, PUSHED)
    result = core.request_update({"cartesian_stiffness": SOFT.ravel().tolist()}, 0.0)
    assert result.successful, result.reason
    # and a home_pose about which it would not hold is refused
    refused = core.request_update({"home_pose": (HOME + [0.0, -0.01, 0.0]).tolist()}, 0.0)
    assert not refused.successful and "beyond its stroke" in refused.reason, refused.reason
