"""The physics twin (pure, no ROS): the robot and its scene in MuJoCo.

:class:`Twin` builds the MJCF of ``morphoarms_ros.description`` (robot plus, by default,
the paper's task scene), holds 16 position servos (stall-torque limited, back-EMF damped,
so a goal beyond a servo's speed is followed at its real speed), and steps the physics to
the times it is given. The grasp is contact and friction only: nothing attaches the ball.
:meth:`Twin.state` is the ground truth: body pose, feet contacts, joint positions and
torques, the ball's pose.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from firmware_bridge.joints import JOINT_NAMES, LIMBS, split_joint_name, stance_pose
from morphoarms_ros.description.mjcf import (DEFAULT_TIMESTEP, FOOT_FRICTION, SCENES, Scene,
                                            to_mjcf)
from morphoarms_ros.description.model import DescriptionError, RobotModel, model_from_config, servo_of

#: Period at which step listeners (the observer) see the twin (s of twin time).
LISTENER_PERIOD = 0.01
#: Seconds the twin stands still before its clock starts, so that t = 0 is at rest.
SETTLE_S = 0.3
#: A body tilted further than this from upright has tipped over (rad); a walking step
#: rocks the body by about 12 degrees.
TIP_TILT_RAD = math.radians(30)


class TwinError(RuntimeError):
    """The twin cannot run: MuJoCo is missing, or the model cannot be built."""


def require_mujoco():
    try:
        import mujoco
    except ImportError:
        raise TwinError("the physics twin needs MuJoCo: run 'make setup' (or "
                        "'pip install mujoco==4.0.1') and try again") from None
    return mujoco


@dataclass(frozen=True)
class BodyState:
    x: float
    y: float
    z: float
    yaw: float
    tilt: float  # angle of the body's up axis from the vertical (rad)
    quat: tuple[float, float, float, float]  # w, x, y, z


@dataclass(frozen=True)
class TwinState:
    """Ground truth at time ``t``."""

    t: float
    body: BodyState
    feet_contact: Mapping[str, bool]
    joint_positions: Mapping[str, float]
    joint_torques: Mapping[str, float]
    ball: tuple[float, float, float] | None
    body_on_floor: bool


class Twin:
    """The robot (and scene) in MuJoCo. ``set_targets`` sets servo goals (radians, the
    project's convention), ``advance(t)`` steps the physics up to ``t`` seconds,
    ``state()`` reads the ground truth."""

    def __init__(self, robot: RobotModel | None = None, scene: Scene | str | None = "paper_task",
                 timestep: float = DEFAULT_TIMESTEP, settle: float = SETTLE_S,
                 foot_friction: float = FOOT_FRICTION):
        mujoco = require_mujoco()
        self._mj = mujoco
        if isinstance(scene, str):
            if scene not in SCENES:
                raise TwinError(f"unknown scene {scene!r} (known: {', '.join(sorted(SCENES))})")
            scene = SCENES[scene]
        if not (isinstance(timestep, (int, float)) and 1e-5 <= timestep <= 0.01):
            raise TwinError(f"timestep must be within 1e-5..0.01 s, got {timestep!r}")
        if not (isinstance(foot_friction, (int, float)) and 0.05 <= foot_friction <= 2.0):
            raise TwinError(f"foot_friction must be within 0.05..2, got {foot_friction!r}")
        try:
            self.robot = robot or model_from_config()
            xml = to_mjcf(self.robot, scene, timestep, foot_friction)
            self.model = mujoco.MjModel.from_xml_string(xml)
        except (DescriptionError, ValueError) as exc:
            raise TwinError(f"cannot build the twin: {exc}") from None
        self.scene = scene
        self.timestep = timestep
        self.data = mujoco.MjData(self.model)
        # Views of MjData's arrays, taken once: they alias its buffers for its lifetime,
        # and each attribute access of MjData builds a new array object.
        self._qpos_view = self.data.qpos
        self._xmat_view = self.data.xmat
        self._ctrl_view = self.data.ctrl
        self._subtree_com_view = self.data.subtree_com
        m = self.model
        self.joint_names = JOINT_NAMES
        self._actuator = np.array([m.actuator(n).id for n in JOINT_NAMES])
        first = int(self._actuator[0])
        if not np.array_equal(self._actuator, first + np.arange(len(JOINT_NAMES))):
            raise TwinError("cannot build the twin: its actuators are not in joint order")
        # The actuator arrays are indexed by a slice: a view (cheaper than a fancy index).
        self._actuators = slice(first, first + len(JOINT_NAMES))
        self._qpos = np.array([m.jnt_qposadr[m.joint(n).id] for n in JOINT_NAMES])
        self._qvel = np.array([m.jnt_dofadr[m.joint(n).id] for n in JOINT_NAMES])
        self.stall = np.array([servo_of(split_joint_name(n)[1]).stall_torque_nm for n in JOINT_NAMES])
        self._gain = m.actuator_gainprm[self._actuator, 0].copy()
        self._bias = m.actuator_biasprm[self._actuator, :3].copy()
        self._base = m.body("base_link").id
        self._base_qpos = m.jnt_qposadr[m.joint("base").id]
        self._floor = m.geom("floor").id
        self._body_geom = m.geom("body").id
        self._body_up = (self._base, 8)  # z of the body's up axis, in the xmat rows
        self._ball_qpos = m.jnt_qposadr[m.joint("ball").id] if scene else None
        self._foot_geoms = {}
        for limb in LIMBS:
            for body in (f"{limb}_finger_a", f"{limb}_finger_b"):
                bid = m.body(body).id
                for g in range(m.ngeom):
                    if m.geom_bodyid[g] == bid:
                        self._foot_geoms[g] = limb
        #: The limb of each geom that can touch the floor as a foot (geom id -> limb).
        self.foot_limbs = dict(self._foot_geoms)
        #: Live view of the torque each servo applies, JOINT_NAMES order (read it, do not
        #: keep it: it changes as the twin steps). joint_torques() gives a copy.
        self.torque_view = self.data.actuator_force[self._actuators]
        self.torque_on = True
        self.step_listeners: list[Callable[["Twin"], None]] = []
        self._listener_steps = max(1, int(round(LISTENER_PERIOD / timestep)))
        start = stance_pose()
        mj = self.data
        for name, angle in start.items():
            mj.qpos[m.jnt_qposadr[m.joint(name).id]] = angle
        for limb in LIMBS:
            mj.qpos[m.jnt_qposadr[m.joint(f"{limb}_finger_b").id]] = start[f"{limb}_gripper"]
        self.set_targets(start)
        mujoco.mj_forward(m, mj)
        if settle > 0:
            mujoco.mj_step(m, mj, nstep=int(round(settle / timestep)))
        mj.time = 0.0
        self.steps = 0

    # -- driving ------------------------------------------------------------------------
    def set_targets(self, targets: Mapping[str, float]) -> None:
        """Servo goals (radians) by joint name; a goal outside the joint's range is held at
        the range's end by the actuator's control range (the bridge refuses such goals
        before they ever reach the wire)."""
        ctrl = self._ctrl_view
        index = {n: i for i, n in enumerate(self.joint_names)}
        for name, angle in targets.items():
            ctrl[self._actuator[index[name]]] = angle

    def set_target_vector(self, targets) -> None:
        """All 16 goals at once, in JOINT_NAMES order."""
        self._ctrl_view[self._actuators] = targets

    def set_stiffness(self, saturation_error_rad: float) -> None:
        """Every servo reaches its stall torque at this position error (rad), instead of
        the model's SATURATION_ERROR_RAD: the sensitivity study's servo stiffness."""
        if not (isinstance(saturation_error_rad, (int, float)) and 0.005 <= saturation_error_rad <= 1.0):
            raise TwinError(f"saturation error must be within 0.005..1 rad, got {saturation_error_rad!r}")
        kp = self.stall / saturation_error_rad
        self._gain = kp.copy()
        self._bias[:, 1] = -kp  # a position actuator's force is kp (ctrl - q)
        if self.torque_on:
            self.model.actuator_gainprm[self._actuator, 0] = self._gain
            self.model.actuator_biasprm[self._actuator, :3] = self._bias

    def shift_body_com(self, dx: float, dy: float) -> None:
        """Move the robot's centre of mass by (dx, dy) m in the body frame, by moving the
        body's own: the sensitivity study's error in where the mass really is."""
        m = self.model
        scale = float(m.body_subtreemass[self._base]) / float(m.body_mass[self._base])
        m.body_ipos[self._base, :2] += (dx * scale, dy * scale)
        # The compiled model marks an inertial frame that coincides with the body's so that
        # MuJoCo skips body_ipos; it no longer does.
        self.model.body_sameframe[self._base] = 0

    def set_torque(self, on: bool) -> None:
        """Torque off makes every servo limp (no actuator force; the back-EMF damping stays)."""
        if on == self.torque_on:
            return
        m = self.model
        m.actuator_gainprm[self._actuator, 0] = self._gain if on else 0.0
        m.actuator_biasprm[self._actuator, :3] = self._bias if on else 0.0
        self.torque_on = on

    @property
    def time(self) -> float:
        return float(self.data.time)

    def advance(self, t: float) -> None:
        """Step the physics until its clock reaches ``t`` (to within half a step); the
        step listeners are called every LISTENER_PERIOD seconds of twin time."""
        d = self.data
        steps = int(math.floor((t - d.time) / self.timestep + 0.5))
        if steps <= 0:
            return
        mj_step, m = self._mj.mj_step, self.model
        listeners = self.step_listeners
        if not listeners:
            mj_step(m, d, steps)
            self.steps += steps
            return
        chunk = self._listener_steps
        while steps > 0:
            # Step to the next multiple of the listener period, so listeners see the same
            # instants however the caller slices time.
            to_listeners = chunk - self.steps % chunk
            if steps < to_listeners:
                mj_step(m, d, steps)
                self.steps += steps
                return
            mj_step(m, d, to_listeners)
            self.steps += to_listeners
            steps -= to_listeners
            for listener in listeners:
                listener(self)

    # -- ground truth -------------------------------------------------------------------
    def joint_positions(self) -> np.ndarray:
        return self._qpos_view[self._qpos]

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._qvel]

    def joint_torques(self) -> np.ndarray:
        """The torque each servo applies (N m), JOINT_NAMES order; at most its stall torque."""
        return self.torque_view.copy()

    def body(self) -> BodyState:
        a = self._base_qpos
        bx, by, bz, w, x, y, z = self._qpos_view[a:a + 7].tolist()
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        up = float(self._xmat_view[self._body_up])
        return BodyState(bx, by, bz, yaw, math.acos(max(-1.0, min(1.0, up))), (w, x, y, z))

    def ball(self) -> tuple[float, float, float] | None:
        if self._ball_qpos is None:
            return None
        a = self._ball_qpos
        return tuple(self._qpos_view[a:a + 3].tolist())

    def floor_contacts(self) -> tuple[dict[str, list[tuple[float, float]]], bool]:
        """Per limb, the floor contact points of its foot (world x, y); and whether the
        body itself touches the floor."""
        feet, body_on_floor, _ = self.floor_contacts_by_geom()
        return feet, body_on_floor

    def floor_contacts_by_geom(self):
        """floor_contacts, and the contact point of each foot geom touching the floor
        ({geom id: (x, y)}, the last contact of a geom if it has several)."""
        by_geom: dict[int, tuple[float, float]] = {}
        feet: dict[str, list[tuple[float, float]]] = {}
        d = self.data
        n = d.ncon
        if n == 0:
            return feet, False, by_geom
        # The contact arrays, read at once as Python lists: a dozen contacts are walked
        # faster in plain Python than through a chain of small numpy operations.
        contacts = d.contact
        pairs = contacts.geom[:n].tolist()
        positions = contacts.pos[:n, :2].tolist()
        floor, body_geom, foot = self._floor, self._body_geom, self._foot_geoms
        body_on_floor = False
        for (first, second), point in zip(pairs, positions):
            if first == floor:
                other = second
            elif second == floor:
                other = first
            else:
                continue
            limb = foot.get(other)
            if limb is not None:
                point = tuple(point)
                if limb in feet:
                    feet[limb].append(point)
                else:
                    feet[limb] = [point]
                by_geom[other] = point
            elif other == body_geom:
                body_on_floor = True
        return feet, body_on_floor, by_geom

    def centre_of_mass(self) -> tuple[float, float, float]:
        """The robot's centre of mass (the ball and box excluded)."""
        return tuple(self._subtree_com_view[self._base].tolist())

    def state(self) -> TwinState:
        feet, on_floor = self.floor_contacts()
        return TwinState(
            t=self.time, body=self.body(),
            feet_contact={limb: limb in feet for limb in LIMBS},
            joint_positions=dict(zip(self.joint_names, (float(v) for v in self.joint_positions()))),
            joint_torques=dict(zip(self.joint_names, (float(v) for v in self.joint_torques()))),
            ball=self.ball(), body_on_floor=on_floor)

    def tipped_over(self) -> bool:
        body = self.body()
        if body.tilt > TIP_TILT_RAD:
            return True
        return self.floor_contacts()[1]

    def ball_in_box(self) -> bool | None:
        """Whether the ball lies inside the open box (None without the task scene)."""
        if self.scene is None:
            return None
        x, y, z = self.ball()
        s = self.scene
        half = s.box_inner / 2
        return (abs(x - s.box_xy[0]) <= half and abs(y - s.box_xy[1]) <= half
                and z <= s.box_height)
