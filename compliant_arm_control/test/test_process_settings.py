"""The node executables ask for one BLAS thread before numpy loads; a user's own setting is kept."""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration  # starts processes

ROOT = Path(__file__).resolve().parents[2]
NODE_EXECUTABLES = {"compliant_arm_control": {"wrench_estimator", "stiffness_controller", "stiffness_estimator",
                                               "arm_container", "arm_markers"},
                    "compliant_arm_sim": {"limb_driver"}, "compliant_arm_analysis": {"recorder"}}

# The OpenBLAS numpy's wheels ship, as it names its thread query.
_BLAS_THREADS = """
import ctypes, glob, os, numpy
libs = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, "numpy.libs", "*openblas*"))
query = [getattr(ctypes.CDLL(lib), name, None) for lib in libs
         for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads")]
query = [q for q in query if q is not None]
print(query[0]() if query else "unknown")
"""


def _run(code: str, **env) -> str:
    environment = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    environment.update(env)
    out = subprocess.run([sys.executable, "-c", code], env=environment, capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_every_node_executable_starts_through_its_packages_executables_module():
    for package, names in NODE_EXECUTABLES.items():
        console_scripts = re.search(r'"console_scripts": \[(.*?)\]', (ROOT / package / "setup.py").read_text(), re.S)
        scripts = dict(re.findall(r'"(\w+) = ([\w.:]+)"', console_scripts.group(1)))
        for name in names:
            assert scripts[name] == f"{package}.executables:{name}"


def test_the_executables_modules_do_not_load_numpy_before_the_settings():
    code = ("import sys\nimport compliant_arm_control.executables, compliant_arm_sim.executables, "
            "compliant_arm_analysis.executables\nprint('numpy' in sys.modules)")
    assert _run(code) == "False"


def test_one_blas_thread_after_the_settings_and_the_users_choice_kept():
    # The setting is only observable where BLAS would otherwise use several threads: say so if not.
    blas_threads = _run(_BLAS_THREADS)
    assert (os.cpu_count() or 1) > 1 and blas_threads not in ("1", "unknown"), (
        f"this test needs a machine where numpy's BLAS uses several threads by default "
        f"(cpu_count {os.cpu_count()}, BLAS threads {blas_threads})")
    settings = "from compliant_arm_control.process_settings import use_one_blas_thread\nuse_one_blas_thread()\n"
    assert _run(settings + _BLAS_THREADS) == "1"
    assert _run(settings + "import os\nprint(os.environ['OPENBLAS_NUM_THREADS'])", OPENBLAS_NUM_THREADS="2") == "2"
