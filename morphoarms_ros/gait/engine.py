"""The gait state machine (pure): commands in, joint goals out, driven by the time given.

``GaitEngine.command(word, t)`` accepts or rejects a command word at time ``t``;
``sample(t)`` gives the 16 joint goals; ``status(t)`` the mode, busy flag, progress and
counters; ``pop_events()`` the primitives started, finished or cancelled since the last
call. Time must not go backwards; gait_node feeds ROS time, the replay simulated time,
and both get exactly the same trajectories.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from firmware_bridge.joints import JOINT_NAMES, LIMBS, LimitError, stance_pose
from morphoarms_ros.body_sim import BodyPose, BodySimulator
from morphoarms_ros.gait import primitives
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.trajectory import PlanError, Trajectory
from morphoarms_ros.vocabulary import (ARM_COMMANDS, COMMANDS, GRIPPER_COMMANDS, ROTATE_COMMANDS,
                                       STEP_COMMANDS, Mode)

#: Commands each resting mode accepts (TRANSITION accepts none: it is always busy).
VALID_COMMANDS: Mapping[Mode, frozenset[str]] = {
    Mode.LOCOMOTION: frozenset(STEP_COMMANDS + ROTATE_COMMANDS + ("cancel_rotation", "switch_mode")),
    Mode.MANIPULATION: frozenset(ARM_COMMANDS + GRIPPER_COMMANDS + ("switch_mode",)),
    Mode.TRANSITION: frozenset(),
}

REASON_BUSY = "busy"
REASON_NO_ROTATION = "no rotation in progress"


@dataclass(frozen=True)
class CommandResult:
    accepted: bool
    reason: str = ""
    primitive: str = ""
    t_start: float = 0.0
    t_end: float = 0.0


@dataclass(frozen=True)
class PrimitiveEvent:
    """``kind`` is ``started`` (t_end planned), ``finished`` or ``cancelled`` (t_end actual)."""

    kind: str
    primitive: str
    t_start: float
    t_end: float


@dataclass(frozen=True)
class EngineStatus:
    t: float
    mode: Mode
    busy: bool
    active_primitive: str
    progress: float
    last_command: str
    last_accepted: bool
    last_reason: str
    commands_accepted: int
    commands_rejected: int
    #: The gait type steps are planned with (gait.type).
    gait_type: str = "paper"
    #: The running primitive's planned duration (s), and whether the servos' speed made
    #: it longer than asked (its duration parameter).
    duration: float = 0.0
    stretched: bool = False


#: The primitive that brings the robot back to stance before a new gait type is used.
TO_STANCE = "to_stance"


@dataclass
class _Active:
    trajectory: Trajectory
    t_start: float
    final_mode: Mode

    @property
    def t_end(self) -> float:
        return self.t_start + self.trajectory.duration


def start_pose(config: GaitConfig, mode: Mode) -> dict[str, float]:
    """The resting pose of a mode: stance, or the manipulation pose (gripper closed)."""
    stance = stance_pose(config["gripper.closed"])
    if mode == Mode.MANIPULATION:
        return primitives.manipulation_pose(config, stance)
    return stance


def validate_config(config: GaitConfig) -> None:
    """Raise ValueError unless every resting and lifted pose lies within the joint limits."""
    try:
        for mode in (Mode.LOCOMOTION, Mode.MANIPULATION):
            config.limits.check_all(start_pose(config, mode))
        limb = primitives.MANIPULATOR_LIMB
        config.limits.check(f"{limb}_upper_arm", config["lift.upper_arm"])
        config.limits.check(f"{limb}_forearm", config["lift.forearm"])
        config.limits.check(f"{limb}_gripper", config["gripper.open"])
        for limb in LIMBS:  # every limb's shoulder reaches both extremes in a step or a turn
            for angle in (config["step.sweep_angle"], config["rotation.angle"]):
                config.limits.check(f"{limb}_shoulder", angle)
                config.limits.check(f"{limb}_shoulder", -angle)
    except LimitError as exc:
        raise ValueError(f"gait configuration outside the joint limits: {exc}") from None
    config.joint_speed_vector  # derived once here, at start-up, not on the first command


class GaitEngine:
    """The robot's behaviour. Nothing is queued: a command arriving while a primitive runs
    is rejected with reason ``busy`` (except cancel_rotation during a rotation)."""

    def __init__(self, config: GaitConfig | None = None, mode: Mode = Mode.LOCOMOTION,
                 pose: Mapping[str, float] | None = None):
        self.config = config or GaitConfig()
        validate_config(self.config)
        if mode == Mode.TRANSITION:
            raise ValueError("the engine starts in locomotion or manipulation mode")
        self._mode = Mode(mode)
        self._pose = dict(pose) if pose is not None else start_pose(self.config, self._mode)
        if set(self._pose) != set(JOINT_NAMES):
            raise ValueError("a start pose names all 16 joints")
        self._active: _Active | None = None
        self._events: list[PrimitiveEvent] = []
        self._t = float("-inf")
        self._last = ("", False, "")
        self._accepted = 0
        self._rejected = 0

    # -- time ---------------------------------------------------------------------
    def _advance(self, t: float) -> None:
        if t > self._t:
            self._t = t
        active = self._active
        if active is not None and self._t >= active.t_end:
            self._pose = active.trajectory.sample(active.trajectory.duration)
            self._mode = active.final_mode
            self._active = None
            self._events.append(PrimitiveEvent("finished", active.trajectory.name,
                                               active.t_start, active.t_end))

    # -- queries ------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        return Mode.TRANSITION if self._active and self._active.final_mode != self._mode else self._mode

    def busy(self, t: float) -> bool:
        self._advance(t)
        return self._active is not None

    def active_trajectory(self) -> tuple[Trajectory, float] | None:
        """(trajectory, t_start) of the running primitive, if any."""
        return (self._active.trajectory, self._active.t_start) if self._active else None

    def sample(self, t: float) -> dict[str, float]:
        """All 16 joint goals at time ``t`` (the resting pose when idle)."""
        self._advance(t)
        if self._active is None:
            return dict(self._pose)
        return self._active.trajectory.sample(t - self._active.t_start)

    def status(self, t: float) -> EngineStatus:
        self._advance(t)
        active = self._active
        progress = 0.0
        if active is not None:
            span = active.trajectory.duration
            progress = min(1.0, max(0.0, (t - active.t_start) / span)) if span > 0 else 1.0
        command, accepted, reason = self._last
        return EngineStatus(t, self.mode, active is not None,
                            active.trajectory.name if active else "", progress,
                            command, accepted, reason, self._accepted, self._rejected,
                            self.config.gait_type,
                            active.trajectory.duration if active else 0.0,
                            active.trajectory.stretched if active else False)

    def status_key(self, t: float) -> tuple:
        """``status_key(self.status(t))`` without making the status: what tells one status
        from the next (all but its time, progress and duration), asked on every tick."""
        self._advance(t)
        active = self._active
        command, accepted, reason = self._last
        return (self.mode, active is not None, active.trajectory.name if active else "",
                command, accepted, reason, self._accepted, self._rejected,
                self.config.gait_type)

    def pop_events(self) -> list[PrimitiveEvent]:
        events, self._events = self._events, []
        return events

    # -- commands -----------------------------------------------------------------
    def _reject(self, word: str, reason: str) -> CommandResult:
        self._last = (word, False, reason)
        self._rejected += 1
        return CommandResult(False, reason, word)

    def command(self, word: str, t: float) -> CommandResult:
        """Run ``word`` from time ``t`` if it is valid now; otherwise say why not."""
        if not isinstance(word, str) or word not in COMMANDS:
            return self._reject(str(word), f"unknown command {word!r}")
        if t < self._t:
            return self._reject(word, f"time went backwards ({t:.3f} s < {self._t:.3f} s)")
        self._advance(t)
        active = self._active
        if active is not None:
            if word == "cancel_rotation" and active.trajectory.name in ROTATE_COMMANDS:
                return self._cancel_rotation(active, t)
            return self._reject(word, REASON_BUSY)
        if word not in VALID_COMMANDS[self._mode]:
            return self._reject(word, f"{word} is not valid in {self._mode.label} mode")
        if word == "cancel_rotation":
            return self._reject(word, REASON_NO_ROTATION)
        try:
            trajectory, final_mode = self.plan(word, self._mode, self._pose)
        except PlanError as exc:
            return self._reject(word, str(exc))
        return self._start(word, trajectory, final_mode, t)

    def set_mode(self, mode: Mode, t: float) -> CommandResult:
        """Request a mode: runs switch_mode if it differs (the SetMode service)."""
        self._advance(t)
        if self._active is None and Mode(mode) == self._mode:
            return CommandResult(True, f"already in {self._mode.label} mode")
        return self.command("switch_mode", t)

    def stop(self, t: float) -> CommandResult:
        """Stop: cancel the running primitive and hold the pose it had reached at ``t``
        (the operator's Stop button). The mode stays the one the primitive started in (a
        stopped mode switch has not switched). Idle, it holds the resting pose."""
        self._advance(t)
        active = self._active
        if active is None:
            return CommandResult(True, f"nothing running; holding the {self._mode.label} pose")
        self._pose = active.trajectory.sample(max(0.0, t - active.t_start))
        self._active = None
        self._events.append(PrimitiveEvent("cancelled", active.trajectory.name, active.t_start, t))
        self._last = ("stop", True, "")
        return CommandResult(True, f"stopped {active.trajectory.name}; holding the present pose",
                             active.trajectory.name, active.t_start, t)

    def reconfigure(self, config: GaitConfig, t: float) -> str | None:
        """Use ``config`` from now on (idle only; mode, pose and counters are kept). A new
        gait type in locomotion mode first brings the robot back to stance (the
        ``to_stance`` primitive), so that every gait starts from the initial position.
        Returns None when applied, else the reason it was refused."""
        if self.busy(t):
            return "cannot change the gait configuration while a primitive runs"
        try:
            validate_config(config)
        except ValueError as exc:
            return str(exc)
        new_type = config.gait_type != self.config.gait_type
        self.config = config
        if new_type and self._mode == Mode.LOCOMOTION:
            try:
                trajectory = primitives.plan_to_stance(config, TO_STANCE, self._pose)
            except PlanError as exc:  # cannot happen from a pose a primitive ended in
                return str(exc)
            if trajectory.paths:
                self._active = _Active(trajectory, t, self._mode)
                self._events.append(PrimitiveEvent("started", TO_STANCE, t, t + trajectory.duration))
        return None

    def plan(self, word: str, mode: Mode, pose: Mapping[str, float]) -> tuple[Trajectory, Mode]:
        """The trajectory ``word`` would run from ``pose`` in ``mode`` and the mode after
        it; raises PlanError. Does not change the engine."""
        config = self.config
        if word in STEP_COMMANDS:
            return primitives.plan_step(config, word, pose), mode
        if word in ROTATE_COMMANDS:
            return primitives.plan_rotation(config, word, pose), mode
        if word in ARM_COMMANDS:
            return primitives.plan_arm(config, word, pose), mode
        if word in GRIPPER_COMMANDS:
            return primitives.plan_gripper(config, word, pose), mode
        if word == "switch_mode":
            if mode == Mode.LOCOMOTION:
                return primitives.plan_to_manipulation(config, pose), Mode.MANIPULATION
            return primitives.plan_to_locomotion(config, pose), Mode.LOCOMOTION
        if word == "cancel_rotation":
            return primitives.plan_to_stance(config, word, pose), mode
        raise PlanError(f"no primitive for {word!r}")

    def _start(self, word: str, trajectory: Trajectory, final_mode: Mode, t: float) -> CommandResult:
        self._last = (word, True, "")
        self._accepted += 1
        self._active = _Active(trajectory, t, final_mode)
        self._events.append(PrimitiveEvent("started", word, t, t + trajectory.duration))
        self._advance(t)  # a primitive with nothing to do ends at once
        return CommandResult(True, "", word, t, t + trajectory.duration)

    def _cancel_rotation(self, active: _Active, t: float) -> CommandResult:
        pose = active.trajectory.sample(t - active.t_start)
        try:
            trajectory = primitives.plan_to_stance(self.config, "cancel_rotation", pose)
        except PlanError as exc:  # cannot happen from a pose the rotation produced
            return self._reject("cancel_rotation", str(exc))
        self._events.append(PrimitiveEvent("cancelled", active.trajectory.name, active.t_start, t))
        self._active = None
        self._pose = pose
        return self._start("cancel_rotation", trajectory, active.final_mode, t)


def timer_period_ns(period_s: float) -> int:
    """A timer period in whole nanoseconds, converted as rclpy's ``create_timer`` does:
    the core replay ticks each loop on the grid the node's timer fires on."""
    return int(float(period_s) * 1_000_000_000)


@dataclass(frozen=True)
class GaitOutputs:
    """What one call of :class:`GaitLoop` publishes: joint goals with the simulated body
    pose (``/joint_commands``, ``/body_pose``), and the status when it changed or is due."""

    joints: dict[str, float] | None = None
    body: BodyPose | None = None
    status: EngineStatus | None = None
    events: tuple[PrimitiveEvent, ...] = ()


class GaitLoop:
    """gait_node's behaviour without ROS, in the ``update(time)`` style of ros2_control:
    the engine, the body simulator and the publish policy. gait_node calls :meth:`tick`
    on its control timer and :meth:`periodic_status` on its status timer; the core replay
    calls the same methods on the same tick grid.

    Policy: joint goals every tick while a primitive runs and on the tick after it ended
    (its final pose), otherwise at ``idle_publish_rate`` (once on becoming idle if 0);
    the status whenever it changed, and at ``status_rate``."""

    def __init__(self, config: GaitConfig, mode: Mode = Mode.LOCOMOTION,
                 pose: Mapping[str, float] | None = None):
        self.engine = GaitEngine(config, mode, pose)
        self.body = BodySimulator(config.geometry, config["body_sim.contact_tolerance"])
        self.control_period = 1.0 / config["control_rate"]
        self.status_period = 1.0 / config["status_rate"]
        self._was_busy = False
        self._last_joint_publish = float("-inf")
        self._last_status_key = None

    def restart(self, t: float) -> None:
        """Start a new engine from the current pose (ROS time went back while idle)."""
        old = self.engine
        self.engine = GaitEngine(old.config, old.mode, old.sample(t))

    def start(self, t: float) -> GaitOutputs:
        """The start pose, published once when the node comes up."""
        return self._outputs(t, publish=True)

    def tick(self, t: float) -> GaitOutputs:
        busy = self.engine.busy(t)
        idle_rate = self.engine.config["idle_publish_rate"]  # may change at run time
        publish = busy or self._was_busy or (
            idle_rate > 0 and t - self._last_joint_publish >= 1.0 / idle_rate)
        self._was_busy = busy
        return self._outputs(t, publish)

    def command(self, word: str, t: float) -> tuple[CommandResult, GaitOutputs]:
        result = self.engine.command(word, t)
        return result, self._outputs(t, publish=False)

    def set_mode(self, mode: Mode, t: float) -> tuple[CommandResult, GaitOutputs]:
        result = self.engine.set_mode(mode, t)
        return result, self._outputs(t, publish=False)

    def stop(self, t: float) -> tuple[CommandResult, GaitOutputs]:
        """Stop and publish the held pose at once (the bridge sends it on the next write)."""
        result = self.engine.stop(t)
        self._was_busy = False
        return result, self._outputs(t, publish=True)

    def periodic_status(self, t: float) -> EngineStatus:
        status = self.engine.status(t)
        self._last_status_key = status_key(status)
        return status

    def _outputs(self, t: float, publish: bool) -> GaitOutputs:
        joints = body = None
        if publish:
            joints = self.engine.sample(t)
            body = self.body.update(joints, t)
            self._last_joint_publish = t
        key = self.engine.status_key(t)
        changed = key != self._last_status_key
        self._last_status_key = key
        return GaitOutputs(joints, body, self.engine.status(t) if changed else None,
                           tuple(self.engine.pop_events()))


def status_key(status: EngineStatus) -> tuple:
    return (status.mode, status.busy, status.active_primitive, status.last_command,
            status.last_accepted, status.last_reason, status.commands_accepted,
            status.commands_rejected, status.gait_type)


def stamp_parts(t: float) -> tuple[int, int]:
    """(sec, nanosec) of the header stamp gait_node gives a message published at ``t``."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)
