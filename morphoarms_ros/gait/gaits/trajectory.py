"""The authors' second gait (their ``Gait2Walk``, robot.md): the shoulders stay at 0 and
each foot runs one closed path in its limb's vertical plane, solved by two-link inverse
kinematics: a straight stroke on the ground at depth h = L_UA sin 30 deg + L_FA -
``trajectory.clearance`` below the upper-arm joint, from S = ``stroke_start`` x
sqrt((L_UA + L_FA)^2 - h^2) in front of that joint back to ``stroke_end`` x S, then a
return through the air (a half ellipse ``arc_height`` x the stroke high, where the authors
use an Archimedes spiral compressed to half its height). The leading limb runs the path
forwards, the limb to its right half a cycle behind, the trailing and left limbs
backwards; ``PHASES`` fixes the reading of "backwards" (see docs/gait.md). A step command
runs ``trajectory.cycles`` cycles of ``trajectory.cycle_time`` each, then the limbs go
back to the initial position one by one, both at the servos' speed.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from firmware_bridge.joints import JOINT_NAMES, LIMBS, STANCE
from morphoarms_ros.gait.builder import Builder, limb_goals, step_limbs
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.trajectory import Path, PlanError, Trajectory, to_pose, to_vector
from morphoarms_ros.kinematics import (IKError, LIMB_DIRECTIONS, inverse_kinematics,
                                       inverse_kinematics_many, shoulder_position)

#: Per role: (direction the path is run in, phase at the cycle's start). The opposite
#: limbs share their ground strokes (leading with trailing, right with left), so that two
#: opposite feet carry the body while the other two return through the air.
PHASES = {"leading": (1.0, 0.0), "trailing": (-1.0, 0.5),
          "right": (1.0, 0.5), "left": (-1.0, 1.0)}


class FootPath:
    """The closed foot path of one limb: ``at(u)`` for u in [0, 1) gives (reach, depth)
    from the upper-arm joint (m): the stroke for u < 0.5, the return for u >= 0.5."""

    def __init__(self, config: GaitConfig):
        g = config.geometry
        self.depth = g.upper_arm * math.sin(-STANCE["upper_arm"]) + g.forearm - config["trajectory.clearance"]
        longest = math.sqrt(max(0.0, (g.upper_arm + g.forearm) ** 2 - self.depth ** 2))
        self.far = config["trajectory.stroke_start"] * longest
        self.near = config["trajectory.stroke_end"] * longest
        if self.far - self.near < 1e-3:
            raise PlanError("trajectory gait: the stroke is empty (stroke_start <= stroke_end)")
        self.height = config["trajectory.arc_height"] * (self.far - self.near)

    def at(self, u: float) -> tuple[float, float]:
        u %= 1.0
        if u < 0.5:
            return self.far - (self.far - self.near) * (u / 0.5), self.depth
        phi = math.pi * (1.0 - (u - 0.5) / 0.5)  # pi at the near end, 0 at the far end
        centre, radius = (self.far + self.near) / 2, (self.far - self.near) / 2
        return centre + radius * math.cos(phi), self.depth - self.height * math.sin(phi)

    def at_many(self, u):
        """:meth:`at` of an array of u: (reach, depth) arrays."""
        u = np.mod(u, 1.0)
        stroke = u < 0.5
        phi = math.pi * (1.0 - (u - 0.5) / 0.5)
        centre, radius = (self.far + self.near) / 2, (self.far - self.near) / 2
        reach = np.where(stroke, self.far - (self.far - self.near) * (u / 0.5),
                         centre + radius * np.cos(phi))
        depth = np.where(stroke, self.depth, self.depth - self.height * np.sin(phi))
        return reach, depth


def _roles(word: str) -> dict[str, str]:
    leading, trailing, _ = step_limbs(word)
    i = LIMBS.index(leading)
    # LIMBS runs clockwise seen from above (front, right, back, left): the limb after the
    # leading one is to its right.
    return {leading: "leading", trailing: "trailing", LIMBS[(i + 1) % 4]: "right",
            LIMBS[(i + 3) % 4]: "left"}


def plan_step(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    geometry = config.geometry
    path = FootPath(config)
    roles = _roles(word)

    def angles(limb: str, u: float, near):
        reach, depth = path.at(u)
        base = shoulder_position(limb, geometry)
        heading = LIMB_DIRECTIONS[limb]
        horizontal = geometry.shoulder_link + reach
        target = (base.x + horizontal * math.cos(heading), base.y + horizontal * math.sin(heading),
                  -depth)
        try:
            return inverse_kinematics(limb, target, geometry, None, near=near)
        except IKError as exc:
            raise PlanError(f"trajectory gait: {exc}") from None

    def angles_many(limb: str, u, near):
        """:func:`angles` of an array of u: an (N, 3) array."""
        reach, depth = path.at_many(u)
        base = shoulder_position(limb, geometry)
        heading = LIMB_DIRECTIONS[limb]
        horizontal = geometry.shoulder_link + reach
        targets = np.stack([base.x + horizontal * math.cos(heading),
                            base.y + horizontal * math.sin(heading), -depth], 1)
        try:
            return inverse_kinematics_many(limb, targets, geometry, near)
        except IKError as exc:
            raise PlanError(f"trajectory gait: {exc}") from None

    def phase(limb: str, tau: float) -> float:
        direction, offset = PHASES[roles[limb]]
        return direction * tau + offset

    b = Builder(config, start)
    b.all_to_stance()
    stance = tuple(STANCE[k] for k in ("shoulder", "upper_arm", "forearm"))
    for limb in b.return_order:  # each foot to its place on the path, one at a time
        first = angles(limb, phase(limb, 0.0), stance)
        b.move(b.lifted(limb), f"lift {limb}")
        b.move(limb_goals(limb, first), f"to the path {limb}")
    near = {l: tuple(b.pose[f"{l}_{k}"] for k in ("shoulder", "upper_arm", "forearm")) for l in LIMBS}

    def cycle_at(tau: float):
        point = dict(b.pose)
        for limb in LIMBS:
            point.update(limb_goals(limb, angles(limb, phase(limb, tau), near[limb])))
        return to_vector(point)

    def cycle_many(taus):
        """:func:`cycle_at` of an array of tau: an (N, 16) array (every joint of the pose
        is a limb joint or a gripper, which holds)."""
        taus = np.asarray(taus, dtype=float)
        columns = {}
        for limb in LIMBS:
            limb_angles_ = angles_many(limb, phase(limb, taus), near[limb])
            for index, kind in enumerate(("shoulder", "upper_arm", "forearm")):
                columns[f"{limb}_{kind}"] = limb_angles_[:, index]
        return np.stack([columns[name] if name in columns else np.full(len(taus), b.pose[name])
                         for name in JOINT_NAMES], 1)

    cycle_time = config["trajectory.cycle_time"] * config["time_scale"]
    for k in range(int(config["trajectory.cycles"])):
        before = to_vector(b.pose)
        b.paths.append(Path(before, cycle_at(1.0), curve=cycle_at, label=f"cycle {k + 1}",
                            fixed_time=cycle_time, curve_many=cycle_many))
        b.pose = to_pose(cycle_at(1.0))
    b.all_to_stance()
    return b.trajectory(word, 0.0)  # the moves onto the path and back at the servos' speed

