"""Install compliant_arm_analysis as an ament_python package (console scripts land in lib/compliant_arm_analysis for ros2 run)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "compliant_arm_analysis"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/examples", glob("examples/*")),
        (f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="compliant_arm maintainers",
    maintainer_email="maintainers@compliant-arm.org",
    description="rosbag2-compatible MCAP recorder, fast bag reader, stiffness identification with reports, frequency response and design analysis, serial-stack stiffness mapping.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = compliant_arm_analysis.executables:recorder",
            "identify = compliant_arm_analysis.offline_tools:identify",
            "stack_stiffness = compliant_arm_analysis.offline_tools:stack_stiffness",
            "player = compliant_arm_analysis.ros.player:main",
        ],
    },
)
