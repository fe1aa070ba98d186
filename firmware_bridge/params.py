"""One way to write a node's parameter table (pure: no rclpy, usable by every core).

Each :class:`ParamSpec` gives the name, default, description and, for numbers, the
inclusive range; ``read_only`` parameters are fixed after start and ``choices`` lists the
strings a parameter accepts (checked by the core that reads it). The nodes declare these
specs as they are (``morphoarms_ros.ros_params.declare_parameters``), the config/*.yaml
files repeat the defaults, and the cores read their values.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from firmware_bridge.joints import DEFAULT_LIMITS, JOINT_KINDS


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None


def defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """{name: default} of ``specs``."""
    return {spec.name: spec.default for spec in specs}


#: The shared joint limits (config/robot.yaml), declared by gait_node and serial_bridge_node.
JOINT_LIMIT_PARAMS: tuple[ParamSpec, ...] = tuple(
    ParamSpec(f"joint_limits.{kind}", list(DEFAULT_LIMITS[kind]),
              f"[lower, upper] limits of every {kind} joint (rad, inclusive); shared, from robot.yaml")
    for kind in JOINT_KINDS)
