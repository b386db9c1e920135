"""Start the compliant arm's nodes on a robot: wrench_estimator, stiffness_controller, stiffness_estimator.

    ros2 launch compliant_arm_control arm.launch.py [namespace:=arm] [record:=true bag:=run1]

Every node reads config/arm.yaml (geometry and limb constants) and then its own file in config/.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from compliant_arm_control.suite_layout import arm_nodes, recorder_node


def config_path(package: str, file_name: str) -> str:
    return os.path.join(get_package_share_directory(package), "config", file_name)


def node_action(spec, **extra) -> Node:
    return Node(
        package=spec.package,
        executable=spec.executable,
        name=spec.name,
        namespace=LaunchConfiguration("namespace"),
        parameters=[config_path(p, f) for p, f in spec.config_files],
        output="screen",
        **extra,
    )


def nodes_with_recorder(specs):
    recorder = recorder_node()
    return [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the whole arm"),
        DeclareLaunchArgument("record", default_value="false", description="record the suite's topics"),
        DeclareLaunchArgument("bag", default_value="compliant_arm_bag", description="output bag path"),
        *[node_action(spec) for spec in specs],
        node_action(recorder, arguments=["-o", LaunchConfiguration("bag")],
                    condition=IfCondition(LaunchConfiguration("record"))),
    ]


def generate_launch_description():
    return LaunchDescription(nodes_with_recorder(arm_nodes()))
