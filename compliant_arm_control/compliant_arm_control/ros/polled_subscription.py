"""A subscription that wakes no executor: messages wait in the DDS reader's history until `take_all()`.

rclpy runs one executor dispatch and one Python callback per message. For a 1 kHz JointState that
costs about a quarter of a core on the 2-core machines this suite runs on; a node that only needs
the samples in batches (an estimator fitting every 100 ms, a recorder writing chunks, a driver
reading its latest command once per step) takes them from the reader's queue itself, which costs
less than half of that, raw less than a third (benchmarks/bench_subscription_cpu.py).

The subscription is made on the node's own handle, so remapping, the namespace and the graph
(`ros2 node info`, QoS matching) see it as the node's; only the executor does not.
The queue holds `qos.depth` messages (KEEP_LAST): poll at least every depth / rate seconds.
"""

from __future__ import annotations

from typing import Any

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type


class PolledSubscription:
    """Messages of `topic` taken on demand: `take_all()` -> [(message or bytes, message_info), ...].

    message_info is rmw's: 'source_timestamp' (the publisher's send time) and 'received_timestamp'
    (when DDS received it), both ns of the system clock, so receive times stay exact however late
    the queue is read.
    """

    def __init__(self, node: Any, msg_type: Any, topic: str, qos: QoSProfile, raw: bool = False) -> None:
        check_is_valid_msg_type(msg_type)
        with node.handle:
            self._handle = _rclpy.Subscription(node.handle, msg_type, topic, qos.get_c_qos_profile())
        self.msg_type = msg_type
        self.raw = raw

    def take_all(self) -> list[tuple[Any, dict]]:
        """Every message queued since the last call, oldest first (at most `depth`)."""
        taken = []
        append, take, msg_type, raw = taken.append, self._handle.take_message, self.msg_type, self.raw
        # the loop ends on an empty take: rclpy tells neither how many are queued nor when one arrives
        with self._handle:
            while (item := take(msg_type, raw)) is not None:
                append(item)
        return taken

    def destroy(self) -> None:
        self._handle.destroy_when_not_in_use()
