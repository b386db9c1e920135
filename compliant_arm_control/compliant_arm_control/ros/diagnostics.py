"""/diagnostics: one DiagnosticStatus per report, levels as integers."""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header

# DiagnosticStatus levels as integers (the message constants are bytes)
OK, WARN, ERROR = 0, 1, 2
DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_DEPTH = 10


def create_diagnostics_publisher(node: Any) -> Any:
    """The node's /diagnostics publisher."""
    return node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_DEPTH)


def diagnostic_array(node: Any, name: str, level: int, message: str, values: Mapping[str, str],
                     hardware_id: str = "compliant_arm") -> DiagnosticArray:
    """A DiagnosticArray stamped now holding one status `"<node name>: <name>"`."""
    status = DiagnosticStatus(
        level=bytes([level]), name=f"{node.get_name()}: {name}", message=message, hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in values.items()])
    return DiagnosticArray(header=Header(stamp=node.get_clock().now().to_msg()), status=[status])
