"""`player`'s rosbag2 control services and QoS overrides, over ROS: the real player as a process, its
services called from a test node, what it then publishes checked message by message."""
from __future__ import annotations

import time

import player_fixtures as pf  # shared player test helpers; this folder is on pytest's pythonpath
import pytest

from compliant_arm_analysis.synthetic_bags import START_NS, write_timed_bag

TOPICS = ("/replay/a", "/replay/b")
HZ = 200.0
SECONDS = 2.0
N = int(SECONDS * HZ)


@pytest.fixture(scope="module")
def timed_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "timed"
    write_timed_bag(path, SECONDS, HZ, TOPICS)
    return path


def _paused_player(launch, ros_node, bag, *args):
    """A player started paused on TOPICS[0], once the test node's subscription is matched."""
    proc = pf.start(launch, bag, "--start-paused", "--topics", TOPICS[0], *args)
    assert ros_node.wait_for(lambda: ros_node.node.count_publishers(TOPICS[0]) > 0, 20.0), proc.output()
    time.sleep(0.5)  # the other direction of the match
    return proc


def _burst(ros_node, n):
    from compliant_arm_msgs.srv import Burst

    return pf.call_service(ros_node, Burst, "burst", Burst.Request(num_messages=n)).actually_burst


def _seek(ros_node, t_ns):
    from builtin_interfaces.msg import Time

    from compliant_arm_msgs.srv import Seek

    stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return pf.call_service(ros_node, Seek, "seek", Seek.Request(time=stamp)).success


def _next_k(ros_node, inbox):
    before = inbox.count()
    assert pf.call(ros_node, "play_next").success
    assert ros_node.wait_for(lambda: inbox.count() == before + 1, 5.0)
    return inbox.ks(TOPICS[0])[-1]


def test_burst_publishes_n_messages_while_paused_then_the_rest(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, TOPICS)
    proc = _paused_player(launch, ros_node, timed_bag)
    assert _burst(ros_node, 5) == 5
    assert ros_node.wait_for(lambda: inbox.count() == 5, 5.0)
    assert inbox.ks(TOPICS[0]) == [0, 1, 2, 3, 4]
    assert pf.call(ros_node, "is_paused").success  # a burst leaves the player paused
    assert _burst(ros_node, 0) == N - 5  # zero: the rest of the playback, as rosbag2
    assert pf.exit_code(proc, 30) == 0, proc.output()  # nothing left: playback over
    assert ros_node.wait_for(lambda: inbox.count() == N, 5.0)
    assert inbox.ks(TOPICS[0]) == list(range(N)) and inbox.count(TOPICS[1]) == 0


def test_seek_moves_to_a_bag_time_clamps_before_the_start_and_refuses_after_the_end(launch, ros_node, timed_bag):
    inbox = pf.Inbox(ros_node.node, TOPICS)
    proc = _paused_player(launch, ros_node, timed_bag)
    assert _seek(ros_node, START_NS + 1_000_000_000)
    assert _next_k(ros_node, inbox) == 200  # the message recorded at 1.000 s
    assert _next_k(ros_node, inbox) == 201
    assert _seek(ros_node, START_NS - 5_000_000_000)  # before the bag: its start
    assert _next_k(ros_node, inbox) == 0
    assert not _seek(ros_node, START_NS + 10_000_000_000)  # after the end: refused, nothing changes
    assert _next_k(ros_node, inbox) == 1
    assert pf.call(ros_node, "stop").success
    assert pf.exit_code(proc, 10) == 0, proc.output()


def test_set_rate_get_rate_and_the_parameter_agree_and_burst_needs_a_pause(launch, ros_node, timed_bag):
    from rcl_interfaces.srv import GetParameters

    from compliant_arm_msgs.srv import GetRate, SetRate

    proc = pf.start(launch, timed_bag, "--start-paused", "--loop")

    def rate():
        return pf.call_service(ros_node, GetRate, "get_rate", GetRate.Request()).rate

    def set_rate(value):
        return pf.call_service(ros_node, SetRate, "set_rate", SetRate.Request(rate=value)).success

    assert rate() == 1.0
    assert set_rate(3.0) and rate() == 3.0
    assert not set_rate(-1.0) and not set_rate(float("nan")) and rate() == 3.0  # refused, 3.0 kept
    got = pf.call_service(ros_node, GetParameters, "get_parameters", GetParameters.Request(names=["rate"]))
    assert got.values[0].double_value == 3.0
    assert pf.call(ros_node, "resume").success
    assert _burst(ros_node, 5) == 0  # only while paused, as rosbag2
    assert pf.call(ros_node, "stop").success  # ends the playback (and the looping player)
    assert pf.exit_code(proc, 10) == 0, proc.output()


def test_a_qos_override_replaces_the_recorded_profile(launch, ros_node, timed_bag, tmp_path):
    """/replay/a made transient-local with depth 3: a reader that joins after ten messages still gets
    the last three (the recorded profile, volatile, would give it none); /replay/b keeps its own."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    overrides = tmp_path / "qos.yaml"
    overrides.write_text(f"{TOPICS[0]}:\n  history: keep_last\n  depth: 3\n  reliability: reliable\n"
                         "  durability: transient_local\n")
    proc = pf.start(launch, timed_bag, "--start-paused", "--qos-profile-overrides-path", str(overrides))
    node = ros_node.node
    assert ros_node.wait_for(lambda: all(node.count_publishers(t) for t in TOPICS), 20.0), proc.output()
    info = {t: node.get_publishers_info_by_topic(t)[0].qos_profile for t in TOPICS}
    assert info[TOPICS[0]].durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert info[TOPICS[1]].durability == DurabilityPolicy.VOLATILE
    assert info[TOPICS[1]].reliability == ReliabilityPolicy.RELIABLE
    assert _burst(ros_node, 20) == 20  # 10 messages of each topic, to nobody
    late = []
    node.create_subscription(JointState, TOPICS[0], late.append,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert ros_node.wait_for(lambda: len(late) == 3, 10.0), len(late)
    assert [int(m.position[0]) for m in late] == [7, 8, 9]
    assert pf.call(ros_node, "stop").success
    assert pf.exit_code(proc, 10) == 0, proc.output()


def test_clock_holds_while_paused_and_follows_a_burst_and_a_seek(launch, ros_node, timed_bag):
    """Under sim time a paused replay is a stopped clock (a sim-time estimator neither fits nor
    publishes: there is nothing new), and burst / seek move it to the message they reach."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    stamps = []
    ros_node.node.create_subscription(
        Clock, "/clock", lambda m: stamps.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    proc = _paused_player(launch, ros_node, timed_bag, "--clock", "50")
    assert ros_node.wait_for(lambda: len(stamps) >= 10, 10.0)
    assert set(stamps) == {START_NS}  # paused at the start: the clock stands still
    assert _burst(ros_node, 10) == 10
    ten = START_NS + 9 * 5_000_000  # the 10th message of /replay/a, recorded at 45 ms
    assert ros_node.wait_for(lambda: stamps[-1] == ten, 5.0), stamps[-3:]
    assert _seek(ros_node, START_NS + 1_500_000_000)
    assert ros_node.wait_for(lambda: stamps[-1] == START_NS + 1_500_000_000, 5.0), stamps[-3:]
    n = len(stamps)
    assert ros_node.wait_for(lambda: len(stamps) >= n + 10, 5.0)
    assert set(stamps[n:]) == {START_NS + 1_500_000_000}  # still paused after the seek
    assert pf.call(ros_node, "stop").success
    assert pf.exit_code(proc, 10) == 0, proc.output()
