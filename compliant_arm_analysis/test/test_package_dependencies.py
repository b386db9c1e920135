"""Each package's package.xml declares every library its modules import, the ros subpackage included (a
full ROS install resolves them with rosdep; a missing one only shows on a clean machine)."""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("compliant_arm_control", "compliant_arm_sim", "compliant_arm_analysis")
# import name -> the package.xml key that provides it
KEYS = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
        "matplotlib": "python3-matplotlib", "zstandard": "python3-zstandard", "lz4": "python3-lz4",
        "mcap": "python3-mcap-pip", "ament_index_python": "ament_index_python"}


def _imported_top_level_names(package: str) -> set[str]:
    names = set()
    for path in (ROOT / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names - set(sys.stdlib_module_names) - {package, "__future__"}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_imported_library_is_declared(package):
    declared = {e.text for e in ET.parse(ROOT / package / "package.xml").getroot()
                if e.tag in ("depend", "exec_depend")}
    missing = sorted(f"{name} ({KEYS.get(name, name)})" for name in _imported_top_level_names(package)
                     if KEYS.get(name, name) not in declared)
    assert not missing, f"{package} imports but does not declare in package.xml: {', '.join(missing)}"


def test_the_scan_sees_the_ros_subpackage():
    """The check can fail: std_srvs is imported only in ros/ (the player's services), and the scan finds it."""
    assert "std_srvs" in _imported_top_level_names("compliant_arm_analysis")
