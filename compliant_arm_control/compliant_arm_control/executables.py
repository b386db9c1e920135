"""console_scripts of compliant_arm_control. First the stop handlers (a signal during start-up then
stops the node cleanly), then the process settings, then the command line (`--help` and bad
arguments answer before ROS loads), then the node (imported late, so numpy loads after the settings).
At the end the stop signals are ignored, so one arriving while the interpreter finalises cannot
replace the node's exit code."""
from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable

from .process_settings import use_one_blas_thread
from .ros.node_cli import check_node_arguments, module_summary
from .ros.shutdown import ignore_signals_from_now, stop_on_signals

Describe = Callable[[], tuple[str, Iterable]]


def run_node_executable(name: str, main_module: str, describe: Describe | None) -> int:
    """What every node executable does: see the module docstring. `describe` is None for an
    executable that parses its own command line (the recorder)."""
    stop_on_signals()
    try:
        use_one_blas_thread()
        if describe is not None:
            check_node_arguments(name, describe)
        return importlib.import_module(main_module).main()
    finally:
        ignore_signals_from_now()


def _describe(module: str, table: str) -> Describe:
    def describe() -> tuple[str, Iterable]:
        from . import controller_parameters
        from .arm_parameters import arm_parameter_specs

        return module_summary(module), (*getattr(controller_parameters, table), *arm_parameter_specs())
    return describe


def wrench_estimator() -> int:
    module = "compliant_arm_control.wrench_estimator_node"
    return run_node_executable("wrench_estimator", module, _describe(module, "WRENCH_ESTIMATOR_PARAMETERS"))


def stiffness_controller() -> int:
    module = "compliant_arm_control.stiffness_controller_node"
    return run_node_executable("stiffness_controller", module, _describe(module, "STIFFNESS_CONTROLLER_PARAMETERS"))


def stiffness_estimator() -> int:
    module = "compliant_arm_control.stiffness_estimator_node"
    return run_node_executable("stiffness_estimator", module, _describe(module, "STIFFNESS_ESTIMATOR_PARAMETERS"))


def arm_markers() -> int:
    module = "compliant_arm_control.arm_markers_node"
    return run_node_executable("arm_markers", module, _describe_markers)


def _describe_markers() -> tuple[str, Iterable]:
    from .arm_markers_node import ARM_MARKERS_PARAMETERS
    from .arm_parameters import arm_parameter_specs

    return module_summary("compliant_arm_control.arm_markers_node"), (*ARM_MARKERS_PARAMETERS, *arm_parameter_specs())


def arm_container() -> int:
    """Several of the suite's nodes in one process (compliant_arm_control.ros.container)."""
    stop_on_signals()
    try:
        use_one_blas_thread()
        from .ros.container import main
        return main()
    finally:
        ignore_signals_from_now()
