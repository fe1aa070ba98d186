"""The motion primitives: each plans a joint trajectory of all 16 joints from the pose
the last one ended in.

Steps come from the gait type (``gait.type``, morphoarms_ros/gait/gaits/); the rest is
shared: a rotation turns all shoulders with the feet down, then brings the limbs back one
by one; the mode switch turns the side limbs forward and raises the front limb; the arm
moves the front limb's gripper by inverse kinematics. A primitive that needs the initial
position (stance) first returns to it, limb by limb.
"""
from __future__ import annotations

from typing import Mapping

from firmware_bridge.joints import LIMBS, MANIPULATOR_LIMB, STANCE
from morphoarms_ros.gait.builder import (OPPOSITE_LIMB, STEP_LEADING_LIMB, Builder,
                                         compensation, j, limb_goals, toward)
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.gaits import STEP_PLANNERS
from morphoarms_ros.gait.trajectory import PlanError, Trajectory
from morphoarms_ros.kinematics import IKError, forward_kinematics, inverse_kinematics, limb_angles

__all__ = ["STEP_LEADING_LIMB", "OPPOSITE_LIMB", "MANIPULATOR_LIMB", "ARM_DIRECTIONS", "toward",
           "compensation", "plan_step", "plan_rotation", "plan_to_stance", "manipulation_pose",
           "plan_to_manipulation", "plan_to_locomotion", "plan_arm", "plan_gripper"]

ARM_DIRECTIONS = {"arm_forward": (1, 0, 0), "arm_backward": (-1, 0, 0), "arm_left": (0, 1, 0),
                  "arm_right": (0, -1, 0), "arm_up": (0, 0, 1), "arm_down": (0, 0, -1)}


def plan_step(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    """A step of the configured gait type from ``start``."""
    return STEP_PLANNERS[config.gait_type](config, word, start)


def plan_rotation(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    """rotate_left turns the body counter-clockwise: the shoulders turn clockwise with the
    feet on the ground, then each limb steps back to stance."""
    angle = config["rotation.angle"] * (-1.0 if word == "rotate_left" else 1.0)
    b = Builder(config, start)
    b.all_to_stance()
    b.move({j(limb, "shoulder"): angle for limb in LIMBS}, "turn all shoulders")
    # The limbs come back in the turn's own sense, so that both turns are mirror images.
    b.all_to_stance(b.return_order if angle > 0 else _mirrored(b.return_order))
    return b.trajectory(word, config.duration("rotation"))


def _mirrored(order: tuple[str, ...]) -> tuple[str, ...]:
    """The same order seen in a mirror through the front-back axis (left and right swap)."""
    swap = {"left": "right", "right": "left"}
    return tuple(swap.get(limb, limb) for limb in order)


def plan_to_stance(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    """From any pose (a rotation stopped half-way) safely back to stance."""
    b = Builder(config, start)
    b.all_to_stance()
    return b.trajectory(word, config.duration("cancel_rotation"))


def manipulation_pose(config: GaitConfig, start: Mapping[str, float]) -> dict[str, float]:
    """The pose of manipulation mode: side limbs turned forward, front limb raised."""
    pose = dict(start)
    for limb in LIMBS:
        for kind in STANCE:
            pose[j(limb, kind)] = STANCE[kind]
    for limb in ("left", "right"):
        pose[j(limb, "shoulder")] = toward(limb, MANIPULATOR_LIMB) * config["manipulation.side_angle"]
    pose[j(MANIPULATOR_LIMB, "upper_arm")] = config["manipulation.upper_arm"]
    pose[j(MANIPULATOR_LIMB, "forearm")] = config["manipulation.forearm"]
    return pose


def plan_to_manipulation(config: GaitConfig, start: Mapping[str, float]) -> Trajectory:
    target = manipulation_pose(config, start)
    b = Builder(config, start)
    b.all_to_stance()
    for limb in ("right", "left"):
        b.reposition(limb, target[j(limb, "shoulder")])
    b.move(b.lifted(MANIPULATOR_LIMB), f"lift {MANIPULATOR_LIMB}")
    b.move({j(MANIPULATOR_LIMB, k): target[j(MANIPULATOR_LIMB, k)] for k in STANCE},
           f"raise {MANIPULATOR_LIMB}")
    return b.trajectory("switch_mode", config.duration("switch_mode"))


def plan_to_locomotion(config: GaitConfig, start: Mapping[str, float]) -> Trajectory:
    b = Builder(config, start)
    b.all_to_stance(order=(MANIPULATOR_LIMB, "left", "right", "back"))
    return b.trajectory("switch_mode", config.duration("switch_mode"))


def plan_arm(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    """Move the manipulator's gripper by arm.increment along a body axis through IK."""
    geometry = config.geometry
    current = limb_angles(start, MANIPULATOR_LIMB)
    tip = forward_kinematics(MANIPULATOR_LIMB, current, geometry)
    step = config["arm.increment"]
    target = tuple(c + step * d for c, d in zip(tip, ARM_DIRECTIONS[word]))
    try:
        goal = inverse_kinematics(MANIPULATOR_LIMB, target, geometry, config.limits, near=current)
    except IKError as exc:
        raise PlanError(str(exc)) from None
    b = Builder(config, start)
    b.move(limb_goals(MANIPULATOR_LIMB, goal), word)
    return b.trajectory(word, config.duration("arm"))


def plan_gripper(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    angle = config["gripper.open"] if word == "gripper_open" else config["gripper.closed"]
    b = Builder(config, start)
    b.move({j(MANIPULATOR_LIMB, "gripper"): angle}, word)
    return b.trajectory(word, config.duration("gripper"))

