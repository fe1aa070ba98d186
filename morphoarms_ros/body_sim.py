"""Kinematic simulation of the body on flat ground (pure, no ROS).

Each update takes the 16 joint angles: the feet are placed in the body frame by forward
kinematics; the lowest feet (within a tolerance) are on the ground. A foot that touches
down is anchored where it lands; the body pose (x, y, yaw) is the rigid 2-D fit that best
keeps the anchored feet in place, and whatever the fit cannot match is foot slip, added
up per foot (the foot then rests where it slid to).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping

from firmware_bridge.joints import LIMBS, joint_name
from morphoarms_ros.kinematics import (LIMB_DIRECTIONS, LimbGeometry, feet_positions,
                                       shoulder_position)


@dataclass(frozen=True)
class BodyPose:
    """Body pose in the world (odom) frame; ``z`` is the body's height above the ground."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    z: float = 0.0
    t: float = 0.0


def _fit(body: list[tuple[float, float]], world: list[tuple[float, float]],
         yaw: float) -> tuple[float, float, float]:
    """Least-squares yaw and translation mapping ``body`` points onto ``world`` points
    (2-D Kabsch); with one point the yaw is kept."""
    n = len(body)
    bx = by = wx = wy = 0  # summed in order, as sum() does
    for (px, py), (qx, qy) in zip(body, world):
        bx += px
        by += py
        wx += qx
        wy += qy
    bx, by, wx, wy = bx / n, by / n, wx / n, wy / n
    if n >= 2:
        dot = cross = 0.0
        for (px, py), (qx, qy) in zip(body, world):
            px, py, qx, qy = px - bx, py - by, qx - wx, qy - wy
            dot += px * qx + py * qy
            cross += px * qy - py * qx
        yaw = math.atan2(cross, dot)
    c, s = math.cos(yaw), math.sin(yaw)
    return wx - (c * bx - s * by), wy - (s * bx + c * by), yaw


@dataclass
class BodySimulator:
    """Body pose from joint angles. ``update(joints, t) -> BodyPose``."""

    geometry: LimbGeometry = field(default_factory=LimbGeometry)
    contact_tolerance: float = 0.002
    pose: BodyPose = field(default_factory=BodyPose)

    def __post_init__(self):
        self._anchors: dict[str, tuple[float, float]] = {}
        self.slip: dict[str, float] = {limb: 0.0 for limb in LIMBS}
        self.path_length = 0.0
        #: Per limb, what forward kinematics needs that does not depend on the angles
        #: (its joints, its direction and where its shoulder is: x, y, z).
        self._limbs = tuple(
            (limb, joint_name(limb, "shoulder"), joint_name(limb, "upper_arm"),
             joint_name(limb, "forearm"), LIMB_DIRECTIONS[limb],
             *shoulder_position(limb, self.geometry))
            for limb in LIMBS)

    def _feet(self, joints: Mapping[str, float]) -> list[tuple[str, float, float, float]]:
        """(limb, x, y, z) of each foot in LIMBS order: kinematics.feet_positions as plain
        tuples (the same arithmetic, term by term)."""
        g = self.geometry
        link, upper_arm, forearm = g.shoulder_link, g.upper_arm, g.forearm
        cos, sin = math.cos, math.sin
        feet = []
        for limb, shoulder_j, upper_j, fore_j, direction, base_x, base_y, base_z in self._limbs:
            upper = joints[upper_j]
            both = upper + joints[fore_j]
            reach = link + upper_arm * cos(upper) + forearm * cos(both)
            height = upper_arm * sin(upper) + forearm * sin(both)
            heading = direction + joints[shoulder_j]
            feet.append((limb, base_x + reach * cos(heading), base_y + reach * sin(heading),
                         base_z + height))
        return feet

    @property
    def feet_in_contact(self) -> tuple[str, ...]:
        return tuple(limb for limb in LIMBS if limb in self._anchors)

    def _to_world(self, x: float, y: float, pose: BodyPose) -> tuple[float, float]:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        return pose.x + c * x - s * y, pose.y + s * x + c * y

    def update(self, joints: Mapping[str, float], t: float) -> BodyPose:
        feet = self._feet(joints)
        lowest = min([z for _, _, _, z in feet])
        top = lowest + self.contact_tolerance
        contact = [foot for foot in feet if foot[3] <= top]
        previous = self._anchors
        held = [foot for foot in contact if foot[0] in previous]
        before = self.pose
        if held:
            x, y, yaw = _fit([(fx, fy) for _, fx, fy, _ in held],
                             [previous[foot[0]] for foot in held], before.yaw)
        else:
            x, y, yaw = before.x, before.y, before.yaw
        self.path_length += math.hypot(x - before.x, y - before.y)
        anchors = {}
        c, s = math.cos(yaw), math.sin(yaw)
        slip = self.slip
        for limb, fx, fy, _ in contact:
            where = (x + c * fx - s * fy, y + s * fx + c * fy)  # _to_world
            old = previous.get(limb)
            if old is not None:
                slip[limb] += math.hypot(where[0] - old[0], where[1] - old[1])
            anchors[limb] = where
        self._anchors = anchors
        self.pose = pose = BodyPose(x, y, yaw, -lowest, t)
        return pose

    def feet_world(self, joints: Mapping[str, float]) -> dict[str, tuple[float, float, float]]:
        """Each foot in the world frame for ``joints`` at the current body pose."""
        feet = feet_positions(joints, self.geometry)
        out = {}
        for limb, p in feet.items():
            x, y = self._to_world(p.x, p.y, self.pose)
            out[limb] = (x, y, self.pose.z + p.z)
        return out


@dataclass(frozen=True)
class MotionSummary:
    """What a primitive did to the body, in the frame of the body at its start."""

    forward: float         # displacement along the start heading (m)
    lateral: float         # displacement to the left of the start heading (m)
    yaw: float             # change of heading (rad)
    max_deviation: float   # largest distance of the path from the start-end line (m)
    path_length: float     # distance travelled by the body centre (m)
    slip: float            # foot slip added up over all feet (m)
    poses: tuple[BodyPose, ...]


def simulate(samples: Iterable[tuple[float, Mapping[str, float]]],
             geometry: LimbGeometry | None = None, contact_tolerance: float = 0.002,
             start: BodyPose | None = None) -> MotionSummary:
    """Run the simulator over (t, joints) samples and sum up the body's motion."""
    sim = BodySimulator(geometry or LimbGeometry(), contact_tolerance, start or BodyPose())
    poses = [sim.update(joints, t) for t, joints in samples]
    if not poses:
        raise ValueError("simulate needs at least one sample")
    first, last = poses[0], poses[-1]
    c, s = math.cos(first.yaw), math.sin(first.yaw)
    dx, dy = last.x - first.x, last.y - first.y
    chord = math.hypot(dx, dy)
    deviation = 0.0
    for p in poses:
        px, py = p.x - first.x, p.y - first.y
        if chord > 1e-9:
            deviation = max(deviation, abs(dx * py - dy * px) / chord)
        else:
            deviation = max(deviation, math.hypot(px, py))
    yaw = math.atan2(math.sin(last.yaw - first.yaw), math.cos(last.yaw - first.yaw))
    return MotionSummary(c * dx + s * dy, -s * dx + c * dy, yaw, deviation, sim.path_length,
                         sum(sim.slip.values()), tuple(poses))
