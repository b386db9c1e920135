"""Which nodes make up the suite, which parameter files each one reads, and how they map onto processes.

One description serves the ROS launch files (full Jazzy installs) and the project's own process
runner (machines without `launch`), so both start the same executables with the same files.
Composed layout (`compose:=true`): the nodes of the 1 kHz loop and its direct consumer share one
`arm_container` process (CONTROL_PROCESS); the observers (stiffness_estimator, whose fits take
milliseconds of the interpreter lock, arm_markers and the recorder) keep processes of their own, so they never
delay the loop. The control process publishes asynchronously at a real-time priority
(CONTROL_PROCESS_ENVIRONMENT); the observers receive over UDP loopback (OBSERVERS,
DEFAULT_OBSERVER_TRANSPORT), the control process over shared memory.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

# Every node reads the arm's geometry and limb constants from this one file first.
SHARED_ARM_PARAMS = ("compliant_arm_control", "arm.yaml")
# Nodes that share the control process in the composed layout, in start order.
CONTROL_PROCESS = ("limb_driver", "stiffness_controller", "wrench_estimator")
CONTAINER = ("compliant_arm_control", "arm_container")
# A Fast DDS profile (a file of config/, for FASTRTPS_DEFAULT_PROFILES_FILE): user data over UDP on
# 127.0.0.1 instead of shared memory, so that no publish() waits on a reader process's shared-memory
# port. For the observers only (below): for every process, the soak's parameter flood cost the loop
# more than it saved (docs/soak.md).
UDP_LOOPBACK_PROFILE = ("compliant_arm_control", "fastdds_udp_loopback.xml")
PROFILE_VARIABLE = "FASTRTPS_DEFAULT_PROFILES_FILE"
# The observers: processes that read the loop's topics and are no part of the loop. Given the UDP
# profile (observer transport "udp"), they announce UDP locators only, so the loop's writers reach them
# by sendto() (no reader's port mutex, no port check when one joins), while the container and the
# parameter clients keep shared memory among themselves. The default since the 3-minute soaks of
# 2026-12-18 (docs/soak.md): no 329 ms join stall, no answer over 2 ms, against one stall and 2 with
# the observers on shared memory.
OBSERVERS = ("stiffness_estimator", "arm_markers", "recorder")
OBSERVER_TRANSPORTS = ("shm", "udp")
DEFAULT_OBSERVER_TRANSPORT = "udp"
# The environment of the control process. rmw_fastrtps's asynchronous publication: publish() queues
# the sample and Fast DDS's sender thread (dds.asyn.*, at the process's priority) delivers it, to the
# in-process readers and to other processes' shared-memory ports. A synchronous publish() waited, in
# the loop's thread, on a reader process's port mutex (no priority inheritance); now only a wait
# longer than one period reaches the loop (the sender holds the writer's mutex while it sends).
# Only where the process runs at a real-time priority: at normal priority the sender thread's
# hand-off cost the in-process loop a 4.5 ms p99 (docs/soak.md). The caller's own value wins.
CONTROL_PROCESS_ENVIRONMENT = (("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS"),)


@dataclass(frozen=True)
class NodeSpec:
    """One node: the executable that runs it and its parameter files, as (package, file in config/)."""

    package: str
    executable: str
    name: str
    config_files: tuple[tuple[str, str], ...]


@dataclass(frozen=True)
class ProcessSpec:
    """One process to start: an executable, its arguments, its parameter files and the nodes it runs.
    `name` is the node name to give (None for a container, whose nodes keep their own names);
    `real_time_environment` the (variable, value) pairs it starts with when it runs at a real-time
    priority, where the caller's environment has none."""

    package: str
    executable: str
    name: str | None
    arguments: tuple[str, ...]
    config_files: tuple[tuple[str, str], ...]
    nodes: tuple[str, ...]
    real_time_environment: tuple[tuple[str, str], ...] = ()


def _node(package: str, executable: str, own_file: str | None = None) -> NodeSpec:
    files = (SHARED_ARM_PARAMS,) + (((package, own_file),) if own_file else ())
    return NodeSpec(package, executable, executable, files)


def arm_nodes() -> list[NodeSpec]:
    """The nodes that run on a real robot next to its limb drivers."""
    return [
        _node("compliant_arm_control", "wrench_estimator", "wrench_estimator.yaml"),
        _node("compliant_arm_control", "stiffness_controller", "stiffness_controller.yaml"),
        _node("compliant_arm_control", "stiffness_estimator", "stiffness_estimator.yaml"),
        # Visualisation; a process of its own: hosted, its 2-3 ms drawing ticks delayed the host's input.
        _node("compliant_arm_control", "arm_markers", "arm_markers.yaml"),
    ]


def simulated_arm_nodes() -> list[NodeSpec]:
    """The simulated limbs, mechanism and environment, plus the nodes of a real robot."""
    return [_node("compliant_arm_sim", "limb_driver", "limb_driver.yaml"), *arm_nodes()]


def recorder_node() -> NodeSpec:
    """The rosbag2-compatible MCAP recorder of the suite's topics."""
    return NodeSpec("compliant_arm_analysis", "recorder", "recorder", (SHARED_ARM_PARAMS,))


def separate_process(spec: NodeSpec) -> ProcessSpec:
    """`spec` as a process of its own (what `ros2 run` starts)."""
    return ProcessSpec(spec.package, spec.executable, spec.name, (), spec.config_files, (spec.name,))


def processes(specs: Sequence[NodeSpec], compose: bool) -> list[ProcessSpec]:
    """The processes that run `specs`: one each, or (compose) the CONTROL_PROCESS nodes among them in
    one arm_container, placed where the first of them was, the others one each."""
    if not compose:
        return [separate_process(s) for s in specs]
    members = sorted((s for s in specs if s.name in CONTROL_PROCESS), key=lambda s: CONTROL_PROCESS.index(s.name))
    if len(members) < 2:
        return [separate_process(s) for s in specs]
    files: list[tuple[str, str]] = []
    for spec in members:
        files += [f for f in spec.config_files if f not in files]
    names = tuple(s.name for s in members)
    container = ProcessSpec(*CONTAINER, None, names, tuple(files), names, CONTROL_PROCESS_ENVIRONMENT)
    result, placed = [], False
    for spec in specs:
        if spec.name not in names:
            result.append(separate_process(spec))
        elif not placed:
            result.append(container)
            placed = True
    return result


def observer_environment(executable: str, transport: str, profile_path: str) -> tuple[tuple[str, str], ...]:
    """The environment `executable` starts with for the observers' `transport` (OBSERVER_TRANSPORTS):
    the UDP-loopback profile at `profile_path` for an observer under "udp", else nothing."""
    if transport not in OBSERVER_TRANSPORTS:
        raise ValueError(f"observer transport {transport!r}: expected one of {', '.join(OBSERVER_TRANSPORTS)}")
    return ((PROFILE_VARIABLE, profile_path),) if transport == "udp" and executable in OBSERVERS else ()
