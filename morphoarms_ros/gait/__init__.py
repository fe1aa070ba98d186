"""The gait engine (pure, no rclpy): primitives, their joint trajectories, the state
machine. See :class:`GaitEngine` for the API gait_node and the session replay share.

The names below load on first use, so a module that needs only the gait's configuration
(``morphoarms_ros.gait.config``: the CLI's parsers) does not import numpy and the planner."""
from importlib import import_module

_HOMES = {
    "GAIT_DEFAULTS": "config", "GAIT_PARAMETERS": "config", "GAIT_TYPES": "config",
    "GaitConfig": "config",
    "VALID_COMMANDS": "engine", "CommandResult": "engine", "EngineStatus": "engine",
    "GaitEngine": "engine", "PrimitiveEvent": "engine", "start_pose": "engine",
    "PlanError": "trajectory", "Trajectory": "trajectory",
}
__all__ = list(_HOMES)


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
