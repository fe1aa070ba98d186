"""The gait types (``gait.type``), one module each, all planning with gait.builder.Builder:
``paper`` (the default), ``balanced`` and ``trajectory``. Each gives ``plan_step``."""
from __future__ import annotations

from typing import Callable, Mapping

from morphoarms_ros.gait.gaits import balanced, paper, trajectory

STEP_PLANNERS: Mapping[str, Callable] = {
    "paper": paper.plan_step,
    "balanced": balanced.plan_step,
    "trajectory": trajectory.plan_step,
}
