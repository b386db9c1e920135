"""The Cartesian damping D by topic, from outside: stiffness_command's damping field accepted and refused
with reasons, an empty one keeping the D in force, and target_pose re-checking D where the arm would hold.

limb_driver + stiffness_controller as separate processes; this test's node publishes stiffness_command /
target_pose and reads controller_status (its counters, last refusals and target_damping) and the
controller's parameters.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_control.arm_config import ArmConfig
from compliant_arm_control.damping import check_damping_request
from suite_processes import node_config_files

CONFIG = ArmConfig.default()
HOME = np.array(CONFIG.geometry.home_pose, dtype=float)
K_EXP1 = np.diag([175.0, 350.0, 22.6])  # Table 1 experiment 1, SI
D_OK = np.diag([10.0, 10.0, 1.0])
D_TOO_MUCH = np.diag([30.0, 60.0, 2.0])  # refused at K_EXP1: not passive (docs/damping.md)
K_SOFTER = 0.9 * K_EXP1
D_EDGE = 0.999 * check_damping_request(D_OK, CONFIG, K_SOFTER, HOME).max_scale * D_OK
UP = HOME + [0.0, 0.02, 0.0]  # where D_EDGE is beyond the limit (the limb directions turn)


class Link:
    """stiffness_command and target_pose publishers, the latest controller_status, the parameters."""

    def __init__(self, ros_node):
        from geometry_msgs.msg import PoseStamped
        from rclpy.parameter_client import AsyncParameterClient

        from compliant_arm_msgs.msg import CartesianStiffness, ControllerStatus

        self.ros = ros_node
        node = ros_node.node
        self.status = None
        node.create_subscription(ControllerStatus, "controller_status", self._on_status, 10)
        self.command_pub = node.create_publisher(CartesianStiffness, "stiffness_command", 10)
        self.pose_pub = node.create_publisher(PoseStamped, "target_pose", 10)
        self.params = AsyncParameterClient(node, "stiffness_controller")

    def _on_status(self, msg):
        self.status = msg

    def wait(self, predicate, what: str, timeout: float = 10.0) -> None:
        assert self.ros.wait_for(predicate, timeout), f"timed out waiting for {what}; last status {self.summary()}"

    def summary(self) -> str:
        s = self.status
        if s is None:
            return "none"
        return (f"stiffness_command {s.stiffness_command_accepted}/{s.stiffness_command_refused} "
                f"({s.stiffness_command_last_refusal!r}), target_pose {s.target_pose_accepted}/"
                f"{s.target_pose_refused} ({s.target_pose_last_refusal!r}), target_damping {list(s.target_damping)}")

    def command(self, K, damping=None) -> None:
        from compliant_arm_msgs.msg import CartesianStiffness

        msg = CartesianStiffness()
        msg.header.frame_id = "arm_base"
        msg.header.stamp = self.ros.node.get_clock().now().to_msg()
        msg.stiffness = [float(v) for v in np.ravel(K)]
        if damping is not None:
            msg.damping = [float(v) for v in np.ravel(damping)]
        self.command_pub.publish(msg)

    def target_pose(self, pose) -> None:
        from geometry_msgs.msg import PoseStamped

        msg = PoseStamped()
        msg.header.frame_id = "arm_base"
        msg.header.stamp = self.ros.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = float(pose[0]), float(pose[1])
        msg.pose.orientation.z, msg.pose.orientation.w = math.sin(pose[2] / 2.0), math.cos(pose[2] / 2.0)
        self.pose_pub.publish(msg)

    def get(self, name: str) -> list[float]:
        future = self.params.get_parameters([name])
        self.wait(future.done, f"get {name}")
        return list(future.result().values[0].double_array_value)


@pytest.fixture
def link(launch, ros_node):
    limb = launch("limb_driver", param_files=node_config_files("limb_driver"))
    controller = launch("stiffness_controller", param_files=node_config_files("stiffness_controller"),
                        params={"cartesian_stiffness": [float(v) for v in K_EXP1.ravel()]})
    link = Link(ros_node)
    link.wait(lambda: link.status is not None and link.status.cycles > 200
              and link.command_pub.get_subscription_count() >= 1 and link.pose_pub.get_subscription_count() >= 1,
              "the controller running and both topics matched", 40.0)
    link.processes = (limb, controller)
    yield link
    assert limb.alive() and controller.alive(), "a node died"


def test_damping_by_topic_is_validated_like_the_parameter_and_target_poses_recheck_it(link):
    assert not check_damping_request(D_EDGE, CONFIG, K_SOFTER, UP).ok  # the premise of the last step
    assert list(link.status.target_damping) == [0.0] * 9

    link.command(K_EXP1, D_OK)  # accepted: the parameter and the status show it
    link.wait(lambda: link.status.stiffness_command_accepted == 1, "D_OK accepted")
    assert link.get("cartesian_damping") == list(D_OK.ravel())
    link.wait(lambda: list(link.status.target_damping) == list(D_OK.ravel()), "target_damping = D_OK")

    link.command(K_EXP1, D_TOO_MUCH)  # refused with the limit and the scale; D_OK stays
    link.wait(lambda: link.status.stiffness_command_refused == 1, "D_TOO_MUCH refused")
    reason = link.status.stiffness_command_last_refusal
    assert "cartesian_damping" in reason and "would need joint damping" in reason and "scale D by at most" in reason
    assert link.get("cartesian_damping") == list(D_OK.ravel())

    link.command(K_EXP1, [1.0] * 5)  # neither empty nor 9 values
    link.wait(lambda: link.status.stiffness_command_refused == 2, "5 damping values refused")
    assert "damping has 5 values" in link.status.stiffness_command_last_refusal

    link.command(K_SOFTER)  # an old publisher: no damping field, the D in force stays
    link.wait(lambda: link.status.stiffness_command_accepted == 2, "a K-only command accepted")
    assert link.get("cartesian_stiffness") == pytest.approx(list(K_SOFTER.ravel()), rel=1e-12)
    assert link.get("cartesian_damping") == list(D_OK.ravel())
    assert list(link.status.target_damping) == list(D_OK.ravel())

    link.command(K_SOFTER, D_EDGE)  # just within the limit at home ...
    link.wait(lambda: link.status.stiffness_command_accepted == 3, "D at the edge accepted")
    link.target_pose(UP)  # ... and beyond it 2 cm up: the target is refused, the equilibrium stays
    link.wait(lambda: link.status.target_pose_refused == 1, "the target pose refused for its damping")
    reason = link.status.target_pose_last_refusal
    assert "cartesian_damping" in reason and "scale D by at most" in reason, reason
    assert list(link.status.target_pose) == pytest.approx(list(HOME), abs=1e-12)
    link.target_pose(HOME + [0.0, -0.02, 0.0])  # 2 cm down the same D is within the limit
    link.wait(lambda: link.status.target_pose_accepted == 1, "the target pose below home accepted")


_hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-100.0, 100.0),
                     st.sampled_from([0.0, 1e308, -1e308, math.nan, math.inf, 5.0]))


# diagonal D from none to beyond the limit (about 36 N s/m per limb at K_EXP1)
_diagonal = st.lists(st.floats(0.0, 12.0, allow_subnormal=False), min_size=3, max_size=3).map(
    lambda d: np.diag(d).ravel().tolist())


def _counted(status) -> int:
    return status.stiffness_command_accepted + status.stiffness_command_refused + status.stiffness_command_superseded


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(damping=st.one_of(st.lists(_hostile, min_size=0, max_size=12), _diagonal))
def test_hostile_damping_fields_are_each_counted_and_the_status_shows_the_parameter(link, damping):
    before = _counted(link.status)
    link.command(K_EXP1, damping)
    link.wait(lambda: _counted(link.status) >= before + 1, f"the command with damping {damping} to be counted")
    assert _counted(link.status) == before + 1
    shown = link.get("cartesian_damping")
    link.wait(lambda: list(link.status.target_damping) == shown, "controller_status to show the D in force")
    assert all(p.alive() for p in link.processes), "a node died"
