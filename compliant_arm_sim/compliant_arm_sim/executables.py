"""console_scripts of compliant_arm_sim: process settings first, then the node (imported late, so numpy
loads after them)."""
from __future__ import annotations

from compliant_arm_control.process_settings import use_one_blas_thread


def limb_driver() -> int | None:
    use_one_blas_thread()
    from .limb_driver_node import main
    return main()
