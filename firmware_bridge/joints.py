"""The robot's 16 joints: names, limbs and limits, shared by every layer.

Joint names are ``{limb}_{kind}``: limbs ``front``, ``right``, ``back``, ``left`` (the
walking directions, one limb along each), kinds ``shoulder`` (yaw, MX-28), ``upper_arm``
(pitch, MX-106), ``forearm`` (pitch, MX-64) and ``gripper`` (AX-12A).

Angles are radians in the authors' convention: the standing pose is shoulder 0,
upper arm -30 deg, forearm -60 deg (negative is downward).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping

LIMBS: tuple[str, ...] = ("front", "right", "back", "left")
#: The limb that becomes the manipulator in manipulation mode.
MANIPULATOR_LIMB = "front"
LIMB_KINDS: tuple[str, ...] = ("shoulder", "upper_arm", "forearm")
JOINT_KINDS: tuple[str, ...] = LIMB_KINDS + ("gripper",)


def joint_name(limb: str, kind: str) -> str:
    return f"{limb}_{kind}"


def split_joint_name(name: str) -> tuple[str, str]:
    """``front_upper_arm`` -> (``front``, ``upper_arm``); ValueError for an unknown name."""
    for kind in JOINT_KINDS:
        suffix = "_" + kind
        if name.endswith(suffix) and name[: -len(suffix)] in LIMBS:
            return name[: -len(suffix)], kind
    raise ValueError(f"unknown joint {name!r}")


#: All 16 joint names, limb-major (front first), each limb shoulder, upper arm, forearm, gripper.
JOINT_NAMES: tuple[str, ...] = tuple(joint_name(l, k) for l in LIMBS for k in JOINT_KINDS)

#: The standing pose (forearm vertical): shoulder 0, upper arm -30 deg, forearm -60 deg.
STANCE: Mapping[str, float] = {
    "shoulder": 0.0,
    "upper_arm": -math.pi / 6,
    "forearm": -math.pi / 3,
}

#: Default limits per joint kind (radians, inclusive): the paper's for the limb joints.
DEFAULT_LIMITS: Mapping[str, tuple[float, float]] = {
    "shoulder": (-math.pi / 6, math.pi / 6),
    "upper_arm": (-math.pi / 2, math.pi / 4),
    "forearm": (-math.pi / 2, math.pi / 2),
    # Gripper: 0 closed, positive opens; the AX-12A's range is about +-2.618 rad.
    "gripper": (-0.2, 1.6),
}

#: Numerical slack when checking a goal against its limits, so that a goal computed to
#: sit exactly on a limit (pi/6 from a trajectory) is not refused for a rounding error.
LIMIT_TOLERANCE = 1e-9


class LimitError(ValueError):
    """A goal names an unknown joint, is not finite, or lies outside the joint's limits."""

    def __init__(self, joint: str, message: str):
        super().__init__(f"{joint}: {message}")
        self.joint = joint


@dataclass(frozen=True)
class JointLimits:
    """Inclusive [lower, upper] limits for each of the 16 joints, in radians."""

    limits: Mapping[str, tuple[float, float]] = field(
        default_factory=lambda: {n: DEFAULT_LIMITS[split_joint_name(n)[1]] for n in JOINT_NAMES}
    )

    @classmethod
    def from_kinds(cls, per_kind: Mapping[str, tuple[float, float]] | None = None,
                   per_joint: Mapping[str, tuple[float, float]] | None = None) -> "JointLimits":
        """Limits from per-kind values (missing kinds keep the defaults) and per-joint overrides."""
        kinds = dict(DEFAULT_LIMITS)
        kinds.update(per_kind or {})
        limits = {n: tuple(kinds[split_joint_name(n)[1]]) for n in JOINT_NAMES}
        for name, value in (per_joint or {}).items():
            split_joint_name(name)
            limits[name] = tuple(value)
        for name, (lo, hi) in limits.items():
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name}: limits [{lo}, {hi}] are not an interval")
        return cls(limits)

    def __getitem__(self, joint: str) -> tuple[float, float]:
        return self.limits[joint]

    @cached_property
    def _bounds(self) -> dict[str, tuple[float, float]]:
        """Per joint, the limits widened by LIMIT_TOLERANCE (computed once)."""
        return {joint: (lo - LIMIT_TOLERANCE, hi + LIMIT_TOLERANCE)
                for joint, (lo, hi) in self.limits.items()}

    def check(self, joint: str, angle: float) -> None:
        """Raise LimitError unless ``angle`` is a finite value within ``joint``'s limits."""
        bounds = self._bounds.get(joint)
        if bounds is None:
            raise LimitError(joint, "unknown joint")
        if not isinstance(angle, (int, float)) or not math.isfinite(angle):
            raise LimitError(joint, f"goal {angle!r} is not a finite number")
        if not (bounds[0] <= angle <= bounds[1]):
            lo, hi = self.limits[joint]
            raise LimitError(
                joint, f"goal {angle:.6f} rad is outside the limits [{lo:.6f}, {hi:.6f}]")

    def check_all(self, goals: Mapping[str, float]) -> None:
        """Check every goal; the first bad one raises (nothing is clamped). A float within
        its joint's bounds passes here (it is finite); any other goal is left to
        :meth:`check`, which says what is wrong with it (or accepts an int)."""
        bounds = self._bounds
        for joint, angle in goals.items():
            joint_bounds = bounds.get(joint)
            if (joint_bounds is None or type(angle) is not float
                    or not joint_bounds[0] <= angle <= joint_bounds[1]):
                self.check(joint, angle)

    def within(self, joint: str, angle: float) -> bool:
        try:
            self.check(joint, angle)
        except LimitError:
            return False
        return True


def stance_pose(gripper: float = 0.0) -> dict[str, float]:
    """All 16 joints in the standing pose (grippers at ``gripper``)."""
    pose = {}
    for limb in LIMBS:
        for kind in LIMB_KINDS:
            pose[joint_name(limb, kind)] = STANCE[kind]
        pose[joint_name(limb, "gripper")] = gripper
    return pose


def limits_from_params(params: Mapping[str, object]) -> JointLimits:
    """JointLimits from flattened parameters ``joint_limits.<kind>: [lo, hi]`` (as in
    config/robot.yaml); kinds not given keep their defaults."""
    per_kind = {}
    for kind in JOINT_KINDS:
        value = params.get(f"joint_limits.{kind}")
        if value is None:
            continue
        pair = list(value)  # type: ignore[arg-type]
        if len(pair) != 2:
            raise ValueError(f"joint_limits.{kind} must be [lower, upper], got {value!r}")
        per_kind[kind] = (float(pair[0]), float(pair[1]))
    return JointLimits.from_kinds(per_kind)
