"""Deprecated location of the ArmClient: use `from compliant_arm_control import ArmClient`.

The client is ROS-side and lives in compliant_arm_control.ros.client; this name keeps scripts written
against the first release working. Resolved on first use, so this module imports no rclpy itself.
"""

import warnings

_NAMES = ("ArmClient", "ArmState")


def __getattr__(name: str):
    if name in _NAMES:
        warnings.warn("compliant_arm_control.client is deprecated: use `from compliant_arm_control import "
                      f"{name}`", DeprecationWarning, stacklevel=2)
        from . import ros

        return getattr(__import__(f"{ros.__name__}.client", fromlist=[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
