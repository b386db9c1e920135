"""Start the whole suite against the simulated arm: limb_driver plus the nodes of arm.launch.py.

    ros2 launch compliant_arm_sim simulated_arm.launch.py [namespace:=arm] [compose:=true|false]
                                                          [record:=true bag:=run1]
                                                          [observer_transport:=shm|udp]

compose:=true (default): limb_driver, stiffness_controller and wrench_estimator in one arm_container.
The other arguments are arm.launch.py's.
"""
import importlib.util
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription

from compliant_arm_control.suite_layout import simulated_arm_nodes


def _arm_launch_module():
    # Reuse the robot launch file's helpers so both files build nodes the same way.
    path = os.path.join(get_package_share_directory("compliant_arm_control"), "launch", "arm.launch.py")
    spec = importlib.util.spec_from_file_location("compliant_arm_arm_launch", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def generate_launch_description():
    return LaunchDescription(_arm_launch_module().nodes_with_recorder(simulated_arm_nodes()))
