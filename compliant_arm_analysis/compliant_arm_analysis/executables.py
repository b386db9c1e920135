"""console_scripts of compliant_arm_analysis that run as nodes: stop handlers and process settings
first, then the node (imported late, so numpy loads after them). The offline tools (identify,
stack_stiffness) keep numpy's default threads."""
from __future__ import annotations

from compliant_arm_control.process_settings import use_one_blas_thread
from compliant_arm_control.ros.shutdown import stop_on_signals


def recorder() -> int:
    stop_on_signals()
    use_one_blas_thread()
    from .recorder_node import main
    return main()
