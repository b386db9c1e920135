"""Install compliant_arm_control as an ament_python package (console scripts land in lib/compliant_arm_control for ros2 run)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "compliant_arm_control"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.xml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="compliant_arm maintainers",
    maintainer_email="maintainers@compliant-arm.org",
    description="Kinematics, force transmission and stiffness mapping of a compliant planar parallel arm (Sugar and Kumar 2002), the wrench estimator and the Cartesian stiffness controller.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "wrench_estimator = compliant_arm_control.executables:wrench_estimator",
            "stiffness_controller = compliant_arm_control.executables:stiffness_controller",
            "stiffness_estimator = compliant_arm_control.executables:stiffness_estimator",
            "param = compliant_arm_control.param_cli:main",
            "topic = compliant_arm_control.topic_cli:main",
            "node = compliant_arm_control.node_cli:main",
            "arm_container = compliant_arm_control.executables:arm_container",
            "arm_markers = compliant_arm_control.executables:arm_markers",
        ],
        "compliant_arm.nodes": [
            "wrench_estimator = compliant_arm_control.wrench_estimator_node:WrenchEstimatorNode",
            "stiffness_controller = compliant_arm_control.stiffness_controller_node:StiffnessControllerNode",
            "stiffness_estimator = compliant_arm_control.stiffness_estimator_node:StiffnessEstimatorNode",
            "arm_markers = compliant_arm_control.arm_markers_node:ArmMarkersNode",
        ],
    },
)
