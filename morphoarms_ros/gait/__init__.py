"""The gait engine (pure, no rclpy): primitives, their joint trajectories, the state
machine. See :class:`GaitEngine` for the API gait_node and the session replay share."""
from morphoarms_ros.gait.config import GAIT_DEFAULTS, GAIT_PARAMETERS, GAIT_TYPES, GaitConfig
from morphoarms_ros.gait.engine import (VALID_COMMANDS, CommandResult, EngineStatus, GaitEngine,
                                        PrimitiveEvent, start_pose)
from morphoarms_ros.gait.trajectory import PlanError, Trajectory

__all__ = ["GAIT_DEFAULTS", "GAIT_PARAMETERS", "GAIT_TYPES", "GaitConfig", "VALID_COMMANDS", "CommandResult",
           "EngineStatus", "GaitEngine", "PrimitiveEvent", "start_pose", "PlanError", "Trajectory"]
