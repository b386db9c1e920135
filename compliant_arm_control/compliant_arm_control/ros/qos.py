"""QoS of the suite's topics."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

# History of the 1 kHz publishers: 100 ms, so a recorder that stalls briefly still gets every sample
# (reliable keep-last drops what a slow reader has not acknowledged once the history is full).
PUBLISHER_HISTORY = 100


def limb_qos(depth: int = 10) -> QoSProfile:
    """QoS of limb_states / actuator_setpoints and the 1 kHz derived topics: reliable, volatile.

    Subscriptions keep 10 (the controller wants fresh states, not a backlog); publishers pass
    PUBLISHER_HISTORY.
    """
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
