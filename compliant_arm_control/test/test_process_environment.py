"""The environment each process of the suite starts with: the control process publishes asynchronously
(suite_layout.CONTROL_PROCESS_ENVIRONMENT), a value the caller's environment sets wins, the loopback-only
discovery settings are never given up; the optional UDP-loopback Fast DDS profile says what it should."""
from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pytest

from compliant_arm_control.suite_layout import (
    CONTROL_PROCESS_ENVIRONMENT,
    DEFAULT_OBSERVER_TRANSPORT,
    OBSERVERS,
    arm_nodes,
    processes,
    recorder_node,
    simulated_arm_nodes,
)
from suite_processes import (
    ProcessGroup,
    Scheduling,
    observer_environment,
    real_time_environment,
    real_time_permitted,
    ros_environment,
    udp_loopback_profile,
)

MODE = "RMW_FASTRTPS_PUBLICATION_MODE"
PROFILE = "FASTRTPS_DEFAULT_PROFILES_FILE"
FASTDDS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def test_only_the_composed_control_process_has_an_environment_of_its_own():
    assert dict(CONTROL_PROCESS_ENVIRONMENT) == {MODE: "ASYNCHRONOUS"}
    for nodes in (simulated_arm_nodes(), arm_nodes()):
        composed = processes(nodes, compose=True)
        assert [(p.executable, p.real_time_environment) for p in composed if p.real_time_environment] == [
            ("arm_container", CONTROL_PROCESS_ENVIRONMENT)]
        assert [p.executable for p in processes(nodes, compose=False) if p.real_time_environment] == []


def test_the_control_process_publishes_asynchronously_only_at_its_real_time_priority():
    real_time = real_time_environment(CONTROL_PROCESS_ENVIRONMENT, Scheduling(realtime_priority=20))
    assert real_time == (CONTROL_PROCESS_ENVIRONMENT if real_time_permitted() else ())
    assert real_time_environment(CONTROL_PROCESS_ENVIRONMENT, Scheduling()) == ()


def test_the_process_default_applies_where_the_caller_sets_nothing():
    env = ros_environment(17, base={"PATH": "/bin"}, defaults=CONTROL_PROCESS_ENVIRONMENT)
    assert env[MODE] == "ASYNCHRONOUS"
    assert ros_environment(17, base={"PATH": "/bin"}).get(MODE) is None  # the observers: rmw's default


def test_the_callers_value_wins_over_the_process_default():
    env = ros_environment(17, base={MODE: "SYNCHRONOUS"}, defaults=CONTROL_PROCESS_ENVIRONMENT)
    assert env[MODE] == "SYNCHRONOUS"


def test_defaults_cannot_undo_the_loopback_only_settings():
    env = ros_environment(17, base={"ROS_LOCALHOST_ONLY": "1"},
                          defaults=(("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET"), ("ROS_DOMAIN_ID", "3")))
    assert (env["ROS_AUTOMATIC_DISCOVERY_RANGE"], env["ROS_DOMAIN_ID"], env["ROS_STATIC_PEERS"]) == ("LOCALHOST", "17", "")
    assert "ROS_LOCALHOST_ONLY" not in env


def test_no_fast_dds_profile_is_given_by_default():
    assert PROFILE not in ros_environment(17, base={}, defaults=CONTROL_PROCESS_ENVIRONMENT)
    assert ros_environment(17, base={PROFILE: "/my/profile.xml"})[PROFILE] == "/my/profile.xml"


def test_the_profile_gives_every_participant_one_udp_loopback_unicast_locator():
    """The default participant profile: user data received on UDPv4 127.0.0.1 only (no shared-memory
    locator, so no writer pushes into a port of this process); nothing else changed."""
    root = ElementTree.parse(udp_loopback_profile()).getroot()
    participants = root.findall(f"{FASTDDS}participant")
    assert len(participants) == 1 and participants[0].get("is_default_profile") == "true"
    rtps = participants[0].find(f"{FASTDDS}rtps")
    assert [child.tag for child in rtps] == [f"{FASTDDS}defaultUnicastLocatorList"]
    locators = rtps.findall(f"{FASTDDS}defaultUnicastLocatorList/{FASTDDS}locator")
    assert [[kind.tag for kind in loc] for loc in locators] == [[f"{FASTDDS}udpv4"]]
    assert locators[0].findtext(f"{FASTDDS}udpv4/{FASTDDS}address") == "127.0.0.1"
    assert [child.tag for child in root] == [f"{FASTDDS}participant"]


def _suite_executables() -> list[str]:
    composed = processes(simulated_arm_nodes(), compose=True)
    separate = processes(simulated_arm_nodes(), compose=False)
    return sorted({p.executable for p in composed + separate} | {recorder_node().executable})


def test_udp_observers_get_the_profile_and_nothing_else_does():
    """Observer transport "udp": the UDP-loopback profile for stiffness_estimator, arm_markers and the
    recorder (the readers that are no part of the loop); the container and the loop's nodes, in either
    layout, keep shared memory. "shm": no process gets a profile."""
    profile = str(udp_loopback_profile())
    given = {e: observer_environment(e, "udp") for e in _suite_executables()}
    assert {e for e, env in given.items() if env} == set(OBSERVERS) == {"stiffness_estimator", "arm_markers", "recorder"}
    assert all(env == ((PROFILE, profile),) for e, env in given.items() if e in OBSERVERS)
    assert all(observer_environment(e, "shm") == () for e in _suite_executables())


def test_an_unknown_observer_transport_is_refused_saying_what_is_accepted():
    with pytest.raises(ValueError, match="'tcp'.*shm, udp"):
        observer_environment("recorder", "tcp")
    with pytest.raises(ValueError, match="'tcp'"):
        ProcessGroup(17, observer_transport="tcp")


def test_the_group_gives_its_observer_transport_and_the_callers_profile_wins(tmp_path):
    assert ProcessGroup(17, tmp_path).observer_transport == DEFAULT_OBSERVER_TRANSPORT
    assert ProcessGroup(17, tmp_path, "udp").observer_transport == "udp"
    defaults = observer_environment("stiffness_estimator", "udp")
    assert ros_environment(17, base={}, defaults=defaults)[PROFILE] == str(udp_loopback_profile())
    assert ros_environment(17, base={PROFILE: "/my/profile.xml"}, defaults=defaults)[PROFILE] == "/my/profile.xml"
