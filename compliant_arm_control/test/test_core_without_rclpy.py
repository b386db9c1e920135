"""The pure core imports no rclpy, not even inside a function: the boundary between the maths and the
ROS layer (compliant_arm_control.ros, the *_node modules and the ROS command-line tools) is enforced.

Every core module of the four packages (any folder of the package but its `ros` subpackage) is imported
in a fresh interpreter in which importing rclpy raises, and its source is searched for an rclpy import
anywhere (a function-level import, or importlib.import_module("rclpy…"), would only fail when called)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("compliant_arm_control", "compliant_arm_sim", "compliant_arm_analysis")
# The ROS side: the ros subpackage, node modules, ROS command-line tools and the console-script shims.
ROS_SUBPACKAGE = "ros"
ROS_SIDE_SUFFIXES = ("_node", "_cli")
ROS_SIDE_NAMES = {"executables"}

BLOCK_RCLPY = """
import importlib.abc, sys
class BlockRclpy(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError(f"the pure core imported {name}")
        return None
sys.meta_path.insert(0, BlockRclpy())
import importlib
for name in sys.argv[1:]:
    importlib.import_module(name)
print(len(sys.argv) - 1)
"""


def core_modules() -> list[tuple[str, Path]]:
    modules = []
    for package in PACKAGES:
        source = ROOT / package / package
        for path in sorted(source.rglob("*.py")):
            folders, stem = path.relative_to(source).parts[:-1], path.stem
            if (ROS_SUBPACKAGE in folders[:1] or stem == "__init__" or stem in ROS_SIDE_NAMES
                    or stem.endswith(ROS_SIDE_SUFFIXES)):
                continue
            modules.append((".".join((package, *folders, stem)), path))
    return modules


def _imports_rclpy(tree: ast.AST) -> list[int]:
    lines = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) in ("import_module", "__import__")):
            names = [str(node.args[0].value)]
        if any(n == "rclpy" or n.startswith("rclpy.") for n in names):
            lines.append(node.lineno)
    return lines


def test_the_core_is_the_bulk_of_each_package():
    found = {name.split(".")[0] for name, _ in core_modules()}
    assert found == set(PACKAGES)
    assert len(core_modules()) >= 25, [name for name, _ in core_modules()]


def test_no_core_module_mentions_an_rclpy_import():
    offenders = {name: lines for name, path in core_modules()
                 if (lines := _imports_rclpy(ast.parse(path.read_text(), str(path))))}
    assert offenders == {}, f"rclpy imported in the pure core (module: lines): {offenders}"


@pytest.mark.integration  # a fresh interpreter: in this one rclpy may be imported already
def test_every_core_module_imports_with_rclpy_unimportable():
    names = [name for name, _ in core_modules()]
    done = subprocess.run([sys.executable, "-c", BLOCK_RCLPY, *names], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == str(len(names))


def test_the_ros_layer_is_seen_by_the_scan():
    """The check can fail: a ROS-layer module is found importing rclpy, and so is an import by name."""
    path = ROOT / "compliant_arm_control" / "compliant_arm_control" / "ros" / "spin.py"
    assert _imports_rclpy(ast.parse(path.read_text()))
    assert _imports_rclpy(ast.parse("def f():\n    return importlib.import_module('rclpy.node')\n")) == [2]
    names = {name for name, _ in core_modules()}
    assert "compliant_arm_control.kinematics" in names and not any(".ros." in name for name in names)
