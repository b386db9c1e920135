"""Settings a node executable gives its own process before numpy loads (see */executables.py).

One BLAS thread. The nodes' linear algebra is small (3x3 to 6x6 least squares, eigenvalues), where
OpenBLAS's worker threads do not help, and after every call they busy-wait for more work: on a
2-core machine that spinning took about half a core in stiffness_estimator (70 % of a core with the
default threads, 22 % with one). A value the user set in the environment is kept.
"""
from __future__ import annotations

import os

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def use_one_blas_thread() -> None:
    """Ask the BLAS numpy will load for one thread, unless the environment already says otherwise."""
    for name in BLAS_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
