"""arm_markers as a process beside limb_driver: MarkerArrays at about 30 Hz in arm_base whose limbs join the
square arm's pivots at the limb lengths limb_driver published (closed form written here), and one DELETEALL
when the limb states stop."""
import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import suite_processes
from compliant_arm_control.arm_config import SQUARE_SIDE, load_arm_config
from compliant_arm_control.joint_state_cdr import JointStateDecoder

ROOT = Path(__file__).resolve().parents[2]
DRIVER_PARAMS = ROOT / "compliant_arm_sim" / "config" / "limb_driver.yaml"
MARKER_PARAMS = ROOT / "compliant_arm_control" / "config" / "arm_markers.yaml"
A = SQUARE_SIDE


def _circles(c0, r0, c1, r1):
    """Both intersections of the circle about c0 of radius r0 with the circle about c1 of radius r1."""
    d = math.dist(c0, c1)
    t = (r0 * r0 - r1 * r1 + d * d) / (2 * d)
    h = math.sqrt(max(r0 * r0 - t * t, 0.0))
    ex, ey = (c1[0] - c0[0]) / d, (c1[1] - c0[1]) / d
    base = np.array([c0[0] + t * ex, c0[1] + t * ey])
    return base + h * np.array([-ey, ex]), base - h * np.array([-ey, ex])


def square_arm_pivots(lengths):
    """Forward kinematics of the square arm, independently: P2 = P3 from limbs 2 (from G1) and 3 (from G3),
    above the base; P1 at distance a from P2 and l1 from G1, to the right of P2 (the home assembly)."""
    g1, g3 = (A, 0.0), (0.0, 0.0)
    l1, l2, l3 = lengths
    p2 = max(_circles(g3, l3, g1, l2), key=lambda p: p[1])
    p1 = max(_circles(tuple(p2), A, g1, l1), key=lambda p: p[0])
    return np.array([g1, g1, g3]), np.array([p1, p2, p2])


def test_markers_follow_the_limb_states_at_30_hz_and_vanish_when_they_stop(launch, ros_node):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    config = load_arm_config(suite_processes.SHARED_ARM_PARAMS)
    assert np.allclose(config.geometry.ground_pivots, [[A, 0], [A, 0], [0, 0]])  # the arm this test solves
    driver = launch("limb_driver", param_files=[DRIVER_PARAMS], params={"environment": {"mode": "operator"}})
    markers_proc = launch("arm_markers", param_files=[MARKER_PARAMS])
    node, lock = ros_node.node, threading.Lock()
    states, arrays = {}, []

    decode = JointStateDecoder()

    def on_state(data):  # raw and decoded here: a Python subscriber of 1 kHz must be cheap to keep up
        sample = decode(data)
        with lock:
            states[sample.stamp_ns] = list(sample.position)

    def on_markers(msg):
        with lock:
            arrays.append((time.monotonic(), msg))

    qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(JointState, "limb_states", on_state, qos, raw=True)
    node.create_subscription(MarkerArray, "arm_markers", on_markers, 100)
    assert ros_node.wait_for(lambda: len(arrays) > 5 or not markers_proc.alive(), 40.0), markers_proc.output()
    # the test's own limb_states reader can match seconds after the markers' (endpoint discovery): the
    # window starts once it receives, so every marker in it can be checked against a received stamp
    assert ros_node.wait_for(lambda: len(states) > 100, 40.0), "the test node receives no limb_states"
    time.sleep(1.0)  # past start-up
    with lock:
        arrays.clear()
    time.sleep(3.0)
    with lock:
        window = [m for _, m in arrays]

    # the test node may lag behind the 1 kHz stream on a loaded machine: let it catch up
    ros_node.wait_for(lambda: all(_stamp_of(m) in states for m in window), 10.0)
    with lock:
        received = dict(states)
    rate = len(window) / 3.0
    # publish_rate 30 Hz; a loaded machine delays the timer, never speeds it up
    assert 15.0 <= rate <= 36.0, f"{rate:.1f} MarkerArrays/s, expected about 30"
    _assert_limbs_join_the_pivots_of_the_received_states(window, received)

    # the arm disappears: limb_states stop, one DELETEALL follows within input_timeout (0.5 s) + a tick
    with lock:
        arrays.clear()
    launch_stop = time.monotonic()
    driver.popen.send_signal(2)
    driver.popen.wait(10)
    assert ros_node.wait_for(lambda: any(m.markers and m.markers[0].action == Marker.DELETEALL
                                         for _, m in list(arrays)), 5.0)
    with lock:
        cleared = next(t for t, m in arrays if m.markers and m.markers[0].action == Marker.DELETEALL)
    assert cleared - launch_stop < 3.0
    assert markers_proc.alive()
    markers_proc.popen.send_signal(2)  # Ctrl-C
    assert markers_proc.popen.wait(10) == 0


def _stamp_of(msg) -> int:
    return msg.markers[0].header.stamp.sec * 1_000_000_000 + msg.markers[0].header.stamp.nanosec


def _assert_limbs_join_the_pivots_of_the_received_states(window, received: dict) -> None:
    """Each MarkerArray's limbs start at the ground pivots and its springs end at the moving pivots of
    the limb state its stamp names (solved here); at least 10 of them checked."""
    from visualization_msgs.msg import Marker

    checked, grid = 0, min(received)
    for msg in window:
        assert all(m.header.frame_id == "arm_base" and m.action == Marker.ADD
                   for m in msg.markers if m.ns in ("limbs", "springs", "moving_link"))
        stamp = _stamp_of(msg)
        if stamp not in received:
            # the test's own 1 kHz subscriber missed that sample (it does, even on a quiet machine): the
            # stamp must still be one of limb_driver's, on its 1 ms grid within the states received
            assert (stamp - grid) % 1_000_000 == 0 and grid <= stamp <= max(received), stamp
            continue
        ground, moving = square_arm_pivots(received[stamp])
        limbs = {m.id: m for m in msg.markers if m.ns == "limbs"}
        springs = {m.id: m for m in msg.markers if m.ns == "springs"}
        for i in range(3):
            start, end = limbs[i].points[0], springs[i].points[-1]
            assert math.hypot(start.x - ground[i][0], start.y - ground[i][1]) < 1e-6
            assert math.hypot(end.x - moving[i][0], end.y - moving[i][1]) < 1e-6
        checked += 1
    assert checked >= 10, f"only {checked} of {len(window)} markers had their limb state received by the test"


def test_hostile_inputs_leave_the_node_running_and_drawing(launch, ros_node):
    """Malformed limb states are skipped and reported on /diagnostics, a non-finite K is reported in the text
    instead of drawn, and the node goes on drawing the next good state."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import MarkerArray

    from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

    config = load_arm_config(suite_processes.SHARED_ARM_PARAMS)
    proc = launch("arm_markers", param_files=[MARKER_PARAMS])
    node, lock, arrays = ros_node.node, threading.Lock(), []

    def on_markers(msg):
        with lock:
            arrays.append(msg)

    node.create_subscription(MarkerArray, "arm_markers", on_markers, 100)
    reports = []
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: reports.extend(m.status), 10)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    states = node.create_publisher(JointState, "limb_states", qos)
    status = node.create_publisher(ControllerStatus, "controller_status", qos)
    estimate = node.create_publisher(StiffnessEstimate, "stiffness_estimate", qos)
    assert ros_node.wait_for(lambda: states.get_subscription_count() and status.get_subscription_count()
                             and estimate.get_subscription_count() or not proc.alive(), 40.0), proc.output()
    names = ["limb_1", "limb_2", "limb_3"]
    home = [float(v) for v in np.linalg.norm(square_arm_pivots_at_home()[1] - square_arm_pivots_at_home()[0], axis=1)]
    hostile = [JointState(name=names, position=[math.nan] * 3, effort=[0.0] * 3),
               JointState(name=["a", "b", "c"], position=home, effort=[0.0] * 3),
               JointState(name=names, position=[1e30] * 3, effort=[1e30] * 3),
               JointState(name=names[:2], position=home[:2], effort=[0.0] * 2)]
    # the node draws the newest state at 30 Hz (depth 1): under load a stalled timer sees only the last one
    # published, so the hostile states go round until a report says some were skipped
    def warned():
        return any(r.name == "arm_markers: arm markers" and r.level == DiagnosticStatus.WARN for r in list(reports))

    end = time.monotonic() + 15.0
    while time.monotonic() < end and not warned():
        for msg in hostile:
            states.publish(msg)
            time.sleep(0.05)
    status.publish(ControllerStatus(applied_stiffness=[math.inf] * 9, stroke_saturated=[True, False, False]))
    estimate.publish(StiffnessEstimate(valid=True, stiffness=[math.nan] * 9))
    time.sleep(0.1)
    good = JointState(name=names, position=home, effort=[5.0, -5.0, 0.0])
    good.header.stamp.sec = 7
    end = time.monotonic() + 10.0
    while time.monotonic() < end and not any(m.markers and m.markers[0].header.stamp.sec == 7 for m in list(arrays)):
        states.publish(good)
        time.sleep(0.05)
    assert proc.alive(), proc.output()
    with lock:
        drawn = next(m for m in arrays if m.markers and m.markers[0].header.stamp.sec == 7)
    texts = {(m.ns, m.id): m.text for m in drawn.markers if m.type == 9}
    assert "not finite" in texts[("stiffness_commanded", 1)] and "not finite" in texts[("stiffness_estimate", 1)]
    assert "SAT" in texts[("limb_forces", 0)]
    limbs = {m.id: m for m in drawn.markers if m.ns == "limbs"}
    ground, _ = square_arm_pivots(home)
    assert math.hypot(limbs[2].points[0].x - ground[2][0], limbs[2].points[0].y - ground[2][1]) < 1e-6
    assert config.geometry.home_pose[1] == A
    # the skipped states are reported: /diagnostics WARN naming the last reason, with the count
    assert warned(), proc.output()
    warn = next(r for r in list(reports) if r.level == DiagnosticStatus.WARN)
    assert "not drawn" in warn.message and int(dict((v.key, v.value) for v in warn.values)["dropped_inputs"]) >= 1


def square_arm_pivots_at_home():
    half = np.array([A / 2, 0.0])
    centre = np.array([A / 2, A])
    return np.array([[A, 0.0], [A, 0.0], [0.0, 0.0]]), np.array([centre + half, centre - half, centre - half])


def test_a_host_node_gets_the_publisher_and_its_prefixed_parameters(ros_node):
    import rclpy
    from rclpy.parameter import Parameter

    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.arm_markers_node import ARM_MARKERS_PARAMETERS, host_markers

    host = ros_node.node
    hosted = host_markers(host, ArmConfig.default())
    assert hosted is not None and host.count_publishers("arm_markers") == 1
    for spec in ARM_MARKERS_PARAMETERS:
        assert host.get_parameter("markers." + spec.name).value == spec.default
    off = rclpy.create_node("host_without_markers", context=ros_node.context,
                            parameter_overrides=[Parameter("markers.enabled", value=False)])
    try:
        assert host_markers(off, ArmConfig.default()) is None
        assert not off.has_parameter("markers.publish_rate")
    finally:
        off.destroy_node()
    hosted.destroy()


finite_or_not = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e4, 1e4))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(names=st.lists(st.sampled_from(["limb_1", "limb_2", "limb_3", "", "limb_4"]), max_size=4),
       positions=st.lists(finite_or_not, max_size=4), efforts=st.lists(finite_or_not, max_size=4),
       applied=st.lists(finite_or_not, min_size=9, max_size=9), k_hat=st.lists(finite_or_not, min_size=9, max_size=9),
       flags=st.lists(st.booleans(), min_size=3, max_size=3), valid=st.booleans())
def test_hypothesis_hostile_inputs_never_stop_the_node(hostile_link, names, positions, efforts, applied, k_hat, flags,
                                                       valid):
    """Any JointState, ControllerStatus and StiffnessEstimate the wire can carry: the node stays up and draws."""
    from sensor_msgs.msg import JointState

    from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

    link = hostile_link
    link.status.publish(ControllerStatus(applied_stiffness=applied, stroke_saturated=flags, speed_saturated=flags))
    link.estimate.publish(StiffnessEstimate(valid=valid, stiffness=k_hat))
    link.states.publish(JointState(name=names, position=positions, effort=efforts))
    time.sleep(0.04)  # more than a tick at 30 Hz: the node takes this one, not the next
    link.draw_good_state()


class HostileLink:
    """One arm_markers process for every example, and the test node's publishers to it."""

    def __init__(self, proc, ros_node):
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        from compliant_arm_msgs.msg import ControllerStatus, StiffnessEstimate

        self.proc, self.ros_node, self.lock, self.arrays = proc, ros_node, threading.Lock(), []
        node = ros_node.node
        node.create_subscription(MarkerArray, "arm_markers", self._keep, 100)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.states = node.create_publisher(JointState, "limb_states", qos)
        self.status = node.create_publisher(ControllerStatus, "controller_status", qos)
        self.estimate = node.create_publisher(StiffnessEstimate, "stiffness_estimate", qos)
        assert ros_node.wait_for(lambda: self.states.get_subscription_count() and node.count_publishers("arm_markers")
                                 or not proc.alive(), 40.0), proc.output()
        _, pivots = square_arm_pivots_at_home()
        ground, _ = square_arm_pivots_at_home()
        self.good = JointState(name=["limb_1", "limb_2", "limb_3"],
                               position=[float(v) for v in np.linalg.norm(pivots - ground, axis=1)], effort=[1.0] * 3)
        self.sequence = 0

    def _keep(self, msg):
        with self.lock:
            self.arrays.append(msg)

    def draw_good_state(self):
        """A good limb state with a new stamp is drawn (the node is alive and not stuck)."""
        self.sequence += 1
        self.good.header.stamp.sec = self.sequence

        def drawn():
            with self.lock:
                return any(m.markers and m.markers[0].header.stamp.sec == self.sequence for m in self.arrays)

        end = time.monotonic() + 5.0
        while time.monotonic() < end and not drawn():
            self.states.publish(self.good)
            time.sleep(0.03)
        assert self.proc.alive() and drawn(), self.proc.output()
        with self.lock:
            self.arrays.clear()


@pytest.fixture
def hostile_link(launch, ros_node):
    return HostileLink(launch("arm_markers", param_files=[MARKER_PARAMS]), ros_node)
