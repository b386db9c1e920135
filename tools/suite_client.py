"""The demo's, the soak's and the bag script's handle on a running suite: parameter clients and live topics."""
from __future__ import annotations

import time


class SuiteClient:
    """A ROS node of its own that sets the suite's parameters and watches its topics."""

    def __init__(self, domain_id: int, name: str, watch_topics: bool = True, signal_handlers: bool = True):
        """`watch_topics`: count limb_states and keep the last stiffness_estimate; `signal_handlers`:
        False leaves SIGINT/SIGTERM to the caller (rclpy installs its own otherwise)."""
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from compliant_arm_msgs.msg import StiffnessEstimate

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=None if signal_handlers else SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.clients = {
            name: AsyncParameterClient(self.node, name) for name in ("stiffness_controller", "limb_driver")
        }
        self.limb_states = 0
        self.estimate = None
        self._limb_sub = None
        if watch_topics:
            self._limb_sub = self.node.create_subscription(JointState, "limb_states", self._on_limb_states, 10)
            self.node.create_subscription(StiffnessEstimate, "stiffness_estimate", self._on_estimate, 10)

    def stop_counting_limb_states(self) -> None:
        """Unsubscribe from the 1 kHz limb_states once the suite is up: on 2 cores every extra
        Python subscriber at 1 kHz takes CPU from the control loop."""
        if self._limb_sub is not None:
            self.node.destroy_subscription(self._limb_sub)
            self._limb_sub = None

    def _on_limb_states(self, _msg):
        self.limb_states += 1

    def _on_estimate(self, msg):
        self.estimate = msg

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))

    def wait_for(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not predicate():
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def set_parameter(self, node: str, name: str, value, timeout: float = 5.0):
        """(successful, reason) of setting `name` on `node` through its parameter service."""
        from rclpy.parameter import Parameter

        client = self.clients[node]
        if not client.wait_for_services(timeout_sec=timeout):
            return False, f"{node} offers no parameter services"
        future = client.set_parameters([Parameter(name, value=value)])
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            return False, f"{node} did not answer within {timeout} s"
        result = future.result().results[0]
        return result.successful, result.reason

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
