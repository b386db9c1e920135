"""wrench_estimator as a process, batched (the default) and with a callback per sample: one ee_pose and
one ee_wrench per limb state, carrying its stamp, equal to the core's PoseWrenchEstimator."""
import math
import threading
import time
from pathlib import Path

import pytest

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.kinematics import inverse_kinematics
from compliant_arm_control.pose_wrench import PoseWrenchEstimator

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = 400
IN_FLIGHT = 5  # states sent before waiting for their answers: under the node's input queue of 10 (ros/qos.py)


@pytest.mark.parametrize("batch_period", [0.01, 0.0])
def test_every_limb_state_gives_its_pose_and_wrench(launch, ros_node, batch_period):
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    launch("wrench_estimator", param_files=[ROOT / "compliant_arm_control" / "config" / "wrench_estimator.yaml"],
           params={"batch_period": batch_period})
    node, lock = ros_node.node, threading.Lock()
    poses, wrenches = {}, {}

    def keep(into, value_of):
        def on_message(msg):
            with lock:
                into[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = value_of(msg)
        return on_message

    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    answers = [
        node.create_subscription(PoseStamped, "ee_pose", keep(poses, lambda m: (
            m.pose.position.x, m.pose.position.y, 2.0 * math.atan2(m.pose.orientation.z, m.pose.orientation.w))), qos),
        node.create_subscription(WrenchStamped, "ee_wrench", keep(wrenches, lambda m: (
            m.wrench.force.x, m.wrench.force.y, m.wrench.torque.z)), qos),
    ]
    pub = node.create_publisher(JointState, "limb_states", qos)
    # matched on both sides (not only discovered): an answer sent before our readers match is lost
    assert ros_node.wait_for(lambda: pub.get_subscription_count() >= 1
                             and all(s.get_publisher_count() >= 1 for s in answers), 40.0)

    config = ArmConfig.default()
    core = PoseWrenchEstimator(config)
    home = config.geometry.home_pose
    sent = {}
    for i in range(SAMPLES):
        pose = home + [1e-3 * math.sin(0.05 * i), 1e-3 * math.cos(0.03 * i), 1e-3 * math.sin(0.02 * i)]
        lengths = [float(v) for v in inverse_kinematics(config.geometry, pose)]
        forces = [0.5 * math.sin(0.1 * i), -0.3, 0.2 * math.cos(0.07 * i)]
        stamp = 1_000_000_000 + i * 1_000_000
        msg = JointState(name=["limb_1", "limb_2", "limb_3"], position=lengths, effort=forces)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        sent[stamp] = core.estimate(lengths, forces)
        pub.publish(msg)
        time.sleep(0.001)
        if (i + 1) % IN_FLIGHT == 0:  # a correctness test, not a throughput one: never overrun the input queue
            assert ros_node.wait_for(lambda n=i + 1: len(poses) >= n and len(wrenches) >= n, 10.0), (
                f"{len(poses)} poses, {len(wrenches)} wrenches of the first {i + 1} states")
    assert ros_node.wait_for(lambda: len(poses) >= SAMPLES and len(wrenches) >= SAMPLES, 20.0), (
        f"{len(poses)} poses, {len(wrenches)} wrenches of {SAMPLES}")
    with lock:
        assert set(poses) == set(sent) and set(wrenches) == set(sent)
        for stamp, (pose, wrench) in sent.items():
            assert poses[stamp] == pytest.approx(pose, abs=1e-12)
            assert wrenches[stamp] == pytest.approx(wrench, abs=1e-12)
