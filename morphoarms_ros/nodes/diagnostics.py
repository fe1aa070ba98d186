"""The one way every node builds its /diagnostics message (diagnostic_updater is not on PyPI)."""
from __future__ import annotations

from typing import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue


def diagnostic_array(stamp: Time, name: str, level: int, message: str, hardware_id: str,
                     values: Mapping[str, object]) -> DiagnosticArray:
    """A DiagnosticArray holding one status; ``values`` become string key/value pairs."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    array = DiagnosticArray(status=[status])
    array.header.stamp = stamp
    return array
