"""The gait a live session runs with, read from gait_node's parameter services, so that
``morphoarms record`` can store it beside the bag as ``session_params.yaml`` (the bag then
replays under that gait whatever config/ says later)."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from morphoarms_ros.gait.config import GAIT_DEFAULTS

GAIT_NODE = "gait_node"


def fetch_gait_parameters(node, executor, timeout: float = 5.0) -> dict[str, Any] | None:
    """gait_node's gait parameters (every one of GAIT_DEFAULTS), or None when no gait_node
    answers within ``timeout`` seconds. ``executor`` spins ``node`` meanwhile."""
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(node, GAIT_NODE)
    deadline = time.monotonic() + timeout
    while not client.services_are_ready() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if not client.services_are_ready():
        return None
    names = list(GAIT_DEFAULTS)
    future = client.get_parameters(names)
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    if not future.done() or future.result() is None:
        return None
    values = [parameter_value_to_python(v) for v in future.result().values]
    if len(values) != len(names):
        return None
    return {name: value for name, value in zip(names, values) if value is not None}


def write_session_params(folder: str | Path, gait_params: dict[str, Any]) -> Path:
    """``folder``/session_params.yaml with ``gait_params``, written whole or not at all."""
    from morphoarms_ros.session.core_replay import write_session_params_file
    from morphoarms_ros.session.scripted import gait_params_yaml

    return write_session_params_file(
        folder, gait_params_yaml(**{k: v for k, v in gait_params.items() if k in GAIT_DEFAULTS}))
