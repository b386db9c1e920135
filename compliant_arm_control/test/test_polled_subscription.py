"""PolledSubscription over ROS: everything queued comes out in order with DDS's timestamps, the queue keeps
the newest `depth`, a publisher that restarts is heard again, and the graph sees the subscription."""
import time

from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from compliant_arm_control.joint_state_cdr import decode_joint_state
from compliant_arm_control.ros.polled_subscription import PolledSubscription


def _qos(depth):
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _publish(ros_node, topic, first, count, pause=0.0005):
    pub = ros_node.node.create_publisher(JointState, topic, _qos(count))
    assert ros_node.wait_for(lambda: pub.get_subscription_count() >= 1, 10.0)
    for i in range(first, first + count):
        msg = JointState()
        msg.header.stamp.sec = i
        msg.position = [float(i)]
        pub.publish(msg)
        time.sleep(pause)
    return pub


def _wait_taking(sub, expected, timeout=10.0):
    taken, deadline = [], time.monotonic() + timeout
    while len(taken) < expected and time.monotonic() < deadline:
        taken += sub.take_all()
        time.sleep(0.01)
    return taken


def test_take_all_returns_every_queued_message_in_order_with_receive_times(ros_node):
    sub = PolledSubscription(ros_node.node, JointState, "polled", _qos(500), raw=True)
    before = time.time_ns()
    _publish(ros_node, "polled", 0, 300)
    taken = _wait_taking(sub, 300)
    after = time.time_ns()
    assert [decode_joint_state(data).position[0] for data, _ in taken] == [float(i) for i in range(300)]
    received = [info["received_timestamp"] for _, info in taken]
    assert received == sorted(received) and before <= received[0] and received[-1] <= after
    assert all(info["source_timestamp"] <= info["received_timestamp"] for _, info in taken)
    assert sub.take_all() == []
    assert ros_node.node.count_subscribers("polled") == 1  # the graph sees it as the node's
    sub.destroy()


def test_queue_keeps_the_newest_depth_messages_and_hears_a_restarted_publisher(ros_node):
    sub = PolledSubscription(ros_node.node, JointState, "burst", _qos(50), raw=False)
    pub = _publish(ros_node, "burst", 0, 200, pause=0.0)
    time.sleep(0.5)
    taken = sub.take_all()
    assert [int(msg.position[0]) for msg, _ in taken] == list(range(150, 200))  # raw=False: messages
    ros_node.node.destroy_publisher(pub)
    _publish(ros_node, "burst", 1000, 20)
    taken = _wait_taking(sub, 20)
    assert [int(msg.position[0]) for msg, _ in taken] == list(range(1000, 1020))
    sub.destroy()
