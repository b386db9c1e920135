"""console_scripts of compliant_arm_analysis that run as nodes: process settings first, then the node
(imported late, so numpy loads after them). The offline tools (identify, stack_stiffness) keep numpy's
default threads."""
from __future__ import annotations

from compliant_arm_control.process_settings import use_one_blas_thread


def recorder() -> int:
    use_one_blas_thread()
    from .recorder_node import main
    return main()
