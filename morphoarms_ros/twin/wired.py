"""The twin on the wire, in process: gait -> bridge core -> simulated STM32 -> twin.

:func:`physics_pipeline` takes the replay's core pipeline and puts the twin behind its
simulated STM32, so the physics follows exactly the frames the bridge encoded (either
profile). :class:`WiredTwin` drives it with command words at given times (the physics
studies and the paper-task script) and gives the ``physics`` report.
"""
from __future__ import annotations

import math
from typing import Callable, Iterable

import numpy as np

from firmware_bridge.stm32_sim import Stm32Sim
from morphoarms_ros.twin.observer import PhysicsObserver
from morphoarms_ros.twin.physics import DEFAULT_TIMESTEP, Twin
from morphoarms_ros.twin.servos import ServoUnits, TwinServos


ARM_WORDS = (("arm_forward", "arm_backward"), ("arm_left", "arm_right"), ("arm_up", "arm_down"))


def arm_to(twin: Twin, say: Callable[[str], bool], target, tolerance: float = 0.011,
           tries: int = 40) -> bool:
    """An operator's closed loop on the arm: ``say`` arm commands (each run to its end,
    True if the gait took it), the largest error first in the body frame, until the
    grasp point is within ``tolerance`` of ``target`` (a point, or a callable giving it,
    world frame). False when no axis can move any more (out of reach or limits)."""
    refused: set[str] = set()
    for _ in range(tries):
        body = twin.body()
        c, s = math.cos(body.yaw), math.sin(body.yaw)
        goal = target() if callable(target) else target
        e = np.asarray(goal) - twin.data.site("front_grasp").xpos
        e = np.array([c * e[0] + s * e[1], -s * e[0] + c * e[1], e[2]])
        if np.all(np.abs(e) < tolerance):
            return True
        words = [ARM_WORDS[axis][0 if e[axis] > 0 else 1] for axis in np.argsort(-np.abs(e))
                 if abs(e[axis]) >= tolerance]
        words = [w for w in words if w not in refused]
        if not words:
            return False
        if say(words[0]):
            refused.clear()
        else:
            refused.add(words[0])
    return False


def attach_twin(pipeline, twin: Twin) -> TwinServos:
    """Put ``twin`` behind ``pipeline``'s simulated STM32 (before the pipeline starts)."""
    servos = TwinServos(twin, ServoUnits(pipeline.profile, pipeline.bridge_config))
    pipeline.stm32 = Stm32Sim(pipeline.profile, physics=servos)
    return servos


class WiredTwin:
    """A core pipeline with the twin behind its STM32, commanded by words (as gait_node
    is through its Execute action: no gestures)."""

    def __init__(self, settings=None, twin: Twin | None = None, scene: str | None = "paper_task",
                 timestep: float = DEFAULT_TIMESTEP, gait_changes: dict | None = None):
        from morphoarms_ros.session.core_replay import CorePipeline, ReplaySettings

        self.pipeline = CorePipeline(settings or ReplaySettings(), trace=False)
        if gait_changes:
            config = self.pipeline.gait_config.with_changes(**gait_changes)
            self.pipeline.gait_config = config
            reason = self.pipeline.engine.reconfigure(config, 0.0)
            if reason:
                raise ValueError(reason)
        self.twin = twin or Twin(scene=scene, timestep=timestep)
        self.servos = attach_twin(self.pipeline, self.twin)
        self.observer = PhysicsObserver(self.twin).attach()
        self.pipeline.start()
        self.t = 0.0
        self.rejected: list[tuple[float, str, str]] = []

    @property
    def engine(self):
        return self.pipeline.engine

    def run_until(self, t: float) -> None:
        self.pipeline.advance(int(round(t * 1e9)))
        self.t = max(self.t, t)

    def command(self, word: str, t: float | None = None) -> bool:
        """Issue ``word`` at ``t`` (default: now); returns whether the gait accepted it."""
        self.run_until(self.t if t is None else t)
        t = self.pipeline.t_ns * 1e-9  # the pipeline's own clock (whole nanoseconds)
        result, outputs = self.pipeline.gait.command(word, t)
        self.pipeline._deliver_gait(t, outputs)
        if not result.accepted:
            self.rejected.append((t, word, result.reason))
        return result.accepted

    def finish_primitive(self, settle: float = 0.5) -> None:
        """Run until the running primitive has ended, plus ``settle`` seconds."""
        active = self.engine.active_trajectory()
        end = self.t if active is None else active[1] + active[0].duration
        self.run_until(max(end, self.t) + settle)

    def run_commands(self, words: Iterable[str], settle: float = 0.5) -> None:
        for word in words:
            self.command(word)
            self.finish_primitive(settle)

    def say(self, word: str, settle: float = 0.3) -> bool:
        """Command ``word`` now and run until it is over; True if the gait took it."""
        accepted = self.command(word)
        self.finish_primitive(settle)
        return accepted

    def primitives(self) -> list[tuple[str, float, float]]:
        report = self.pipeline.report("wired", self.t)
        return [(p.name, p.t_start, p.t_end) for p in report.primitives]

    def report(self) -> dict:
        return self.observer.report(self.primitives())
