"""Kinematics, stiffness mapping and control of the compliant parallel arm; its nodes and its client.

`from compliant_arm_control import ArmClient` is the client's public import. It is resolved on first
use, so importing the package (or any of its pure modules) does not import rclpy.
"""

_ROS_EXPORTS = {"ArmClient": "compliant_arm_control.ros.client", "ArmState": "compliant_arm_control.ros.client"}
__all__ = sorted(_ROS_EXPORTS)


def __getattr__(name: str):
    if name in _ROS_EXPORTS:
        import importlib

        return getattr(importlib.import_module(_ROS_EXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
