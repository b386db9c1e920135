"""console_scripts of compliant_arm_control. First the stop handlers (a signal during start-up then
stops the node cleanly), then the process settings, then the command line (`--help` and bad
arguments answer before ROS loads), then the node (imported late, so numpy loads after the settings)."""
from __future__ import annotations

from collections.abc import Callable, Iterable

from .process_settings import use_one_blas_thread
from .ros.node_cli import check_node_arguments, module_summary
from .ros.shutdown import stop_on_signals


def prepare_node_process(name: str, describe: Callable[[], tuple[str, Iterable]]) -> None:
    """What every node executable does before it imports its node: see the module docstring."""
    stop_on_signals()
    use_one_blas_thread()
    check_node_arguments(name, describe)


def _describe(module: str, table: str) -> Callable[[], tuple[str, Iterable]]:
    def describe() -> tuple[str, Iterable]:
        from . import controller_parameters
        from .arm_parameters import arm_parameter_specs

        return module_summary(module), (*getattr(controller_parameters, table), *arm_parameter_specs())
    return describe


def wrench_estimator() -> int:
    prepare_node_process("wrench_estimator", _describe(
        "compliant_arm_control.wrench_estimator_node", "WRENCH_ESTIMATOR_PARAMETERS"))
    from .wrench_estimator_node import main
    return main()


def stiffness_controller() -> int:
    prepare_node_process("stiffness_controller", _describe(
        "compliant_arm_control.stiffness_controller_node", "STIFFNESS_CONTROLLER_PARAMETERS"))
    from .stiffness_controller_node import main
    return main()


def stiffness_estimator() -> int:
    prepare_node_process("stiffness_estimator", _describe(
        "compliant_arm_control.stiffness_estimator_node", "STIFFNESS_ESTIMATOR_PARAMETERS"))
    from .stiffness_estimator_node import main
    return main()
