"""One way to write a node's parameter table (pure: no rclpy, usable by every core).

Each :class:`ParamSpec` gives the name, default, description and, for numbers, the
inclusive range; ``read_only`` parameters are fixed after start and ``choices`` lists the
strings a parameter accepts (checked by the core that reads it). The nodes declare these
specs as they are (``morphoarms_ros.ros_params.declare_parameters``), the config/*.yaml
files repeat the defaults, and the cores read their values.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

from firmware_bridge.joints import DEFAULT_LIMITS, JOINT_KINDS
from firmware_bridge.morphogear import AX_SPEED_STARTUP, MX_SPEED_STARTUP


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None
    read_only: bool = False
    choices: tuple[str, ...] | None = None

    def check(self, value: Any) -> Any:
        """``value`` as this parameter holds it (an integer where a float is declared
        becomes a float); :class:`ParameterError`, one sentence naming the parameter, its
        type and its range, if it is of the wrong type or size, not finite or outside the
        range. ``choices`` are left to the core that reads the value (it can say why, e.g.
        a tracker backend that is not built in)."""
        default = self.default
        try:
            if isinstance(default, (list, tuple)):
                if not isinstance(value, (list, tuple)):
                    raise _Problem(f"must be a list{self._of(default)}")
                if not default:
                    return list(value)
                if len(value) != len(default):  # every list parameter has a fixed size
                    raise _Problem(f"must be a list of {len(default)} {_plural(default[0])}")
                return [self._scalar(v, default[0], f"must hold only {_plural(default[0])}")
                        for v in value]
            return self._scalar(value, default, f"must be {_article(default)}")
        except _Problem as problem:
            raise ParameterError(self, value, str(problem)) from None

    def _scalar(self, value: Any, like: Any, wrong_type: str) -> Any:
        if isinstance(like, bool):
            if not isinstance(value, bool):
                raise _Problem(wrong_type)
            return value
        if isinstance(like, str):
            if not isinstance(value, str):
                hint = ("; rcl reads y, n, yes, no, on and off as booleans, so quote the word"
                        if isinstance(value, bool) else "")
                raise _Problem(wrong_type + hint)
            return value  # choices: the core that reads the value checks them, and can say more
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (
                isinstance(like, int) and not isinstance(value, int)):
            raise _Problem(wrong_type + self._range_text(" in "))
        if isinstance(like, float):
            value = float(value)
            if not math.isfinite(value):
                raise _Problem("must be a finite number" + self._range_text(" in "))
        if self.range is not None and not self.range[0] <= value <= self.range[1]:
            raise _Problem("is outside its range" + self._range_text(" "))
        return value

    def _range_text(self, joint: str) -> str:
        if self.range is None:
            return ""
        return f"{joint}[{_number(self.range[0])}, {_number(self.range[1])}]"

    @staticmethod
    def _of(default) -> str:
        return f" of {_plural(default[0])}" if default else ""


class _Problem(Exception):
    pass


class ParameterError(ValueError):
    """A parameter value a node refuses to start with; ``node`` (when set) names the node."""

    def __init__(self, spec: ParamSpec, value: Any, problem: str, node: str | None = None):
        shown = repr(value) if isinstance(value, str) else str(value)
        self.name, self.problem, self.node = spec.name, problem, node
        self.shown = shown if len(shown) <= 60 else shown[:57] + "..."
        super().__init__(str(self))

    def __str__(self) -> str:
        where = f"{self.node}: " if self.node else ""
        return f"{where}parameter {self.name}: {self.shown} {self.problem}"


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def _article(example: Any) -> str:
    return {bool: "true or false", int: "an integer", float: "a number",
            str: "a string"}.get(type(example), type(example).__name__)


def _plural(example: Any) -> str:
    return {bool: "booleans", int: "integers", float: "numbers",
            str: "strings"}.get(type(example), type(example).__name__)


def defaults(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """{name: default} of ``specs``."""
    return {spec.name: spec.default for spec in specs}


#: The shared joint limits (config/robot.yaml), declared by gait_node and serial_bridge_node.
JOINT_LIMIT_PARAMS: tuple[ParamSpec, ...] = tuple(
    ParamSpec(f"joint_limits.{kind}", list(DEFAULT_LIMITS[kind]),
              f"[lower, upper] limits of every {kind} joint (rad, inclusive); shared, from robot.yaml",
              (-math.pi, math.pi))
    for kind in JOINT_KINDS)


#: The Dynamixel Moving Speed the bridge sends at start-up (config/robot.yaml): shared,
#: because it caps what any joint plan may ask of a servo (gait_node derives its speed
#: limits from these two values, see morphoarms_ros.gait.config.joint_speed_limits).
SERVO_SPEED_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("mx_speed", MX_SPEED_STARTUP,
              "MX Moving Speed sent at start-up (0.114 rpm units; 0 = the servo's maximum); "
              "shared, from robot.yaml: no gait plan moves an MX joint faster",
              (0, 1023), read_only=True),
    ParamSpec("ax_speed", AX_SPEED_STARTUP,
              "AX Moving Speed sent at start-up (0.111 rpm units; 0 = the servo's maximum); "
              "shared, from robot.yaml: no gait plan moves a gripper faster",
              (0, 1023), read_only=True),
)
