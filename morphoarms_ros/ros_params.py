"""Declaring a node's parameters from one table of specs (rclpy only; imported by nodes).

The specs are :class:`firmware_bridge.params.ParamSpec` (re-exported here): name, default,
description and, for numbers, the inclusive range, so ``ros2 param describe`` shows them
and rclpy refuses out-of-range values at run time; a spec's ``choices`` are shown as the
descriptor's additional constraints. Values given at start are checked by the spec itself
(:meth:`ParamSpec.check`), so a wrong one is one line, not an rclpy traceback.
"""
from __future__ import annotations

from typing import Any, Callable, Iterable

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.node import Node

from firmware_bridge.params import ParameterError, ParamSpec

__all__ = ["ParamSpec", "ParameterError", "declare_parameters", "on_parameters_changed"]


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
    """Declare every spec on ``node``; returns the values in force (overrides applied).

    Each override (``-p``, a params file) is checked by :meth:`ParamSpec.check` first, so
    a wrong one is a :class:`ParameterError` naming the node, the parameter and its range,
    not rclpy's exception; an integer given for a float parameter is taken as that float.
    An override naming no parameter of this node is logged as ignored."""
    specs = tuple(specs)
    # Kept for on_parameters_changed, so a change at run time meets the same check.
    node.__dict__.setdefault("_morphoarms_specs", {}).update({spec.name: spec for spec in specs})
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps them only here
    values = {}
    for spec in specs:
        value = spec.default
        if spec.name in overrides:
            try:
                value = spec.check(overrides[spec.name].value)
            except ParameterError as exc:
                exc.node = node.get_name()
                raise
        param = node.declare_parameter(spec.name, value, _descriptor(spec), ignore_override=True)
        values[spec.name] = param.value
    declared = {spec.name for spec in specs} | set(node._parameters)
    for name in sorted(set(overrides) - declared):
        if not name.startswith("qos_overrides."):
            node.get_logger().warning(f"ignoring parameter {name!r}: {node.get_name()} has no such "
                                      "parameter (a typo, or meant for another node?)")
    return values


def on_parameters_changed(node: Node, apply: Callable[[dict[str, Any]], str | None]) -> None:
    """Call ``apply({name: value})`` on every run-time change that passes its spec's
    check (as at start). ``apply`` returns None to accept or a reason to refuse."""
    specs = node.__dict__.get("_morphoarms_specs", {})

    def callback(parameters) -> SetParametersResult:
        values, reason = {}, None
        for p in parameters:
            try:
                values[p.name] = specs[p.name].check(p.value) if p.name in specs else p.value
            except ParameterError as exc:
                reason = str(exc)
                break
            except Exception as exc:  # noqa: BLE001 - a value no check foresaw: refuse it
                reason = f"{p.name}: {type(exc).__name__}: {exc}"
                break
        if reason is None:
            try:
                reason = apply(values)
            except Exception as exc:  # noqa: BLE001 - the node must outlive any one change
                node.get_logger().error(f"applying {sorted(values)} failed unexpectedly: "
                                        f"{type(exc).__name__}: {exc}")
                reason = f"unexpected error applying it: {type(exc).__name__}: {exc}"
        if reason:
            node.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=reason is None, reason=reason or "")

    node.add_on_set_parameters_callback(callback)
