"""Gait configuration: one table of parameters (firmware_bridge.params.ParamSpec) that
the node declares as ROS parameters, config/gait.yaml repeats, and GaitConfig reads."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from firmware_bridge.joints import JointLimits, limits_from_params
from firmware_bridge.params import ParamSpec, defaults
from morphoarms_ros.kinematics import LimbGeometry

XI_FORMULAS = ("paper", "corrected", "straight")


_DEG = math.pi / 180

#: Every gait_node parameter (the joint limits come from config/robot.yaml, see GaitConfig).
GAIT_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("control_rate", 50.0, "Rate of /joint_commands while moving (Hz)", (1.0, 500.0)),
    ParamSpec("idle_publish_rate", 1.0,
              "Rate of /joint_commands while idle (Hz); 0 publishes only once on becoming idle",
              (0.0, 50.0)),
    ParamSpec("status_rate", 1.0, "Rate of /gait_status besides every change (Hz)", (0.1, 50.0)),
    ParamSpec("time_scale", 1.0, "Multiplies every primitive duration", (0.1, 10.0)),
    ParamSpec("max_joint_speed", 4.0,
              "No joint goal moves faster (rad/s); a primitive is slowed down to respect it",
              (0.1, 20.0)),
    ParamSpec("duration.step", 7.0,
              "One step in any direction (s; paper: 4 s, without the balance sway)", (0.1, 120.0)),
    ParamSpec("duration.rotation", 10.0, "Rotation in place (s; paper: 10 s)", (0.1, 120.0)),
    ParamSpec("duration.cancel_rotation", 6.0,
              "Return to stance after a cancelled rotation, all four limbs (s)", (0.1, 120.0)),
    ParamSpec("duration.switch_mode", 15.0, "Mode switch (s; paper: 15 s)", (0.1, 120.0)),
    ParamSpec("duration.gripper", 5.0, "Gripper open or close (s; paper: 5 s)", (0.1, 120.0)),
    ParamSpec("duration.arm", 0.2,
              "One manipulator increment (s; paper: instant, so only the speed limit slows it)",
              (0.0, 10.0)),
    ParamSpec("geometry.body_radius", 0.15,
              "Body centre to shoulder yaw axis (m); an assumption, not in the paper", (0.0, 1.0)),
    ParamSpec("geometry.shoulder_link", 0.095, "Shoulder link L_Sh (m)", (0.0, 1.0)),
    ParamSpec("geometry.upper_arm", 0.155, "Upper arm L_UA (m)", (0.01, 1.0)),
    ParamSpec("geometry.forearm", 0.275, "Forearm L_FA (m)", (0.01, 1.0)),
    ParamSpec("step.sweep_angle", 30 * _DEG,
              "Shoulder extreme of the supporting limbs during a step (rad)", (0.01, math.pi / 2)),
    ParamSpec("step.lead_lift", 10 * _DEG,
              "Upper-arm raise of the leading and trailing limbs during the sweep (rad)",
              (0.0, math.pi / 4)),
    ParamSpec("step.sweep_time_factor", 3.0,
              "The sweep's share of a step's time, relative to its joint travel (1: every segment "
              "peaks at the same joint speed)", (0.2, 10.0)),
    ParamSpec("step.xi_formula", "paper",
              "Lift compensation: paper, corrected (authors' later code) or straight (exact chord)",
              choices=XI_FORMULAS),
    ParamSpec("balance.sway", 0.04,
              "Before a limb is lifted, the body moves until its centre is this far inside the "
              "triangle of the other three feet (m); 0 lifts without moving the body (the paper)",
              (0.0, 0.1)),
    ParamSpec("balance.sway_time_factor", 4.0,
              "A sway's share of its primitive's time, relative to its joint travel", (0.2, 20.0)),
    ParamSpec("rotation.angle", 30 * _DEG, "Shoulder rotation of a turn in place (rad)",
              (0.01, math.pi / 2)),
    ParamSpec("lift.upper_arm", 0.0, "Upper arm of a lifted limb (rad)", (-math.pi, math.pi)),
    ParamSpec("lift.forearm", -90 * _DEG, "Forearm of a lifted limb (rad)", (-math.pi, math.pi)),
    ParamSpec("manipulation.side_angle", 30 * _DEG,
              "How far the two side limbs turn forward in manipulation mode (rad)",
              (0.0, math.pi / 2)),
    ParamSpec("manipulation.upper_arm", 30 * _DEG,
              "Upper arm of the raised forward limb (rad)", (-math.pi, math.pi)),
    ParamSpec("manipulation.forearm", -80 * _DEG,
              "Forearm of the raised forward limb (rad)", (-math.pi, math.pi)),
    ParamSpec("gripper.open", 1.2, "Gripper angle when open (rad)", (-math.pi, math.pi)),
    ParamSpec("gripper.closed", 0.0, "Gripper angle when closed (rad)", (-math.pi, math.pi)),
    ParamSpec("arm.increment", 0.02, "Gripper displacement per arm command (m)", (0.001, 0.2)),
    ParamSpec("body_sim.contact_tolerance", 0.002,
              "A foot within this height of the lowest foot is on the ground (m)", (1e-5, 0.05)),
    ParamSpec("frame.odom", "odom", "Frame of /body_pose and /body_odom"),
    ParamSpec("frame.base", "base_link", "Child frame of /body_odom"),
)

GAIT_DEFAULTS: Mapping[str, Any] = defaults(GAIT_PARAMETERS)

#: The changes that give the paper's gait exactly: no sway before a lift, the sweep at the
#: joint speed of every other segment, the paper's 4 s step. On the physics twin this gait
#: barely walks (docs/twin.md); the defaults add the balance.
PAPER_GAIT: Mapping[str, Any] = {"balance.sway": 0.0, "step.sweep_time_factor": 1.0,
                                 "duration.step": 4.0}


def _read(params: Mapping[str, Any]) -> dict[str, Any]:
    values = {}
    for spec in GAIT_PARAMETERS:
        value = params.get(spec.name, spec.default)
        if isinstance(spec.default, str):
            if not isinstance(value, str):
                raise ValueError(f"{spec.name} must be a string, got {value!r}")
            if spec.choices and value not in spec.choices:
                raise ValueError(f"{spec.name} must be one of {', '.join(spec.choices)}, "
                                 f"got {value!r}")
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{spec.name} must be a number, got {value!r}")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"{spec.name} must be finite, got {value!r}")
            if spec.range and not spec.range[0] <= value <= spec.range[1]:
                raise ValueError(f"{spec.name}={value} is outside [{spec.range[0]}, {spec.range[1]}]")
        values[spec.name] = value
    return values


@dataclass(frozen=True)
class GaitConfig:
    """Everything the gait core needs. Build it with :meth:`from_params` from the flat
    dict of ``load_node_params('gait.yaml', 'gait_node')`` merged with robot.yaml's."""

    params: Mapping[str, Any] = field(default_factory=lambda: dict(GAIT_DEFAULTS))
    limits: JointLimits = field(default_factory=JointLimits)

    def __post_init__(self):
        object.__setattr__(self, "params", _read(self.params))

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "GaitConfig":
        """Gait parameters (missing ones take their defaults) and ``joint_limits.<kind>``;
        raises ValueError naming the first bad value."""
        return cls(dict(params), limits_from_params(params))

    @classmethod
    def from_files(cls, gait_file: str = "gait.yaml", robot_file: str = "robot.yaml",
                   node_name: str = "gait_node") -> "GaitConfig":
        """The configuration gait_node gets from config/robot.yaml and config/gait.yaml."""
        from morphoarms_ros.config import load_node_params

        params = load_node_params(robot_file, node_name)
        params.update(load_node_params(gait_file, node_name))
        return cls.from_params(params)

    def __getitem__(self, name: str) -> Any:
        return self.params[name]

    @functools.cached_property
    def geometry(self) -> LimbGeometry:
        p = self.params
        return LimbGeometry(p["geometry.body_radius"], p["geometry.shoulder_link"],
                            p["geometry.upper_arm"], p["geometry.forearm"])

    def duration(self, kind: str) -> float:
        return self.params[f"duration.{kind}"] * self.params["time_scale"]

    def with_changes(self, **changes: Any) -> "GaitConfig":
        """A copy with some parameters changed (dotted names given with ``__`` for ``.``)."""
        params = dict(self.params)
        params.update({k.replace("__", "."): v for k, v in changes.items()})
        return GaitConfig(params, self.limits)
