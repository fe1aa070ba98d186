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


#: The operator's grasp (docs/twin.md, "The grasp"): the grasp point goes this far above
#: the ball's centre and this far from it away from the box (m). Open, the claw spans 21 cm
#: across the forearm: aimed at the ball's centre, the fingertip on the box's side lands
#: on the box's wall, 8 cm from the ball; closing slides the ball back between the fingers.
GRASP_ABOVE = 0.012
GRASP_ASIDE = 0.02
#: Lifted this far (m) once closed.
GRASP_LIFT = 0.1
#: Carried to this far beyond the box's centre, seen from the robot (m): near the robot the
#: forearm reaches its -90 deg limit before the arm gets sideways to the box.
CARRY_BEYOND = 0.03


def grasp_point(twin: Twin) -> np.ndarray:
    return np.array(twin.data.site("front_grasp").xpos)


def grasp_ball(twin: Twin, say: Callable[[str], bool], box_xy=None) -> bool | None:
    """With the gripper open in manipulation mode: reach the ball, close, lift it
    GRASP_LIFT. None when the ball is out of reach (nothing closed), else whether the ball
    came up with the fingers. Down first, then over the ball, then onto it: the arm's
    reach is a sphere about the upper-arm joint, so moving out at the raised height runs
    into its edge."""
    aside = np.zeros(3)
    if box_xy is not None:
        away = np.array(twin.ball()[:2]) - np.asarray(box_xy, dtype=float)
        aside[:2] = GRASP_ASIDE * away / np.linalg.norm(away)

    def ball(above: float):
        return lambda: np.array(twin.ball()) + aside + np.array([0.0, 0.0, above])

    def lower():
        return np.array([*grasp_point(twin)[:2], twin.ball()[2] + 0.06])

    if not (arm_to(twin, say, lower) and arm_to(twin, say, ball(0.06))
            and arm_to(twin, say, ball(GRASP_ABOVE))):
        return None
    say("gripper_close")
    arm_to(twin, say, grasp_point(twin) + np.array([0.0, 0.0, GRASP_LIFT]))
    return twin.ball()[2] > twin.scene.ball_radius + 0.05


def carry_over_box(twin: Twin, say: Callable[[str], bool]) -> bool:
    """Carry the held ball over the box at its height; True if it is then over the box's
    opening and clear of the walls (else it is put down where it is, not dropped)."""
    scene = twin.scene
    yaw = twin.body().yaw
    beyond = np.asarray(scene.box_xy) + CARRY_BEYOND * np.array([math.cos(yaw), math.sin(yaw)])
    arm_to(twin, say, np.array([*beyond, grasp_point(twin)[2]]), tolerance=0.02)
    x, y, z = twin.ball()
    inner = scene.box_inner / 2 - scene.ball_radius / 2
    if (abs(x - scene.box_xy[0]) < inner and abs(y - scene.box_xy[1]) < inner
            and z - scene.ball_radius > scene.box_height):
        return True
    arm_to(twin, say, grasp_point(twin) - np.array([0.0, 0.0, z - scene.ball_radius]))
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
