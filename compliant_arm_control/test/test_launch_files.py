"""The launch files stay runnable where `launch` is not installed: evaluate them against stand-ins.

Each launch file is executed with minimal stand-ins for launch/launch_ros that record what it asks
for; the test then checks, for compose:=false and compose:=true, that the processes started are the
layout's, every one names an existing console script and existing parameter files, and the container
gets its nodes as arguments and no node name (which would rename all of them)."""
from __future__ import annotations

import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

from compliant_arm_control.suite_layout import (
    CONTROL_PROCESS,
    DEFAULT_OBSERVER_TRANSPORT,
    OBSERVERS,
    arm_nodes,
    processes,
    simulated_arm_nodes,
)

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILES = {
    "arm": ROOT / "compliant_arm_control" / "launch" / "arm.launch.py",
    "simulated": ROOT / "compliant_arm_sim" / "launch" / "simulated_arm.launch.py",
}


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _If(_Recorded):
    pass


class _Unless(_Recorded):
    pass


class _And(_Recorded):
    pass


class _Equals(_Recorded):
    pass


class _Not(_Recorded):
    pass


@pytest.fixture
def launch_stand_ins(monkeypatch):
    """Stand-in modules for launch, launch_ros and ament_index_python (share dir = source tree)."""
    modules = {
        "launch": {"LaunchDescription": lambda actions: list(actions)},
        "launch.actions": {"DeclareLaunchArgument": _Recorded},
        "launch.conditions": {"IfCondition": _If, "UnlessCondition": _Unless},
        "launch.substitutions": {"LaunchConfiguration": _Recorded, "EnvironmentVariable": _Recorded,
                                 "AndSubstitution": _And, "EqualsSubstitution": _Equals, "NotSubstitution": _Not},
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded},
        "ament_index_python": {},
        "ament_index_python.packages": {"get_package_share_directory": lambda pkg: str(ROOT / pkg)},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)


def _evaluate(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem.replace(".", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


def _console_scripts(package: str) -> set[str]:
    text = (ROOT / package / "setup.py").read_text()
    return set(re.findall(r'"(\w+) = [\w.]+:\w+"', text))


def _value(substitution, values: dict):
    """What a stand-in substitution evaluates to with launch arguments `values`."""
    if isinstance(substitution, str):
        return substitution
    if isinstance(substitution, _And):
        return all(_value(a, values) in (True, "true") for a in substitution.args)
    if isinstance(substitution, _Not):
        return _value(substitution.args[0], values) not in (True, "true")
    if isinstance(substitution, _Equals):
        return _value(substitution.args[0], values) == _value(substitution.args[1], values)
    return values[substitution.args[0]]  # a LaunchConfiguration


def _started(actions, compose: bool, record: bool = False, observer_transport: str = DEFAULT_OBSERVER_TRANSPORT):
    """The Node actions that run with those launch arguments."""
    values = {"compose": compose, "record": record, "observer_transport": observer_transport}
    started = []
    for action in actions:
        if "executable" not in action.kwargs:
            continue
        condition = action.kwargs.get("condition")
        if condition is not None:
            value = _value(condition.args[0], values) in (True, "true")
            if (isinstance(condition, _If) and not value) or (isinstance(condition, _Unless) and value):
                continue
        started.append(action)
    return started


@pytest.mark.parametrize("transport", ["shm", "udp"])
@pytest.mark.parametrize("compose", [False, True])
@pytest.mark.parametrize("which, expected", [("arm", arm_nodes), ("simulated", simulated_arm_nodes)])
def test_launch_file_starts_the_layouts_processes_with_existing_files(launch_stand_ins, which, expected, compose,
                                                                      transport):
    nodes = _started(_evaluate(LAUNCH_FILES[which]), compose, record=True, observer_transport=transport)
    layout = processes(expected(), compose)
    assert sorted(n.kwargs["executable"] for n in nodes) == sorted([p.executable for p in layout] + ["recorder"])
    for node in nodes:
        kw = node.kwargs
        assert kw["executable"] in _console_scripts(kw["package"]), kw
        for param_file in kw["parameters"]:
            assert Path(param_file).is_file(), f"{kw['executable']}: missing parameter file {param_file}"
        assert kw["parameters"][0].endswith("compliant_arm_control/config/arm.yaml")
        if kw["executable"] == "arm_container":
            assert "name" not in kw
            assert tuple(kw["arguments"]) == tuple(n for n in CONTROL_PROCESS if n in {s.name for s in expected()})


def test_composed_simulated_layout_is_one_control_process_and_the_observers():
    layout = processes(simulated_arm_nodes(), compose=True)
    assert [(p.executable, p.nodes) for p in layout] == [
        ("arm_container", ("limb_driver", "stiffness_controller", "wrench_estimator")),
        ("stiffness_estimator", ("stiffness_estimator",)), ("arm_markers", ("arm_markers",))]
    files = [f for _pkg, f in layout[0].config_files]
    assert files == ["arm.yaml", "limb_driver.yaml", "stiffness_controller.yaml", "wrench_estimator.yaml"]


@pytest.mark.parametrize("transport", ["shm", "udp"])
def test_recorder_only_runs_when_asked(launch_stand_ins, transport):
    actions = _evaluate(LAUNCH_FILES["arm"])
    for record in (False, True):
        started = _started(actions, compose=True, record=record, observer_transport=transport)
        assert [a.kwargs["executable"] for a in started].count("recorder") == int(record)


@pytest.mark.parametrize("which", ["arm", "simulated"])
def test_observer_transport_udp_gives_the_observers_only_the_udp_profile(launch_stand_ins, which):
    """observer_transport:=udp: stiffness_estimator, arm_markers and the recorder get
    config/fastdds_udp_loopback.xml as the default of an EnvironmentVariable substitution (the value
    of `ros2 launch`'s environment wins); no other process gets a profile; the default is the suite's."""
    actions = _evaluate(LAUNCH_FILES[which])
    declared = {a.args[0]: a.kwargs for a in actions if "executable" not in a.kwargs and a.args}
    assert declared["observer_transport"]["default_value"] == DEFAULT_OBSERVER_TRANSPORT
    assert declared["observer_transport"]["choices"] == ["shm", "udp"]
    profile = str(ROOT / "compliant_arm_control" / "config" / "fastdds_udp_loopback.xml")
    for compose in (False, True):
        for transport in ("shm", "udp"):
            started = _started(actions, compose, record=True, observer_transport=transport)
            profiles = {a.kwargs["executable"]: a.kwargs.get("additional_env", {}).get("FASTRTPS_DEFAULT_PROFILES_FILE")
                        for a in started}
            given = {e for e, v in profiles.items() if v is not None}
            assert given == (set(OBSERVERS) if transport == "udp" else set()), profiles
            for executable in given:
                value = profiles[executable]
                assert value.args == ("FASTRTPS_DEFAULT_PROFILES_FILE",) and value.kwargs["default_value"] == profile
                assert Path(profile).is_file()


@pytest.mark.parametrize("which", ["arm", "simulated"])
def test_the_containers_publication_mode_is_a_launch_argument_synchronous_by_default(launch_stand_ins, which):
    """`ros2 launch` starts the container at normal priority, where asynchronous publication measured
    worse: publication_mode:=SYNCHRONOUS by default, given as the default of an EnvironmentVariable
    substitution (the value of `ros2 launch`'s environment wins); no other process gets a mode."""
    actions = _evaluate(LAUNCH_FILES[which])
    declared = {a.args[0]: a.kwargs for a in actions if "executable" not in a.kwargs and a.args}
    assert declared["publication_mode"]["default_value"] == "SYNCHRONOUS"
    container = next(a for a in _started(actions, compose=True) if a.kwargs["executable"] == "arm_container")
    (name, value), = container.kwargs["additional_env"].items()
    assert name == "RMW_FASTRTPS_PUBLICATION_MODE" and value.args == ("RMW_FASTRTPS_PUBLICATION_MODE",)
    assert value.kwargs["default_value"].args == ("publication_mode",)
    others = [a for a in _started(actions, compose=False, record=True)]
    others += [a for a in _started(actions, compose=True) if a.kwargs["executable"] != "arm_container"]
    assert [a.kwargs["executable"] for a in others
            if "RMW_FASTRTPS_PUBLICATION_MODE" in a.kwargs.get("additional_env", {})] == []
