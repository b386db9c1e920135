"""Shared pieces of the player's integration tests: a receiving inbox, starting the player, calling
its services (this folder is on pytest's pythonpath: `import player_fixtures as pf`)."""
from __future__ import annotations

import threading
import time


class Inbox:
    """Raw messages of some topics with their arrival times, gathered by the test node."""

    def __init__(self, node, topics, msg_type=None, raw=True):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.lock = threading.Lock()
        self.items: dict[str, list[tuple[float, object]]] = {t: [] for t in topics}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for t in topics:
            node.create_subscription(msg_type or JointState, t, self._saver(t), qos, raw=raw)

    def _saver(self, topic):
        def save(msg):
            with self.lock:
                self.items[topic].append((time.monotonic(), msg))
        return save

    def count(self, topic=None):
        with self.lock:
            return sum(len(v) for k, v in self.items.items() if topic in (None, k))

    def ks(self, topic):
        from compliant_arm_control.joint_state_cdr import decode_joint_state

        with self.lock:
            return [int(decode_joint_state(m).position[0]) for _, m in self.items[topic]]


def start(launch, bag, *args):
    return launch("player", str(bag), "--disable-keyboard-controls", *args, ros_args=False)


def play_when_matched(launch, ros_node, bag, topics, *args):
    """Start paused, resume once the test node sees the player's publishers of `topics` (a --delay
    long enough for discovery on a loaded machine would be several seconds)."""
    proc = start(launch, bag, "--start-paused", *args)
    node = ros_node.node
    assert ros_node.wait_for(lambda: all(node.count_publishers(t) for t in topics), 20.0), proc.output()
    time.sleep(0.5)  # the other direction of the match
    assert call(ros_node, "resume").success
    return proc


def exit_code(proc, timeout):
    return proc.popen.wait(timeout)


# Services that only report: a request whose answer is lost can simply be asked again.
QUERIES = {"is_paused", "get_rate", "get_parameters"}


def call(ros_node, name, timeout=10.0):
    from std_srvs.srv import Trigger

    return call_service(ros_node, Trigger, name, Trigger.Request(), timeout)


def call_service(ros_node, srv_type, name, request, timeout=10.0):
    """Call /rosbag2_player/NAME with `request` and return the response."""
    client = ros_node.node.create_client(srv_type, f"/rosbag2_player/{name}")
    assert client.wait_for_service(timeout_sec=timeout), f"no service {name}"
    # A service can be discovered before its answers reach this client (the response endpoints match a
    # little later); right after start-up, ask a query again instead of waiting for a lost answer.
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        answered = ros_node.wait_for(future.done, 2.0 if name in QUERIES else timeout)
        if answered or name not in QUERIES or time.monotonic() > deadline:
            break
        client.remove_pending_request(future)
    assert answered, f"no answer from {name}"
    return future.result()
