"""console_scripts of compliant_arm_sim: stop handlers, process settings and the command line first
(compliant_arm_control.executables.run_node_executable), then the node."""
from __future__ import annotations

from compliant_arm_control.executables import run_node_executable


def describe_limb_driver():
    """limb_driver's summary and parameter specs, for `--help`."""
    from compliant_arm_control.arm_config import ArmConfig
    from compliant_arm_control.arm_parameters import arm_parameter_specs
    from compliant_arm_control.ros.node_cli import module_summary

    from .driver_parameters import limb_driver_parameter_specs

    specs = (*limb_driver_parameter_specs(ArmConfig.default()), *arm_parameter_specs())
    return module_summary("compliant_arm_sim.limb_driver_node"), specs


def limb_driver() -> int:
    return run_node_executable("limb_driver", "compliant_arm_sim.limb_driver_node", describe_limb_driver)
