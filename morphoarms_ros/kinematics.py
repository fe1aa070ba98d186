"""Limb kinematics of MorphoArms (pure, no ROS).

Body frame REP-103: x forward, y left, z up, origin at the body centre in the plane of
the shoulder yaw axes. Limb ``front`` points +x, ``left`` +y, ``back`` -x, ``right`` -y.
A positive shoulder angle turns the limb counter-clockwise seen from above (right hand
about +z). Pitch angles follow the authors' convention (``firmware_bridge.joints``):
the upper arm's angle is measured from the horizontal, negative downward; the forearm's
angle is relative to the upper arm, so the forearm is vertical when
``upper_arm + forearm == -pi/2`` (the stance: -30 deg, -60 deg).

Each limb is: a yaw joint on the body rim, a horizontal shoulder link ``shoulder_link``
from the yaw axis to the upper-arm pitch joint, the upper arm and the forearm; the foot
(or, for the manipulator, the gripper) is the forearm's tip.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, NamedTuple

from firmware_bridge.joints import LIMBS, STANCE, JointLimits, LimitError, joint_name

#: Direction of each limb's axis in the body frame (radians from +x, counter-clockwise).
LIMB_DIRECTIONS: Mapping[str, float] = {
    "front": 0.0, "left": math.pi / 2, "back": math.pi, "right": -math.pi / 2,
}


class Point(NamedTuple):
    x: float
    y: float
    z: float


class LimbAngles(NamedTuple):
    shoulder: float
    upper_arm: float
    forearm: float


@dataclass(frozen=True)
class LimbGeometry:
    """Link lengths in metres. ``body_radius`` (body centre to a shoulder yaw axis) is not
    in the paper nor the authors' code: 0.15 m is an assumption, a parameter."""

    body_radius: float = 0.15
    shoulder_link: float = 0.095
    upper_arm: float = 0.155
    forearm: float = 0.275

    def __post_init__(self):
        for name in ("body_radius", "shoulder_link", "upper_arm", "forearm"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"geometry.{name} must be a finite length >= 0, got {value!r}")
        if self.upper_arm <= 0 or self.forearm <= 0:
            raise ValueError("geometry.upper_arm and geometry.forearm must be > 0")

    def stance_reach(self, theta1_init: float = -STANCE["upper_arm"]) -> float:
        """l_max: horizontal distance from the yaw axis to the foot in the stance (forearm
        vertical), ``L_Sh + L_UA cos theta1_init``."""
        return self.shoulder_link + self.upper_arm * math.cos(theta1_init)


class IKError(ValueError):
    """A target the limb cannot reach, or only outside its joint limits."""


def shoulder_position(limb: str, geometry: LimbGeometry) -> Point:
    """Where ``limb``'s yaw axis meets the shoulder plane, in the body frame."""
    direction = LIMB_DIRECTIONS[limb]
    return Point(geometry.body_radius * math.cos(direction),
                 geometry.body_radius * math.sin(direction), 0.0)


def forward_kinematics(limb: str, angles: LimbAngles | tuple[float, float, float],
                       geometry: LimbGeometry) -> Point:
    """The tip (foot or gripper) of ``limb`` in the body frame for joint angles
    (shoulder, upper_arm, forearm) in radians."""
    shoulder, upper, fore = angles
    reach = (geometry.shoulder_link + geometry.upper_arm * math.cos(upper)
             + geometry.forearm * math.cos(upper + fore))
    height = geometry.upper_arm * math.sin(upper) + geometry.forearm * math.sin(upper + fore)
    heading = LIMB_DIRECTIONS[limb] + shoulder
    base = shoulder_position(limb, geometry)
    return Point(base.x + reach * math.cos(heading), base.y + reach * math.sin(heading),
                 base.z + height)


def limb_angles(pose: Mapping[str, float], limb: str) -> LimbAngles:
    """The three limb joints of ``limb`` from a 16-joint pose."""
    return LimbAngles(pose[joint_name(limb, "shoulder")], pose[joint_name(limb, "upper_arm")],
                      pose[joint_name(limb, "forearm")])


def feet_positions(pose: Mapping[str, float], geometry: LimbGeometry) -> dict[str, Point]:
    """Every limb tip in the body frame for a 16-joint pose."""
    return {limb: forward_kinematics(limb, limb_angles(pose, limb), geometry) for limb in LIMBS}


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def inverse_kinematics(limb: str, target: Point | tuple[float, float, float],
                       geometry: LimbGeometry, limits: JointLimits | None = None,
                       near: LimbAngles | tuple[float, float, float] | None = None) -> LimbAngles:
    """Closed-form joint angles that put ``limb``'s tip at ``target`` (body frame).

    Of the two elbow solutions, those within ``limits`` (if given) are kept and the one
    closest to ``near`` (default: the stance) is returned. Raises IKError when the target
    is out of reach or every solution leaves the joint limits.
    """
    x, y, z = (float(v) for v in target)
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise IKError(f"{limb}: target {target!r} is not finite")
    base = shoulder_position(limb, geometry)
    dx, dy, dz = x - base.x, y - base.y, z - base.z
    horizontal = math.hypot(dx, dy)
    if horizontal < 1e-9:
        raise IKError(f"{limb}: target lies on the shoulder yaw axis")
    a, b = geometry.upper_arm, geometry.forearm
    solutions = []
    distances = []
    # The tip may lie ahead of the yaw axis along the limb or, folded back, behind it.
    for side in (1.0, -1.0):
        shoulder = _wrap(math.atan2(dy, dx) - LIMB_DIRECTIONS[limb] + (0.0 if side > 0 else math.pi))
        reach = side * horizontal - geometry.shoulder_link
        distances.append(math.hypot(reach, dz))
        cos_elbow = (reach * reach + dz * dz - a * a - b * b) / (2 * a * b)
        if not -1.0 - 1e-12 <= cos_elbow <= 1.0 + 1e-12:
            continue
        elbow = math.acos(max(-1.0, min(1.0, cos_elbow)))
        for fore in (-elbow, elbow):
            upper = math.atan2(dz, reach) - math.atan2(b * math.sin(fore), a + b * math.cos(fore))
            solutions.append(LimbAngles(shoulder, _wrap(upper), fore))
    if not solutions:
        raise IKError(f"{limb}: target ({x:.3f}, {y:.3f}, {z:.3f}) m is out of reach "
                      f"({distances[0]:.3f} m from the upper-arm joint; reach "
                      f"{abs(a - b):.3f}..{a + b:.3f} m)")
    if limits is not None:
        errors = []
        valid = []
        for sol in solutions:
            try:
                for kind, value in zip(("shoulder", "upper_arm", "forearm"), sol):
                    limits.check(joint_name(limb, kind), value)
                valid.append(sol)
            except LimitError as exc:
                errors.append(str(exc))
        if not valid:
            raise IKError(f"{limb}: target ({x:.3f}, {y:.3f}, {z:.3f}) m needs a joint outside "
                          f"its limits ({errors[0]})")
        solutions = valid
    reference = tuple(near) if near is not None else (
        STANCE["shoulder"], STANCE["upper_arm"], STANCE["forearm"])
    return min(solutions, key=lambda s: sum((p - q) ** 2 for p, q in zip(s, reference)))


def inverse_kinematics_many(limb: str, targets, geometry: LimbGeometry,
                            near: LimbAngles | tuple[float, float, float]):
    """:func:`inverse_kinematics` (no limits) of many targets at once: an (N, 3) array of
    tips in the body frame -> an (N, 3) array of (shoulder, upper arm, forearm), the same
    choice of solution for each. A target it cannot reach raises the IKError that
    :func:`inverse_kinematics` gives for the first such target."""
    import numpy as np

    targets = np.asarray(targets, dtype=float)
    base = shoulder_position(limb, geometry)
    dx, dy, dz = targets[:, 0] - base.x, targets[:, 1] - base.y, targets[:, 2] - base.z
    horizontal = np.hypot(dx, dy)
    a, b = geometry.upper_arm, geometry.forearm
    candidates, usable = [], []
    for side in (1.0, -1.0):
        heading = np.arctan2(dy, dx) - LIMB_DIRECTIONS[limb] + (0.0 if side > 0 else math.pi)
        shoulder = np.arctan2(np.sin(heading), np.cos(heading))
        reach = side * horizontal - geometry.shoulder_link
        cos_elbow = (reach * reach + dz * dz - a * a - b * b) / (2 * a * b)
        ok = (cos_elbow >= -1.0 - 1e-12) & (cos_elbow <= 1.0 + 1e-12)
        elbow = np.arccos(np.clip(cos_elbow, -1.0, 1.0))
        for fore in (-elbow, elbow):
            upper = np.arctan2(dz, reach) - np.arctan2(b * np.sin(fore), a + b * np.cos(fore))
            candidates.append(np.stack([shoulder, np.arctan2(np.sin(upper), np.cos(upper)), fore], 1))
            usable.append(ok)
    usable = np.stack(usable)
    bad = ~np.isfinite(targets).all(1) | (horizontal < 1e-9) | ~usable.any(0)
    if bad.any():
        first = tuple(float(v) for v in targets[int(np.argmax(bad))])
        inverse_kinematics(limb, first, geometry, None, near)  # raises the sentence for it
        raise IKError(f"{limb}: target {first!r} has no solution")
    solutions = np.stack(candidates)                       # (4, N, 3)
    distance = ((solutions - np.asarray(tuple(near), dtype=float)) ** 2).sum(2)
    choice = np.where(usable, distance, np.inf).argmin(0)  # the first of equals, as min()
    return solutions[choice, np.arange(len(targets))]


def lift_compensation(theta_tilde: float, theta1_init: float, upper_arm: float,
                      shoulder_link: float = 0.0) -> float:
    """xi (radians): how much further down the upper arm turns (the forearm turning back
    by the same, so it stays vertical) while a supporting shoulder is ``theta_tilde`` from
    its nearest sweep extreme.

    ``theta1_init`` is the positive stance angle of the upper arm below the horizontal
    (30 deg by default). With ``shoulder_link == 0`` this is the paper's formula
    ``arccos((2 cos theta_tilde - 1) cos theta1_init) - theta1_init``; a positive
    shoulder link gives the authors' corrected form
    ``arccos(2 (cos theta_tilde - 1) l_max / L_UA + cos theta1_init) - theta1_init`` with
    ``l_max = L_Sh + L_UA cos theta1_init``. Raises ValueError outside its domain.
    """
    if upper_arm <= 0 or shoulder_link < 0:
        raise ValueError("upper_arm must be > 0 and shoulder_link >= 0")
    reach = shoulder_link + upper_arm * math.cos(theta1_init)
    argument = 2.0 * (math.cos(theta_tilde) - 1.0) * reach / upper_arm + math.cos(theta1_init)
    if not -1.0 <= argument <= 1.0:
        raise ValueError(f"lift compensation undefined at theta_tilde={theta_tilde:.4f} rad "
                         f"(arccos of {argument:.4f})")
    return math.acos(argument) - theta1_init


def straight_line_compensation(shoulder: float, sweep_extreme: float, theta1_init: float,
                               upper_arm: float, shoulder_link: float) -> float:
    """xi that keeps the foot exactly on the chord between the sweep extremes: the foot's
    distance from the yaw axis becomes ``l_max cos(extreme) / cos(shoulder)``, so its
    distance across the walking direction stays constant and the body goes straight."""
    reach = shoulder_link + upper_arm * math.cos(theta1_init)
    wanted = reach * math.cos(sweep_extreme) / math.cos(shoulder)
    argument = (wanted - shoulder_link) / upper_arm
    if not -1.0 <= argument <= 1.0:
        raise ValueError(f"straight-line compensation undefined at shoulder={shoulder:.4f} rad")
    return math.acos(argument) - theta1_init


def theta_tilde(shoulder: float, sweep_extreme: float) -> float:
    """The paper's theta_tilde: angle from the shoulder to its nearest sweep extreme."""
    return sweep_extreme - min(abs(shoulder), sweep_extreme)
