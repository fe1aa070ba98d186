"""Declaring a node's parameters from one table of specs (rclpy only; imported by nodes).

The specs are :class:`firmware_bridge.params.ParamSpec` (re-exported here): name, default,
description and, for numbers, the inclusive range, so ``ros2 param describe`` shows them
and rclpy refuses out-of-range values at run time; a spec's ``choices`` are shown as the
descriptor's additional constraints (the core that reads the value checks them).
"""
from __future__ import annotations

from typing import Any, Callable, Iterable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node

from firmware_bridge.params import ParamSpec

__all__ = ["ParamSpec", "declare_parameters", "on_parameters_changed"]


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only)
    if spec.range is not None:
        lo, hi = spec.range
        if isinstance(spec.default, bool):
            raise TypeError(f"{spec.name}: a boolean parameter has no range")
        if isinstance(spec.default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    if spec.choices:
        descriptor.additional_constraints = f"one of: {', '.join(spec.choices)}"
    return descriptor


def declare_parameters(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """Declare every spec on ``node``; returns the values in force (overrides applied)."""
    values = {}
    for spec in specs:
        param = node.declare_parameter(spec.name, spec.default, _descriptor(spec))
        values[spec.name] = param.value
    return values


def on_parameters_changed(node: Node, apply: Callable[[dict[str, Any]], str | None]) -> None:
    """Call ``apply({name: value})`` on every accepted run-time change (ranges already
    checked by rclpy). ``apply`` returns None to accept or a reason to refuse."""

    def callback(parameters) -> SetParametersResult:
        reason = apply({p.name: p.value for p in parameters})
        if reason:
            node.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=reason is None, reason=reason or "")

    node.add_on_set_parameters_callback(callback)
