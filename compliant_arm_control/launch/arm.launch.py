"""Start the compliant arm's nodes on a robot: wrench_estimator, stiffness_controller, stiffness_estimator.

    ros2 launch compliant_arm_control arm.launch.py [namespace:=arm] [compose:=true|false]
                                                    [record:=true bag:=run1]

Every node reads config/arm.yaml (geometry and limb constants) and then its own file in config/.
compose:=true (default) runs stiffness_controller and wrench_estimator in one arm_container process
(suite_layout.CONTROL_PROCESS; add your driver node to it through the compliant_arm.nodes entry points);
compose:=false gives every node a process of its own.
publication_mode:=SYNCHRONOUS (default) or ASYNCHRONOUS: rmw_fastrtps's publication mode of the container
(RMW_FASTRTPS_PUBLICATION_MODE, unless the environment of `ros2 launch` sets it). ASYNCHRONOUS keeps
the writes to other processes' shared-memory ports off the loop's thread, and is what the suite's runner
gives a container at a real-time priority; `ros2 launch` starts it at normal priority, where the
asynchronous hand-off costs the in-process loop more than it saves (docs/soak.md). Use it with a
real-time priority (a `chrt -f 20` prefix, docs/scheduling.md).
observer_transport:=shm or udp: how the observers (stiffness_estimator, arm_markers, the recorder) receive
the loop's topics. udp gives them config/fastdds_udp_loopback.xml (FASTRTPS_DEFAULT_PROFILES_FILE, unless
the environment of `ros2 launch` sets it): the loop's writers then reach them by UDP sendto() instead of
their shared-memory ports, whose mutex and health check can stall a writer; the container keeps shared
memory. The default is suite_layout.DEFAULT_OBSERVER_TRANSPORT (docs/soak.md has the measurements).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import (
    AndSubstitution,
    EnvironmentVariable,
    EqualsSubstitution,
    LaunchConfiguration,
    NotSubstitution,
)
from launch_ros.actions import Node

from compliant_arm_control.suite_layout import (
    DEFAULT_OBSERVER_TRANSPORT,
    OBSERVER_TRANSPORTS,
    OBSERVERS,
    PROFILE_VARIABLE,
    UDP_LOOPBACK_PROFILE,
    arm_nodes,
    processes,
    recorder_node,
    separate_process,
)

PUBLICATION_MODE = "RMW_FASTRTPS_PUBLICATION_MODE"


def config_path(package: str, file_name: str) -> str:
    return os.path.join(get_package_share_directory(package), "config", file_name)


def process_action(proc, **extra) -> Node:
    """A launch_ros Node for a ProcessSpec; a container gets no name (its nodes keep their own)."""
    kwargs = dict(
        package=proc.package,
        executable=proc.executable,
        namespace=LaunchConfiguration("namespace"),
        parameters=[config_path(p, f) for p, f in proc.config_files],
        output="screen",
    )
    if proc.name is not None:
        kwargs["name"] = proc.name
    if proc.arguments:
        kwargs["arguments"] = list(proc.arguments)
    if proc.real_time_environment:
        # the publication mode of the launch argument, unless the caller's environment sets it
        kwargs["additional_env"] = {PUBLICATION_MODE: EnvironmentVariable(
            PUBLICATION_MODE, default_value=LaunchConfiguration("publication_mode"))}
    kwargs.update(extra)
    return Node(**kwargs)


def observer_actions(proc, when=None, **extra) -> list[Node]:
    """An observer process (suite_layout.OBSERVERS) twice, under `when` (a launch configuration, or
    None: always): with the UDP-loopback profile for observer_transport:=udp, without it otherwise."""
    udp = EqualsSubstitution(LaunchConfiguration("observer_transport"), "udp")
    profile = {PROFILE_VARIABLE: EnvironmentVariable(PROFILE_VARIABLE,
                                                     default_value=config_path(*UDP_LOOPBACK_PROFILE))}
    both = (lambda c: c) if when is None else (lambda c: AndSubstitution(when, c))
    return [process_action(proc, condition=IfCondition(both(udp)), additional_env=profile, **extra),
            process_action(proc, condition=IfCondition(both(NotSubstitution(udp))), **extra)]


def layout_actions(specs):
    """Both layouts, each under its condition; processes common to both unconditionally (an observer
    under its transport's condition)."""
    compose = LaunchConfiguration("compose")
    separate, composed = processes(specs, compose=False), processes(specs, compose=True)
    actions = []
    for p in separate:
        if p in composed:
            actions += observer_actions(p) if p.executable in OBSERVERS else [process_action(p)]
        else:
            actions.append(process_action(p, condition=UnlessCondition(compose)))
    actions += [process_action(p, condition=IfCondition(compose)) for p in composed if p not in separate]
    return actions


def nodes_with_recorder(specs):
    return [
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the whole arm"),
        DeclareLaunchArgument("compose", default_value="true",
                              description="run the control loop's nodes in one arm_container process"),
        DeclareLaunchArgument("publication_mode", default_value="SYNCHRONOUS",
                              description="the container's RMW_FASTRTPS_PUBLICATION_MODE: ASYNCHRONOUS "
                                          "with a real-time priority, SYNCHRONOUS without"),
        DeclareLaunchArgument("observer_transport", default_value=DEFAULT_OBSERVER_TRANSPORT,
                              choices=list(OBSERVER_TRANSPORTS),
                              description="how stiffness_estimator, arm_markers and the recorder receive: "
                                          "shm (shared memory) or udp (config/fastdds_udp_loopback.xml)"),
        DeclareLaunchArgument("record", default_value="false", description="record the suite's topics"),
        DeclareLaunchArgument("bag", default_value="compliant_arm_bag", description="output bag path"),
        *layout_actions(specs),
        *observer_actions(separate_process(recorder_node()), when=LaunchConfiguration("record"),
                          arguments=["-o", LaunchConfiguration("bag")]),
    ]


def generate_launch_description():
    return LaunchDescription(nodes_with_recorder(arm_nodes()))
