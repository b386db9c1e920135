"""Fuzz over ROS: thousands of malformed limb_states, interleaved with valid ones, from a test publisher
(no limb_driver) into stiffness_controller and wrench_estimator running as separate processes.

Both nodes must stay alive, answer every valid sample (matched by stamp), answer no sample they should
drop, and count each drop under its reason: controller_status.dropped_inputs and the `dropped.<reason>`
values on /diagnostics. The test runs in lockstep (a batch of malformed samples, then a valid one whose
answers it waits for), so no sample is lost to queue depth and every count is exact.
"""
from __future__ import annotations

import math
import random
import struct
import threading

import numpy as np
import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.safety import DROP_REASONS
from compliant_arm_control.suite_layout import arm_nodes
from suite_processes import node_config_files, wait_until

VALID_SAMPLES = 1000
MALFORMED_PER_VALID = 3
NAMES = ["limb_1", "limb_2", "limb_3"]
ARM = ArmConfig.default()  # = config/arm.yaml, which the nodes read
HOME_LENGTHS = [float(v) for v in inverse_kinematics(ARM.geometry, ARM.geometry.home_pose)]
SPRING, FREE_LENGTH = float(ARM.limbs.spring_stiffness[0]), [float(v) for v in ARM.limbs.free_length]


def _raw_stamp(raw: bytes) -> int:
    """Header stamp of a serialized (CDR, little-endian) stamped message: sec, nanosec after 4 bytes."""
    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


# Malformed samples: (what, names, lengths, forces, reason the controller drops it, the estimator's).
# None = answered: the estimator keeps no stamp order (each sample stands alone), the controller does.
def _malformed(rng: random.Random):
    l = [v + rng.uniform(-1e-3, 1e-3) for v in HOME_LENGTHS]
    f = [rng.uniform(-5.0, 5.0) for _ in range(3)]
    return [
        ("2 lengths", NAMES, l[:2], f, "size", "size"),
        ("no forces", NAMES, l, [], "size", "size"),
        ("4 of each", NAMES + ["limb_4"], l + [0.5], f + [0.0], "names", "names"),
        ("NaN length", NAMES, [l[0], math.nan, l[2]], f, "not_finite", "not_finite"),
        ("inf force", NAMES, l, [f[0], f[1], -math.inf], "not_finite", "not_finite"),
        ("no names", [], l, f, "names", "names"),
        ("empty name", ["limb_1", "", "limb_3"], l, f, "names", "names"),
        ("unknown name", ["limb_1", "limb_2", "limb_9"], l, f, "names", "names"),
        ("repeated name", ["limb_1", "limb_1", "limb_3"], l, f, "names", "names"),
        ("negative length", NAMES, [l[0], -l[1], l[2]], f, "implausible", "implausible"),
        ("absurd force", NAMES, l, [1e7, f[1], f[2]], "implausible", "implausible"),
        # limb 1 too short to reach limb 2's end across the moving link (0.1 + 0.508 < 0.718), with the
        # spring force that makes the state otherwise consistent (actuator 1 at r = 0)
        ("no assembly", NAMES, [0.1, l[1], l[2]], [SPRING * (FREE_LENGTH[0] - 0.1), f[1], f[2]],
         "no_assembly", "no_assembly"),
        ("huge lengths", NAMES, [1e30, 1e30, 1e30], f, "implausible", "implausible"),
        ("out of order", NAMES, l, f, "out_of_order", None),
    ]


def _valid(rng: random.Random):
    """A plausible state near home, sometimes with the names permuted (values permuted alike)."""
    l = [v + rng.uniform(-2e-3, 2e-3) for v in HOME_LENGTHS]
    f = [rng.uniform(-5.0, 5.0) for _ in range(3)]
    order = rng.sample(range(3), 3) if rng.random() < 0.3 else [0, 1, 2]
    return [NAMES[i] for i in order], [l[i] for i in order], [f[i] for i in order]


class Answers:
    """Stamps of actuator_setpoints and ee_pose (raw, stamp only), with a wake-up per arrival."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from compliant_arm_msgs.msg import ControllerStatus

        deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
        self.cond = threading.Condition()
        self.setpoints: list[int] = []
        self.poses: list[int] = []
        self.status = None
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.answer_subscriptions = [
            node.create_subscription(JointState, "actuator_setpoints", lambda r: self._add(self.setpoints, r), deep, raw=True),
            node.create_subscription(PoseStamped, "ee_pose", lambda r: self._add(self.poses, r), deep, raw=True),
        ]
        node.create_subscription(ControllerStatus, "controller_status", self._on_status, 10)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)

    def _add(self, into: list, raw: bytes) -> None:
        with self.cond:
            into.append(_raw_stamp(raw))
            self.cond.notify_all()

    def _on_status(self, msg):
        with self.cond:
            self.status = msg

    def _on_diagnostics(self, msg):
        with self.cond:
            for s in msg.status:
                self.diagnostics[s.name.split(":")[0]] = {kv.key: kv.value for kv in s.values}

    def wait_both(self, stamp: int, timeout: float) -> bool:
        """Wait until the controller and the estimator have both answered `stamp`."""
        with self.cond:
            return self.cond.wait_for(
                lambda: stamp in self.setpoints[-20:] and stamp in self.poses[-20:], timeout)


def _message(names, lengths, forces, stamp_ns):
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in lengths], effort=[float(v) for v in forces])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


@pytest.fixture
def nodes(launch, ros_node):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    # A long input_timeout: a slow machine must not turn the test's pauses into stale-input restarts
    # (which reset the stamp order and would make the out-of-order samples valid).
    controller = launch("stiffness_controller", param_files=node_config_files("stiffness_controller", arm_nodes),
                        params={"input_timeout": 10.0})
    estimator = launch("wrench_estimator", param_files=node_config_files("wrench_estimator", arm_nodes))
    node = ros_node.node
    answers = Answers(node)
    pub = node.create_publisher(JointState, "limb_states", QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    # Matched endpoints on both sides, not only discovered ones: an answer published before our reader
    # has matched the node's writer is lost (volatile), and the lockstep would wait for it in vain.
    ready = ros_node.wait_for(lambda: pub.get_subscription_count() >= 2
                              and all(s.get_publisher_count() >= 1 for s in answers.answer_subscriptions), 40.0)
    assert ready, f"nodes not up: controller alive={controller.alive()}, estimator alive={estimator.alive()}"
    yield pub, answers, controller, estimator


def test_malformed_limb_states_are_dropped_counted_and_survived(nodes):
    pub, answers, controller, estimator = nodes
    rng = random.Random(7)
    stamp = 1_000_000_000_000_000_000  # ns; valid samples 1 ms apart, malformed ones in between
    valid, missing = [], []
    expected = {"stiffness_controller": {}, "wrench_estimator": {}}
    estimator_extra = []  # malformed for the controller, fine for the estimator
    for i in range(VALID_SAMPLES):
        for j in range(MALFORMED_PER_VALID if i else 0):
            what, names, l, f, for_controller, for_estimator = rng.choice(_malformed(rng))
            s = stamp - 500_000 if what == "out of order" else stamp + 1000 * (j + 1)
            pub.publish(_message(names, l, f, s))
            expected["stiffness_controller"][for_controller] = expected["stiffness_controller"].get(for_controller, 0) + 1
            if for_estimator is None:
                estimator_extra.append(s)
            else:
                expected["wrench_estimator"][for_estimator] = expected["wrench_estimator"].get(for_estimator, 0) + 1
        stamp += 1_000_000
        pub.publish(_message(*_valid(rng), stamp))
        valid.append(stamp)
        if not answers.wait_both(stamp, 5.0 if i else 20.0):
            missing.append(stamp)
        assert len(missing) < 5, f"valid samples unanswered: {missing}"

    assert not missing
    assert controller.alive() and estimator.alive()
    with answers.cond:
        setpoints, poses = list(answers.setpoints), list(answers.poses)
    assert setpoints == valid, "the controller answered something other than the valid samples, in order"
    assert sorted(poses) == sorted(valid + estimator_extra)

    dropped = sum(expected["stiffness_controller"].values())
    assert dropped == (VALID_SAMPLES - 1) * MALFORMED_PER_VALID

    def reported(node, total):
        with answers.cond:
            return answers.diagnostics.get(node, {}).get("dropped_inputs") == str(total)

    # every drop counted under its reason on /diagnostics (reported once a second) ...
    for node, counts in expected.items():
        total = sum(counts.values())
        assert wait_until(lambda n=node, t=total: reported(n, t), 5.0), (node, answers.diagnostics.get(node))
        values = answers.diagnostics[node]
        assert {r: int(values[f"dropped.{r}"]) for r in DROP_REASONS} == {r: counts.get(r, 0) for r in DROP_REASONS}
    # ... and in controller_status, next to the cycles run (one per valid sample)
    assert wait_until(lambda: answers.status is not None and answers.status.cycles == VALID_SAMPLES, 5.0)
    with answers.cond:
        status = answers.status
    assert status.dropped_inputs == dropped
    assert np.all(np.isfinite(status.actuator_setpoints))
