"""limb_driver's `contact` and `base_error` environments over ROS, against independent statics.

The real limb_driver runs as a separate process with its actuators at rest (r = 0: the passive arm,
springs K_act only; no controller is needed for a static check). The environment is switched at run
time through the parameter service; the test pushes with `sim/external_wrench` and reads `sim/ee_pose`
and `limb_states`. Expected poses are computed here, by hand, from the square arm of side a = 0.508 m
(ground pivots G1 = (a, 0), G3 = (0, 0); moving pivots P1, P2 at +-a/2 on the moving link; limbs
G1-P1, G1-P2, G3-P2) and the environment parameters: the static equilibrium is the minimum of the
total potential energy (limb springs + wall or grasp springs - work of the external wrench), found
with scipy. Nothing of the simulator's or the controller's own code is used for an expected value.
"""
from __future__ import annotations

import math
import threading
from collections import deque

import numpy as np
from scipy.optimize import curve_fit, minimize

# ---- a square arm with the limb constants of Sugar & Kumar 2002, written out by hand -----------------
A_SIDE = 0.508  # [m]
GROUND = np.array([[A_SIDE, 0.0], [A_SIDE, 0.0], [0.0, 0.0]])  # G1, G1, G3 in arm_base
MOVING = np.array([[A_SIDE / 2, 0.0], [-A_SIDE / 2, 0.0], [-A_SIDE / 2, 0.0]])  # P1, P2, P2 in the EE frame
HOME = np.array([A_SIDE / 2, A_SIDE, 0.0])
FREE_LENGTH = np.array([A_SIDE, A_SIDE * math.sqrt(2.0), A_SIDE])  # r = 0 at home: springs unloaded
K_ACT = 1751.0  # [N/m]
COUNT = 5.08e-6  # encoder step [m]
LIMBS = ["limb_1", "limb_2", "limb_3"]


def rotation(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def pivots_in_base(pose, points=MOVING):
    """End-effector points (EE frame) in arm_base at pose (x, y, theta)."""
    return pose[:2] + points @ rotation(pose[2]).T


def limb_lengths(pose):
    return np.linalg.norm(pivots_in_base(pose) - GROUND, axis=1)


def limb_jacobian_transpose(pose):
    """Columns d l_i / d X = (u_i, r_i x u_i): the force transmission of each limb (Sugar & Kumar 2002, eq 41)."""
    r = MOVING @ rotation(pose[2]).T
    u = pivots_in_base(pose) - GROUND
    u /= np.linalg.norm(u, axis=1)[:, None]
    return np.vstack([u[:, 0], u[:, 1], r[:, 0] * u[:, 1] - r[:, 1] * u[:, 0]])


def arm_energy(pose):
    return 0.5 * K_ACT * np.sum((limb_lengths(pose) - FREE_LENGTH) ** 2)


def equilibrium(wrench, environment_energy=lambda pose: 0.0):
    """Pose minimising limb springs + environment - W.X (theta scaled so every axis is ~mm-sized)."""
    scale = np.array([1.0, 1.0, 1.0 / A_SIDE])

    def total(z):
        pose = HOME + z * scale
        return arm_energy(pose) + environment_energy(pose) - np.dot(wrench, pose - HOME)

    result = minimize(total, np.zeros(3), method="Nelder-Mead",
                      options={"xatol": 1e-10, "fatol": 1e-14, "maxiter": 20000, "maxfev": 40000})
    assert result.success, result.message
    return HOME + result.x * scale


def wall_penetrations(pose, wall_point, wall_normal, points):
    """Depth of each contact point behind the wall, along -normal [m] (negative: clear of it)."""
    n = np.asarray(wall_normal, float) / np.linalg.norm(wall_normal)
    return (np.asarray(wall_point) - pivots_in_base(pose, points)) @ n


def wall_energy(pose, stiffness, **wall):
    pen = wall_penetrations(pose, **wall)
    return 0.5 * stiffness * np.sum(np.maximum(pen, 0.0) ** 2)


def wall_wrench(pose, stiffness, wall_point, wall_normal, points):
    """Static wall wrench on the end effector at the reference point (unilateral springs, arm_base)."""
    n = np.asarray(wall_normal, float) / np.linalg.norm(wall_normal)
    r = points @ rotation(pose[2]).T
    f = stiffness * np.maximum(wall_penetrations(pose, wall_point, n, points), 0.0)
    return np.array([np.sum(f) * n[0], np.sum(f) * n[1], np.sum(f * (r[:, 0] * n[1] - r[:, 1] * n[0]))])


def fixture_seen_from_displaced_base(fixture, error):
    """Pose in arm_base of a world-fixed fixture when the base is off by error = (ex, ey, phi):
    fixture_base = error^-1 * fixture (planar rigid transforms)."""
    rt = rotation(error[2]).T
    xy = rt @ (np.asarray(fixture[:2]) - np.asarray(error[:2]))
    return np.array([xy[0], xy[1], fixture[2] - error[2]])


def assert_within(actual, expected, tolerance):
    """|actual - expected| <= tolerance per axis (x, y, theta or per limb)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    off = np.abs(actual - expected)
    assert np.all(off <= np.asarray(tolerance)), f"actual {actual} expected {expected}: off by {off} > {tolerance}"


class Link:
    """Test-side topics and parameter client of one limb_driver."""

    def __init__(self, ros_node, proc):
        from geometry_msgs.msg import PoseStamped, WrenchStamped
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        self.ros_node, self.proc = ros_node, proc
        qos = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
        self.states: deque = deque(maxlen=20000)  # (stamp_ns, names, lengths, efforts)
        self.poses: deque = deque(maxlen=5000)  # (stamp_ns, frame, x, y, theta)
        self._lock = threading.Lock()
        node = ros_node.node
        node.create_subscription(JointState, "limb_states", self._on_state, qos)
        node.create_subscription(PoseStamped, "sim/ee_pose", self._on_pose, qos)
        self.wrench_pub = node.create_publisher(WrenchStamped, "sim/external_wrench", qos)
        self.params = AsyncParameterClient(node, "limb_driver")
        self._wrench_type = WrenchStamped
        self.wrench = np.zeros(3)
        up = ros_node.wait_for(lambda: (len(self.states) > 50 and len(self.poses) > 5
                                        and self.wrench_pub.get_subscription_count() > 0) or not proc.alive(), 40.0)
        assert up and proc.alive(), f"limb_driver did not come up:\n{proc.output()}"
        assert self.params.wait_for_services(timeout_sec=10.0), "limb_driver offers no parameter services"

    def _on_state(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self._lock:
            self.states.append((stamp, list(msg.name), np.array(msg.position), np.array(msg.effort)))

    def _on_pose(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        q = msg.pose.orientation
        with self._lock:
            self.poses.append((stamp, msg.header.frame_id, msg.pose.position.x, msg.pose.position.y,
                               2.0 * math.atan2(q.z, q.w)))

    def set_parameters(self, **values):
        """Set environment parameters in one request (dots written as __); returns (ok, reason) of each."""
        from rclpy.parameter import Parameter

        future = self.params.set_parameters([Parameter(k.replace("__", "."), value=v) for k, v in values.items()])
        assert self.ros_node.wait_for(future.done, 10.0), f"setting {values} was not answered"
        return [(r.successful, r.reason) for r in future.result().results]

    def send_wrench(self, wrench):
        msg = self._wrench_type()
        msg.header.frame_id = "arm_base"
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.torque.z = (float(v) for v in wrench)
        self.wrench_pub.publish(msg)
        self.wrench = np.asarray(wrench, float)

    def ramp_wrench(self, target, seconds=1.0, steps=50):
        """Blend the held wrench to target over `seconds` (quasi-static: no step to ring the 2.4 Hz mode)."""
        start, target = self.wrench.copy(), np.asarray(target, float)
        for i in range(1, steps + 1):
            s = i / steps
            self.send_wrench(start + (3 * s * s - 2 * s ** 3) * (target - start))
            self.ros_node.wait_for(lambda: False, seconds / steps)

    def last_stamp(self):
        with self._lock:
            return self.poses[-1][0]

    def wait_sim(self, seconds):
        """Wait until `seconds` of simulated time (pose stamps) have passed; returns the start stamp."""
        start = self.last_stamp()
        done = self.ros_node.wait_for(lambda: self.last_stamp() - start >= seconds * 1e9 or not self.proc.alive(),
                                      60.0)
        assert done and self.proc.alive(), f"limb_driver stopped:\n{self.proc.output()}"
        return start

    def poses_since(self, stamp):
        with self._lock:
            return [p for p in self.poses if p[0] > stamp]

    def settled_below(self, max_spread, seconds=1.0, extra_s=8):
        """settled(seconds) once the pose's spread over it is below `max_spread`, waiting up to `extra_s`
        more seconds of simulated time: ramp_wrench's messages are paced by the wall clock, and when the
        driver stalls on a busy machine (simulated time stops) it takes the stall's messages at once, a step
        of the ramp that makes the arm ring longer."""
        result = self.settled(seconds)
        for _ in range(extra_s):
            if result[1].max() < max_spread:
                break
            self.wait_sim(1.0)
            result = self.settled(seconds)
        return result

    def settled(self, seconds=1.0):
        """Mean pose and mean limb efforts and lengths over the last `seconds` of simulated time."""
        since = self.last_stamp() - seconds * 1e9
        recent = self.poses_since(since)
        assert all(p[1] == "arm_base" for p in recent)
        poses = np.array([p[2:] for p in recent])
        with self._lock:
            states = [s for s in self.states if s[0] > since]
        assert len(poses) > 10 and len(states) > 100, "too few samples got through"
        assert all(s[1] == LIMBS for s in states)
        return (poses.mean(axis=0), np.ptp(poses, axis=0), np.mean([s[2] for s in states], axis=0),
                np.mean([s[3] for s in states], axis=0))


def start_driver(launch, ros_node):
    # a large catch-up: after a stall on a busy machine the driver runs the missed steps rather than
    # skipping time, so the stamps stay simulated time (fits and settling times are in simulated seconds)
    proc = launch("limb_driver", params={"max_catch_up_steps": 1000, "pose_rate": 100.0})
    return Link(ros_node, proc)


def test_contact_wall_stops_the_end_effector_at_the_equilibrium_of_arm_and_wall_and_never_pulls(launch, ros_node):
    driver = start_driver(launch, ros_node)
    # a wall 1 cm above home, facing down (free side y < 0.518), touched at the two moving pivots; a
    # soft wall (2 x 2000 N/m against the arm's K_yy = 4377.5 N/m) so that both springs matter
    wall = {"wall_point": [A_SIDE / 2, A_SIDE + 0.01], "wall_normal": [0.0, -1.0],
            "points": np.array([[A_SIDE / 2, 0.0], [-A_SIDE / 2, 0.0]])}
    k_wall = 2000.0
    results = driver.set_parameters(contact__wall_point=wall["wall_point"], contact__wall_normal=wall["wall_normal"],
                                    contact__points=wall["points"].ravel().tolist(), contact__stiffness=k_wall,
                                    contact__damping=200.0, environment__mode="contact")
    assert all(ok for ok, _ in results), results

    # push up into the wall: 80 N is more than the 43.8 N the arm alone needs to close the 1 cm gap
    push = np.array([0.0, 80.0, 0.0])
    driver.ramp_wrench(push)
    driver.wait_sim(3.0)
    pose, spread, lengths, efforts = driver.settled_below(1e-4)

    def energy(p):
        return wall_energy(p, k_wall, **wall)

    expected = equilibrium(push, energy)
    free_arm = equilibrium(push)
    # linear cross-check by hand: K = K_act B B^T at home (Sugar & Kumar 2002, eq 34; columns (0, 1, a/2),
    # (-1, 1, -a/2)/sqrt 2, (0, 1, -a/2)) in parallel with the wall's 2 k_wall in y and 2 k_wall (a/2)^2 in
    # theta (both resist the same displacement), loaded by F + the wall's preload k_wall gap per point; the
    # frictionless wall lets x follow the arm's x-y coupling. The exact statics differ by the geometric
    # nonlinearity at ~2 cm (2 %)
    h = A_SIDE / 2
    k_arm = K_ACT * np.array([[0.5, -0.5, h / 2], [-0.5, 2.5, -h / 2], [h / 2, -h / 2, 2.5 * h * h]])
    k_contact = k_wall * np.diag([0.0, 2.0, 2.0 * h * h])
    linear = np.linalg.solve(k_arm + k_contact, push + [0.0, 2.0 * k_wall * 0.01, 0.0])
    # (x, where the diagonal limb alone is stiff, 11 %: the compressed vertical limbs soften it by ~F/l)
    assert abs((expected[1] - HOME[1]) / linear[1] - 1.0) < 0.03
    assert abs((expected[0] - HOME[0]) / linear[0] - 1.0) < 0.15
    # the wall is really in the way: the free arm would go 4.5 mm further
    assert free_arm[1] - expected[1] > 0.004
    # settled: y and theta are damped by the wall, x (along the frictionless wall: bearing damping only)
    # still rings by a few tens of um peak to peak 3 s after the ramp
    assert spread.max() < 1e-4, spread
    # where the statics say: x to 10 um (the mean over 1 s of that ringing), y and theta (wall-damped) to
    # 2 um and 1e-5 rad (2.5 um at the 0.254 m lever of the contact points)
    assert_within(pose, expected, [1e-5, 2e-6, 1e-5])
    # the encoders measure the lengths of that pose (to a count and the residual motion)
    np.testing.assert_allclose(lengths, limb_lengths(pose), atol=COUNT + 2e-5)
    # and the limb forces balance the push minus the wall's reaction (-B F = W at rest, eq 41): the wall
    # carries what the arm does not; 2 % of the forces (the settling residual and the wall's rate term)
    wall_force = wall_wrench(pose, k_wall, **wall)
    assert wall_force[1] < -15.0  # the wall pushes back down by ~23 N (2 x 2000 N/m x 5.7 mm)
    balance = -limb_jacobian_transpose(pose) @ efforts
    assert_within(balance, push + wall_force, [1.0, 1.6, 0.05])

    # pull away: the wall does not hold on (unilateral): the arm settles where the free arm would
    pull = np.array([0.0, -20.0, 0.0])
    driver.ramp_wrench(pull, seconds=2.5, steps=100)
    driver.wait_sim(3.0)
    pose, spread, lengths, efforts = driver.settled_below(2e-4, 2.0)
    expected = equilibrium(pull)
    assert np.all(wall_penetrations(pose, **wall) < -0.01)  # clear of the wall by more than the gap
    # without the wall only the arm's bearing damping acts: the 2.4 Hz mode decays with tau 1.7 s; after
    # the smooth 2.5 s ramp it rings by ~40 um peak to peak (0.7 mm after a 1 s ramp), and its mean over
    # 2 s (about five periods) is the equilibrium to amplitude / (pi f T) ~ 2 um: 10 um and 5e-5 rad
    assert spread.max() < 2e-4, spread
    assert_within(pose, expected, [1e-5, 1e-5, 5e-5])
    balance = -limb_jacobian_transpose(pose) @ efforts
    assert_within(balance, pull, [0.5, 0.5, 0.05])  # no wall force: the push alone


def test_base_error_displaces_the_held_pose_as_the_error_says_and_a_moving_error_oscillates_at_its_frequency(
        launch, ros_node):
    driver = start_driver(launch, ros_node)
    error = np.array([0.01, -0.005, 0.02])
    grasp_k, grasp_c = np.array([1.0e5, 1.0e5, 5.0e3]), [600.0, 600.0, 30.0]
    results = driver.set_parameters(base_error__pose=error.tolist(), base_error__ramp_time=1.0,
                                    base_error__coupling_stiffness=grasp_k.tolist(),
                                    base_error__coupling_damping=grasp_c, base_error__amplitude=[0.0, 0.0, 0.0],
                                    environment__mode="base_error")
    assert all(ok for ok, _ in results), results
    driver.wait_sim(2.5)  # 1 s ramp, then the heavily damped grasp (600 N s/m) settles within 0.5 s
    pose, spread, _, _ = driver.settled(0.5)
    # the fixture was grasped at home (the pose on entry); seen from the displaced base it sits at
    # error^-1 * home; the arm's springs pull the end effector back from it by K_arm / (K_arm + K_grasp)
    target = fixture_seen_from_displaced_base(HOME, error)

    def grasp(p):
        return 0.5 * np.sum(grasp_k * (target - p) ** 2)

    expected = equilibrium(np.zeros(3), grasp)
    # what the error says, by hand: a base moved by +1 cm in x sees the fixture 1 cm further in -x,
    # rotated by -phi about the base origin (the 0.508 m lever of y makes the +1 cm in x from phi = 0.02)
    assert abs(target[0] - (HOME[0] - 0.01 + 0.02 * A_SIDE)) < 2e-4 and abs(target[2] + 0.02) < 1e-12
    assert spread.max() < 1e-5, spread
    # the grasp is 20-100 times stiffer than the arm in x and y, so the pose is the target to ~1e-4; theta:
    # K_theta = 282 N m/rad against 5000 N m/rad holds it 5 % short of the error. The grasp is heavily
    # damped (no residual motion above): the statics to 2 um and 1e-5 rad
    assert_within(pose, expected, [2e-6, 2e-6, 1e-5])
    assert abs((pose[2] - HOME[2]) / (target[2] - HOME[2]) - 5000.0 / (5000.0 + 282.4)) < 0.01

    # the base starts to sway along x at 0.8 Hz, 4 mm about the error. A parameter change re-enters the
    # mode: the fixture is grasped again where the end effector is now and the error ramps in again, so
    # only the sway (amplitude, frequency) is compared, not the offset
    amplitude, frequency = 0.004, 0.8
    results = driver.set_parameters(base_error__amplitude=[amplitude, 0.0, 0.0],
                                    base_error__frequency=[frequency, 0.3, 0.25])
    assert all(ok for ok, _ in results), results
    driver.wait_sim(1.2)  # past the 1 s ramp
    start = driver.wait_sim(4.0)
    window = driver.poses_since(start)
    stamps, poses = np.array([p[0] for p in window]), np.array([p[2:] for p in window])
    t = (stamps - stamps[0]) * 1e-9
    assert len(t) > 200, "too few sim/ee_pose samples got through"

    def sine(tt, a, f, phase, offset):
        return a * np.sin(2 * math.pi * f * tt + phase) + offset

    # a least-squares sine over 3.2 periods on the stamps (simulated time), started from 8 phases, best kept
    guesses = [(amplitude, frequency, ph, poses[:, 0].mean()) for ph in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    fits = [curve_fit(sine, t, poses[:, 0], p0=g, maxfev=5000)[0] for g in guesses]
    a_fit, f_fit, _, _ = min(fits, key=lambda p: np.sum((sine(t, *p) - poses[:, 0]) ** 2))
    # the frequency: noise-free samples on exact simulated time, so only the fit's model error limits it
    # (the end effector lags the grasp a little, the arm's lightly damped modes add ~um): 1 %
    assert abs(f_fit / frequency - 1.0) < 0.01, f_fit
    # the amplitude: 0.8 Hz is far below the grasp's mode (sqrt(1e5 / ~2.9 kg) ~ 30 Hz), so the quasi-static
    # share of the grasp in x (K_grasp / (K_grasp + ~K_xx)) applies: from the statics at +-amplitude, 2 %
    plus = equilibrium(np.zeros(3), lambda p: 0.5 * np.sum(grasp_k * (target + [amplitude, 0, 0] - p) ** 2))
    minus = equilibrium(np.zeros(3), lambda p: 0.5 * np.sum(grasp_k * (target - [amplitude, 0, 0] - p) ** 2))
    assert abs(abs(a_fit) / ((plus[0] - minus[0]) / 2) - 1.0) < 0.02, a_fit
