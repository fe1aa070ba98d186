"""Core replay of a session bag with the twin in place of the kinematic body simulator.

:class:`PhysicsRun` is what ``replay_core(..., physics=...)`` attaches to the replay's
core pipeline: the twin behind its simulated STM32 and an observer; ``stopped`` ends the
replay at a tip-over. :func:`replay_physics` runs a bag that way and returns the replay's
result with the ``physics`` report (see PhysicsObserver.report).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from morphoarms_ros.twin.observer import PhysicsObserver
from morphoarms_ros.twin.physics import DEFAULT_TIMESTEP, Twin
from morphoarms_ros.twin.wired import attach_twin

#: Exit status of ``replay --physics`` when the robot tipped over.
TIPPED_OVER_EXIT = 3


class PhysicsRun:
    """The twin (fresh, standing at the scene's start) for one replay."""

    def __init__(self, scene: str | None = "paper_task", timestep: float = DEFAULT_TIMESTEP):
        self.twin = Twin(scene=scene, timestep=timestep)
        self.observer = PhysicsObserver(self.twin)
        self.pipeline = None

    def attach(self, pipeline) -> None:
        attach_twin(pipeline, self.twin)
        self.observer.attach()
        self.pipeline = pipeline

    @property
    def stopped(self) -> bool:
        return self.observer.tipped_at is not None

    def report(self, primitives) -> dict:
        """The ``physics`` section for the executed primitives (PrimitiveEvent list); a
        primitive cut short by a tip-over is included up to the tip."""
        spans = [(p.name, p.t_start, p.t_end) for p in primitives]
        if self.stopped and self.pipeline is not None:
            active = self.pipeline.engine.active_trajectory()
            if active is not None and active[1] <= self.observer.tipped_at:
                spans.append((active[0].name, active[1], self.twin.time))
        return self.observer.report(spans)


def tipped_sentence(physics: dict) -> str | None:
    """One sentence naming when and during which primitive the robot tipped over."""
    if not physics["tipped_over"]:
        return None
    during = physics["tipped_during"]
    return (f"the robot tipped over at t = {physics['tipped_at']:.2f} s"
            + (f" during {during}" if during else " between primitives")
            + "; the physics replay stopped there")


@dataclass
class PhysicsReplay:
    result: object  # CoreReplayResult
    run: PhysicsRun
    physics: dict

    @property
    def twin(self) -> Twin:
        return self.run.twin

    @property
    def observer(self) -> PhysicsObserver:
        return self.run.observer

    @property
    def tipped_sentence(self) -> str | None:
        return tipped_sentence(self.physics)


def replay_physics(bag_path: str | Path, settings=None, scene: str | None = "paper_task",
                   timestep: float = DEFAULT_TIMESTEP, **kwargs) -> PhysicsReplay:
    """Replay ``bag_path`` in core mode on the twin; BagError / ReplayError / TwinError
    with a message for what cannot be replayed."""
    from morphoarms_ros.session.core_replay import replay_core

    run = PhysicsRun(scene, timestep)
    result = replay_core(bag_path, settings, physics=run, **kwargs)
    return PhysicsReplay(result, run, run.report(result.report.primitives))
