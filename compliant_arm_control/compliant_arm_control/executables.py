"""console_scripts of compliant_arm_control: process settings first, then the node (imported late, so
numpy loads after them)."""
from __future__ import annotations

from .process_settings import use_one_blas_thread


def wrench_estimator() -> int | None:
    use_one_blas_thread()
    from .wrench_estimator_node import main
    return main()


def stiffness_controller() -> int | None:
    use_one_blas_thread()
    from .stiffness_controller_node import main
    return main()


def stiffness_estimator() -> int | None:
    use_one_blas_thread()
    from .stiffness_estimator_node import main
    return main()


def arm_markers() -> int | None:
    use_one_blas_thread()
    from .arm_markers_node import main
    return main()
