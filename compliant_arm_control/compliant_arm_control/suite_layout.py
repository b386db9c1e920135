"""Which nodes make up the suite and which parameter files each one reads.

One description serves the ROS launch files (full Jazzy installs) and the project's own process
runner (machines without `launch`), so both start the same executables with the same files.
"""
from __future__ import annotations

from dataclasses import dataclass

# Every node reads the arm's geometry and limb constants from this one file first.
SHARED_ARM_PARAMS = ("compliant_arm_control", "arm.yaml")


@dataclass(frozen=True)
class NodeSpec:
    """One node: the executable that runs it and its parameter files, as (package, file in config/)."""

    package: str
    executable: str
    name: str
    config_files: tuple[tuple[str, str], ...]


def _node(package: str, executable: str, own_file: str | None = None) -> NodeSpec:
    files = (SHARED_ARM_PARAMS,) + (((package, own_file),) if own_file else ())
    return NodeSpec(package, executable, executable, files)


def arm_nodes() -> list[NodeSpec]:
    """The nodes that run on a real robot next to its limb drivers."""
    return [
        _node("compliant_arm_control", "wrench_estimator", "wrench_estimator.yaml"),
        _node("compliant_arm_control", "stiffness_controller", "stiffness_controller.yaml"),
        _node("compliant_arm_control", "stiffness_estimator", "stiffness_estimator.yaml"),
    ]


def simulated_arm_nodes() -> list[NodeSpec]:
    """The simulated limbs, mechanism and environment, plus the nodes of a real robot."""
    return [_node("compliant_arm_sim", "limb_driver", "limb_driver.yaml"), *arm_nodes()]


def recorder_node() -> NodeSpec:
    """The rosbag2-compatible MCAP recorder of the suite's topics."""
    return NodeSpec("compliant_arm_analysis", "recorder", "recorder", (SHARED_ARM_PARAMS,))
