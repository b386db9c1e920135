"""console_scripts of compliant_arm_analysis that run as nodes: stop handlers and process settings
first (compliant_arm_control.executables.run_node_executable), then the node. The offline tools
(identify, stack_stiffness) keep numpy's default threads."""
from __future__ import annotations

from compliant_arm_control.executables import run_node_executable


def recorder() -> int:
    return run_node_executable("recorder", "compliant_arm_analysis.recorder_node", None)
