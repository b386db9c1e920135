"""ROS side shared by the control nodes: declare the `arm.*` parameters (config/arm.yaml) -> ArmConfig; spin."""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable
from typing import Any

from .arm_config import PARAMETER_NAMES, ArmConfig
from .controller_parameters import ParameterSpec, declare_parameters

# Units and meaning of each shared arm parameter, as `ros2 param describe` shows them.
_ARM_DESCRIPTIONS = {
    "ground_pivots": ("Ground pivot (x, y) of limbs 1..3 in arm_base, 6 values.", "m"),
    "moving_pivots": ("Moving pivot (x, y) of limbs 1..3 in the end-effector frame, 6 values.", "m"),
    "home_pose": ("Home pose X = (x, y, theta) in arm_base.", "m, m, rad"),
    "spring_stiffness": ("Series spring stiffness K_act of limbs 1..3.", "N/m"),
    "free_length": ("Free length d of limbs 1..3 (l = r + d at zero force).", "m"),
    "stroke": ("Actuator position limits [r_min, r_max].", "m"),
    "max_speed": ("Actuator speed limit.", "m/s"),
    "end_mass": ("Mass m1 at the end of a limb.", "kg"),
    "bearing_damping": ("Linear-bearing damping b1.", "N s/m"),
    "servo_mass": ("Ball screw and spring assembly mass m2.", "kg"),
    "servo_damping": ("Servo damping b2.", "N s/m"),
    "servo_stiffness": ("Servo stiffness K2.", "N/m"),
    "effector_mass": ("Mass of the rigid end effector.", "kg"),
    "effector_inertia": ("Inertia of the end effector about the reference point.", "kg m^2"),
    "encoder_resolution": ("Encoder step of the limb length / spring deflection.", "m"),
}


def arm_parameter_specs(defaults: ArmConfig | None = None) -> tuple[ParameterSpec, ...]:
    """Read-only specs `arm.<name>` with the defaults of `defaults` (the square arm if None)."""
    values = (defaults or ArmConfig.default()).to_parameters()
    specs = []
    for name in PARAMETER_NAMES:
        text, units = _ARM_DESCRIPTIONS[name]
        value = values[name]
        kind = "double_array" if isinstance(value, list) else "double"
        specs.append(
            ParameterSpec(f"arm.{name}", kind, value, text + " Shared by all nodes (config/arm.yaml).",
                          units=units, read_only=True)
        )
    return tuple(specs)


def declare_arm_config(node: Any) -> ArmConfig:
    """Declare every `arm.*` parameter on `node` and return the ArmConfig they describe.

    Raises ArmConfigError (a ValueError) naming the parameter when a value has the wrong shape.
    """
    values = declare_parameters(node, arm_parameter_specs())
    return ArmConfig.from_parameters({name[len("arm."):]: value for name, value in values.items()})


# History of the 1 kHz publishers: 100 ms, so a recorder that stalls briefly still gets every sample
# (reliable keep-last drops what a slow reader has not acknowledged once the history is full).
PUBLISHER_HISTORY = 100


def set_stamp(header: Any, stamp_ns: int) -> None:
    """Write a stamp in ns into `header` in place (no new Time per 1 kHz message); floor division keeps
    nanosec in [0, 1e9) below zero too."""
    header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)


def limb_qos(depth: int = 10):
    """QoS of limb_states / actuator_setpoints and the 1 kHz derived topics: reliable, volatile.

    Subscriptions keep 10 (the controller wants fresh states, not a backlog); publishers pass
    PUBLISHER_HISTORY.
    """
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def spin_node(node_factory: Callable[[], Any], args: list[str] | None = None) -> int:
    """Run a node on an EventsExecutor until shutdown; a bad configuration exits 1 with its reason."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    rclpy.init(args=args)
    try:
        node = node_factory()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    # Everything built so far lives as long as the node: take it out of the cyclic GC, whose full pass over
    # it (rclpy, numpy: ~36k objects) took 12-16 ms on a 2-core machine, longer than limb_states'
    # 10-sample queue lasts at 1 kHz.
    gc.collect()
    gc.freeze()
    executor = EventsExecutor()
    executor.add_node(node)
    try:
        # spin_once in a loop: EventsExecutor.spin() of rclpy 7.1 leaves service requests (the
        # parameter services) unanswered and does not return on SIGINT.
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
