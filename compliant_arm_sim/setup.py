"""Install compliant_arm_sim as an ament_python package (console scripts land in lib/compliant_arm_sim for ros2 run)."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "compliant_arm_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="compliant_arm maintainers",
    maintainer_email="maintainers@compliant-arm.org",
    description="Simulated series-elastic limbs (servo, ball screw, spring, end mass), the parallel mechanism and its environment, published as real encoders would by limb_driver.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "limb_driver = compliant_arm_sim.executables:limb_driver",
        ],
        "compliant_arm.nodes": [
            "limb_driver = compliant_arm_sim.limb_driver_node:LimbDriver",
        ],
    },
)
