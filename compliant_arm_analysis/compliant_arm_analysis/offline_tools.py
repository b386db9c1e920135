"""console_scripts of the offline tools (identify, stack_stiffness): one BLAS thread, set before numpy
loads, then the tool. Their products are tall and thin (N x 10 Gram matrices, N x 21 scores), where
OpenBLAS's extra threads only busy-wait: on a 2-core machine they made identify's fits 3 times slower
in CPU. identify spreads its work over the cores itself (decompression, kinematics blocks, segments).
A value the user set in the environment is kept."""
from __future__ import annotations

from compliant_arm_control.process_settings import use_one_blas_thread


def identify() -> int:
    use_one_blas_thread()
    from .identify import main
    return main()


def stack_stiffness() -> int:
    use_one_blas_thread()
    from .stack_stiffness import main
    return main()
