"""Core replay of a session bag with the twin in place of the kinematic body simulator.

:class:`PhysicsRun` is what ``replay_core(..., physics=...)`` attaches to the replay's
core pipeline: the twin behind its simulated STM32 and an observer; ``stopped`` ends the
replay at a tip-over. :func:`replay_physics` runs a bag that way and returns the replay's
result with the ``physics`` report (see PhysicsObserver.report);
:func:`physics_reports` replays many bags that way on every core.
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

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


def _physics_report(bag_path: str | Path, kwargs: dict) -> dict:
    return replay_physics(bag_path, **kwargs).physics


def physics_reports(bag_paths: Sequence[str | Path], jobs: int | None = None,
                    **kwargs) -> list[dict]:
    """The ``physics`` report of each bag, in order, replayed as replay_physics does
    (``kwargs`` go to it) in a pool of ``jobs`` processes (default: every core), one twin
    per process: a replay is CPU-bound in one thread, so a study of many sessions runs
    on all cores. The first error of a bag is raised."""
    if jobs is None:
        jobs = os.cpu_count() or 1
    if jobs < 1:
        raise ValueError(f"jobs must be at least 1, got {jobs}")
    if jobs == 1 or len(bag_paths) <= 1:
        return [_physics_report(bag, kwargs) for bag in bag_paths]
    with ProcessPoolExecutor(max_workers=min(jobs, len(bag_paths))) as pool:
        return list(pool.map(_physics_report, bag_paths, [kwargs] * len(bag_paths)))
