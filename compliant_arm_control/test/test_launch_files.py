"""The launch files stay runnable where `launch` is not installed: evaluate them against stand-ins.

Each launch file is executed with minimal stand-ins for launch/launch_ros that record what it asks
for; the test then checks every node names an existing console script and existing parameter files.
"""
from __future__ import annotations

import importlib.util
import re
import sys
import types
from pathlib import Path

import pytest

from compliant_arm_control.suite_layout import arm_nodes, simulated_arm_nodes

ROOT = Path(__file__).resolve().parents[2]
LAUNCH_FILES = {
    "arm": ROOT / "compliant_arm_control" / "launch" / "arm.launch.py",
    "simulated": ROOT / "compliant_arm_sim" / "launch" / "simulated_arm.launch.py",
}


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def launch_stand_ins(monkeypatch):
    """Stand-in modules for launch, launch_ros and ament_index_python (share dir = source tree)."""
    modules = {
        "launch": {"LaunchDescription": lambda actions: list(actions)},
        "launch.actions": {"DeclareLaunchArgument": _Recorded},
        "launch.conditions": {"IfCondition": _Recorded},
        "launch.substitutions": {"LaunchConfiguration": _Recorded},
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


@pytest.mark.parametrize("which, expected", [("arm", arm_nodes), ("simulated", simulated_arm_nodes)])
def test_launch_file_starts_the_layouts_nodes_with_existing_files(launch_stand_ins, which, expected):
    actions = _evaluate(LAUNCH_FILES[which])
    nodes = [a for a in actions if "executable" in a.kwargs]
    started = [n.kwargs["executable"] for n in nodes]
    assert started == [spec.executable for spec in expected()] + ["recorder"]
    for node in nodes:
        kw = node.kwargs
        assert kw["executable"] in _console_scripts(kw["package"]), kw
        for param_file in kw["parameters"]:
            assert Path(param_file).is_file(), f"{kw['executable']}: missing parameter file {param_file}"
        assert kw["parameters"][0].endswith("compliant_arm_control/config/arm.yaml")


def test_recorder_only_runs_when_asked(launch_stand_ins):
    actions = _evaluate(LAUNCH_FILES["arm"])
    recorder = next(a for a in actions if a.kwargs.get("executable") == "recorder")
    assert recorder.kwargs["condition"].args[0].args == ("record",)
