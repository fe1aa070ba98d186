"""What robot_state_publisher computes, without ROS: the transforms of a URDF.

:class:`TfTree` reads a URDF (any, not only ours: ``station.robot_model.parse_urdf``
gives the joints), and for a joint state returns the transforms of its movable joints
(revolute, continuous, prismatic; a mimic joint follows its master), as
robot_state_publisher puts them on ``/tf``; its fixed joints are :meth:`static_transforms`,
for ``/tf_static``. Each transform is the child link's frame in its parent link's frame:
the joint's origin (xyz, then roll-pitch-yaw), then the motion about or along its axis.
A joint whose position is not in the joint state (or is not finite) is left out, as
robot_state_publisher does.

:func:`planar_transform` and :func:`pose_transform` give a body pose as a transform
(odom -> base_link from the gait's estimate, world -> twin/base_link from the twin), and
:func:`scene_markers` the task scene (ball, box) as marker data. The node
(``nodes/tf_publisher_node.py``) and the session recorders turn these into messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Mapping

from morphoarms_ros.station.robot_model import ModelError, parse_urdf

Quat = tuple[float, float, float, float]  # x, y, z, w
Vec3 = tuple[float, float, float]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class Transform:
    """``child`` in ``parent``: a point p of the child is ``rotation * p + translation``."""
    parent: str
    child: str
    translation: Vec3
    rotation: Quat


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> Quat:
    """URDF's rpy (fixed axes X, Y, Z: R = Rz(yaw) Ry(pitch) Rx(roll)) as (x, y, z, w)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def axis_angle_quaternion(axis: Iterable[float], angle: float) -> Quat:
    x, y, z = axis
    norm = math.sqrt(x * x + y * y + z * z)
    if norm == 0.0:
        raise ModelError("a joint axis is the zero vector")
    s = math.sin(angle / 2) / norm
    return (x * s, y * s, z * s, math.cos(angle / 2))


def quaternion_multiply(a: Quat, b: Quat) -> Quat:
    """The Hamilton product a * b of (x, y, z, w) quaternions: mocap.rotations has the
    same, but importing it loads scipy (1.4 s here), which a recording does not need."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def yaw_quaternion(yaw: float) -> Quat:
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def rotate(q: Quat, v: Iterable[float]) -> Vec3:
    """``v`` turned by the unit quaternion ``q``."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + y * tz - z * ty, vy + w * ty + z * tx - x * tz,
            vz + w * tz + x * ty - y * tx)


def compose(a: Transform, b: Transform) -> Transform:
    """``b.child`` in ``a.parent``, for ``b.parent == a.child``."""
    if a.child != b.parent:
        raise ValueError(f"cannot compose {a.parent}->{a.child} with {b.parent}->{b.child}")
    moved = rotate(a.rotation, b.translation)
    return Transform(a.parent, b.child, tuple(p + m for p, m in zip(a.translation, moved)),
                     quaternion_multiply(a.rotation, b.rotation))


@dataclass(frozen=True)
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: Vec3
    origin: Quat
    axis: Vec3
    mimic: tuple[str, float, float] | None


class TfTree:
    """The transforms of one URDF; ModelError (one sentence) for a URDF it cannot use."""

    def __init__(self, urdf: str):
        tree = parse_urdf(urdf)
        self.root: str = tree["root"]
        self._joints: list[_Joint] = []
        for joint in tree["joints"]:
            mimic = joint.get("mimic")
            self._joints.append(_Joint(
                joint["name"], joint["type"], joint["parent"], joint["child"],
                tuple(joint["xyz"]), rpy_quaternion(*joint["rpy"]), tuple(joint["axis"]),
                (mimic["joint"], mimic["multiplier"], mimic["offset"]) if mimic else None))
            if joint["type"] in MOVABLE:
                axis_angle_quaternion(joint["axis"], 0.0)  # refuses a zero axis now
        names = {j.name for j in self._joints}
        for joint in self._joints:
            if joint.mimic and joint.mimic[0] not in names:
                raise ModelError(f"joint {joint.name} mimics {joint.mimic[0]!r}, which the URDF "
                                 "does not have")
        self.links: tuple[str, ...] = (self.root,) + tuple(j.child for j in self._joints)

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """The movable joints a joint state names (mimic joints follow their master)."""
        return tuple(j.name for j in self._joints if j.kind in MOVABLE and j.mimic is None)

    def static_transforms(self) -> list[Transform]:
        return [Transform(j.parent, j.child, j.xyz, j.origin)
                for j in self._joints if j.kind not in MOVABLE]

    def joint_transforms(self, positions: Mapping[str, float]) -> list[Transform]:
        out = []
        for joint in self._joints:
            if joint.kind not in MOVABLE:
                continue
            if joint.mimic:
                master, multiplier, offset = joint.mimic
                value = positions.get(master)
                value = None if value is None else value * multiplier + offset
            else:
                value = positions.get(joint.name)
            if value is None or not math.isfinite(value):
                continue
            if joint.kind == "prismatic":
                shift = rotate(joint.origin, tuple(a * value for a in joint.axis))
                out.append(Transform(joint.parent, joint.child,
                                     tuple(p + s for p, s in zip(joint.xyz, shift)), joint.origin))
            else:
                out.append(Transform(joint.parent, joint.child, joint.xyz, quaternion_multiply(
                    joint.origin, axis_angle_quaternion(joint.axis, value))))
        return out


def planar_transform(parent: str, child: str, x: float, y: float, z: float,
                     yaw: float) -> Transform:
    return Transform(parent, child, (float(x), float(y), float(z)), yaw_quaternion(yaw))


def pose_transform(parent: str, child: str, xyz: Iterable[float], quat_xyzw: Iterable[float]) -> Transform:
    """A pose as a transform; the quaternion is normalised (ValueError if it is zero or
    not finite: a pose message can be wrong)."""
    x, y, z, w = (float(v) for v in quat_xyzw)
    position = tuple(float(v) for v in xyz)
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(norm) and norm > 1e-9) or not all(map(math.isfinite, position)):
        raise ValueError(f"{parent}->{child}: the pose is not finite or its quaternion is zero")
    return Transform(parent, child, position, (x / norm, y / norm, z / norm, w / norm))


@dataclass(frozen=True)
class MarkerData:
    """One visualization_msgs/Marker, ROS-free: a CUBE or SPHERE in ``frame``."""
    ns: str
    id: int
    shape: str  # "cube" or "sphere"
    frame: str
    position: Vec3
    scale: Vec3
    rgba: tuple[float, float, float, float]
    yaw: float = 0.0


def scene_markers(scene, frame: str = "world", ball_xyz: Vec3 | None = None) -> list[MarkerData]:
    """The task scene (``description.mjcf.Scene``) in ``frame``: the ball (at
    ``ball_xyz`` when known, e.g. from the twin, else resting where the scene puts it)
    and the open box as its floor and four walls."""
    ball = ball_xyz or (scene.ball_xy[0], scene.ball_xy[1], scene.ball_radius)
    d = 2 * scene.ball_radius
    markers = [MarkerData("ball", 0, "sphere", frame, tuple(map(float, ball)), (d, d, d),
                          (0.8, 0.9, 0.1, 1.0))]
    bx, by = scene.box_xy
    half, wall, height = scene.box_inner / 2, scene.box_wall, scene.box_height
    brown = (0.6, 0.4, 0.2, 1.0)
    outer = 2 * (half + wall)
    markers.append(MarkerData("box", 0, "cube", frame, (bx, by, wall / 2), (outer, outer, wall), brown))
    for index, (dx, dy, sx, sy) in enumerate((
            (half + wall / 2, 0.0, wall, outer), (-half - wall / 2, 0.0, wall, outer),
            (0.0, half + wall / 2, outer, wall), (0.0, -half - wall / 2, outer, wall)), start=1):
        markers.append(MarkerData("box", index, "cube", frame, (bx + dx, by + dy, height / 2),
                                  (sx, sy, height), brown))
    return markers


def _tf_publisher_parameters():
    from firmware_bridge.params import ParamSpec
    from morphoarms_ros.description.mjcf import SCENES

    return (
        ParamSpec("robot_description", "", "URDF to publish and take the transforms from "
                  "(empty: the one 'morphoarms description' prints, from config/)", read_only=True),
        ParamSpec("scene", "paper_task", "Task scene whose ball and box go on /scene_markers, "
                  "and which places odom in the world ('none': neither)",
                  choices=tuple(sorted(SCENES)) + ("none",), read_only=True),
        ParamSpec("world_frame", "world", "Frame of the scene and of the twin's poses",
                  read_only=True),
        ParamSpec("odom_frame", "odom", "The kinematic estimate's frame (gait_node frame.odom), "
                  "placed in the world at the scene's start pose", read_only=True),
        ParamSpec("twin_frame", "twin/base_link", "Frame of the twin's ground-truth body pose",
                  read_only=True),
        ParamSpec("publish_odom", True, "odom -> base_link on /tf from /body_odom", read_only=True),
        ParamSpec("robot_state", True, "/robot_description, the URDF's fixed joints on /tf_static "
                  "and its joints on /tf (false: robot_state_publisher does that)", read_only=True),
    )


#: tf_publisher_node's parameters (config/tf_publisher.yaml holds the same defaults).
TF_PUBLISHER_PARAMETERS = _tf_publisher_parameters()


def default_urdf() -> str:
    """The URDF of ``morphoarms description``: from config/gait.yaml and config/robot.yaml."""
    from morphoarms_ros.description.model import model_from_config
    from morphoarms_ros.description.urdf import to_urdf

    return to_urdf(model_from_config())


def scene_origin(scene, parent: str, child: str) -> Transform:
    """Where the scene puts the robot's start (the kinematic estimate's origin)."""
    return planar_transform(parent, child, scene.robot_xy[0], scene.robot_xy[1], 0.0,
                            scene.robot_yaw)
