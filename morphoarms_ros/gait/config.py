"""Gait configuration: one table of parameters (firmware_bridge.params.ParamSpec) that
the node declares as ROS parameters, config/gait.yaml repeats, and GaitConfig reads."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from firmware_bridge.joints import JOINT_NAMES, JointLimits, limits_from_params, split_joint_name
from firmware_bridge.params import SERVO_SPEED_PARAMS, ParamSpec, defaults
from firmware_bridge.servo import KIND_MODELS, load_models
from morphoarms_ros.kinematics import LimbGeometry

XI_FORMULAS = ("paper", "corrected", "straight")
#: The gait types (gait.type), one module each under morphoarms_ros/gait/gaits/.
GAIT_TYPES = ("paper", "balanced", "trajectory")


_DEG = math.pi / 180

#: Every gait_node parameter (the joint limits come from config/robot.yaml, see GaitConfig).
GAIT_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("control_rate", 50.0, "Rate of /joint_commands while moving (Hz)", (1.0, 500.0)),
    ParamSpec("idle_publish_rate", 1.0,
              "Rate of /joint_commands while idle (Hz); 0 publishes only once on becoming idle",
              (0.0, 50.0)),
    ParamSpec("status_rate", 1.0, "Rate of /gait_status besides every change (Hz)", (0.1, 50.0)),
    ParamSpec("time_scale", 1.0, "Multiplies every primitive duration", (0.1, 10.0)),
    ParamSpec("gait.type", "paper",
              "Gait of the steps: paper (both side limbs together, the paper's 4 s), balanced "
              "(a sway before each single-limb lift) or trajectory (the authors' foot-path gait); "
              "changed only while idle, the robot first returns to stance",
              choices=GAIT_TYPES),
    ParamSpec("duration.step", 4.0, "One step in any direction (s; paper: 4 s)", (0.1, 120.0)),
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
    ParamSpec("step.xi_formula", "paper",
              "Lift compensation: paper, corrected (authors' later code) or straight (exact chord)",
              choices=XI_FORMULAS),
    ParamSpec("balance.sway", 0.04,
              "balanced gait: before a limb is lifted, the body moves until its centre is this far "
              "inside the triangle of the other three feet (m)", (0.0, 0.1)),
    ParamSpec("balance.sway_time_factor", 1.5,
              "balanced gait: a sway's share of its primitive's time, relative to its joint travel",
              (0.2, 20.0)),
    ParamSpec("balance.sweep_time_factor", 1.0,
              "balanced gait: the sweep's share of a step's time, relative to its joint travel "
              "(1: every segment peaks at the same joint speed)", (0.2, 10.0)),
    ParamSpec("balance.step_duration", 12.5,
              "balanced gait: one step (s; it replaces duration.step)", (0.1, 120.0)),
    ParamSpec("trajectory.cycle_time", 4.5,
              "trajectory gait: one foot-path cycle, stroke on the ground and return in the air "
              "(s; the authors' 2 x 200 points at 10 ms, 4 s, need 4.34 s at mx_speed 120)",
              (0.2, 60.0)),
    ParamSpec("trajectory.cycles", 3, "trajectory gait: foot-path cycles per step command", (1, 20)),
    ParamSpec("trajectory.stroke_start", 0.9,
              "trajectory gait: where the stroke starts, as a share of the longest reach S "
              "in front of the upper-arm joint", (0.1, 1.0)),
    ParamSpec("trajectory.stroke_end", 0.1,
              "trajectory gait: where the stroke ends, as a share of S", (0.0, 0.9)),
    ParamSpec("trajectory.clearance", 0.01,
              "trajectory gait: the foot path's ground line lies this much higher than the "
              "stance foot, h = L_UA sin 30 deg + L_FA - clearance below the upper-arm joint (m)",
              (0.0, 0.1)),
    ParamSpec("trajectory.arc_height", 0.15,
              "trajectory gait: height of the return arc as a share of the stroke's length "
              "(higher arcs need the forearm beyond its -90 deg limit)",
              (0.05, 2.0)),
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


SERVO_SPEED_DEFAULTS: Mapping[str, int] = defaults(SERVO_SPEED_PARAMS)


def joint_speed_limits(mx_speed: int, ax_speed: int) -> dict[str, float]:
    """The fastest each joint kind moves (rad/s) at the Moving Speed the bridge sends at
    start-up: ``units x speed_unit_rpm`` (servo_models.yaml), or the servo's no-load speed
    (description/servos.yaml) for 0, which the firmware reads as "maximum"."""
    from morphoarms_ros.description.model import servo_of

    models = load_models()
    limits = {}
    for kind, model_name in KIND_MODELS.items():
        units = ax_speed if model_name.startswith("AX") else mx_speed
        no_load = servo_of(kind).no_load_speed_rad_s
        configured = units * models[model_name].speed_unit_rpm * 2 * math.pi / 60
        limits[kind] = min(configured, no_load) if units else no_load
    return limits


def _speed_units(params: Mapping[str, Any]) -> tuple[int, int]:
    units = []
    for spec in SERVO_SPEED_PARAMS:
        value = params.get(spec.name, spec.default)
        if isinstance(value, bool) or not isinstance(value, int) \
                or not spec.range[0] <= value <= spec.range[1]:
            raise ValueError(f"{spec.name} must be an integer in [{spec.range[0]}, "
                             f"{spec.range[1]}], got {value!r}")
        units.append(value)
    return units[0], units[1]


@dataclass(frozen=True)
class GaitConfig:
    """Everything the gait core needs. Build it with :meth:`from_params` from the flat
    dict of ``load_node_params('gait.yaml', 'gait_node')`` merged with robot.yaml's."""

    params: Mapping[str, Any] = field(default_factory=lambda: dict(GAIT_DEFAULTS))
    limits: JointLimits = field(default_factory=JointLimits)
    #: (mx_speed, ax_speed): the Moving Speed units the bridge configures (robot.yaml).
    speed_units: tuple[int, int] = (SERVO_SPEED_DEFAULTS["mx_speed"], SERVO_SPEED_DEFAULTS["ax_speed"])

    def __post_init__(self):
        object.__setattr__(self, "params", _read(self.params))

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> "GaitConfig":
        """Gait parameters (missing ones take their defaults), ``joint_limits.<kind>`` and
        the servo speeds ``mx_speed`` / ``ax_speed``; raises ValueError naming the first bad
        value."""
        return cls(dict(params), limits_from_params(params), _speed_units(params))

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

    @functools.cached_property
    def speed_limits(self) -> dict[str, float]:
        """Fastest joint speed per joint kind (rad/s): what the bridge lets each servo do."""
        return joint_speed_limits(*self.speed_units)

    @functools.cached_property
    def joint_speed_vector(self) -> tuple[float, ...]:
        """The speed limit of each joint, in JOINT_NAMES order (rad/s)."""
        return tuple(self.speed_limits[split_joint_name(n)[1]] for n in JOINT_NAMES)

    @property
    def gait_type(self) -> str:
        return self.params["gait.type"]

    def duration(self, kind: str) -> float:
        return self.params[f"duration.{kind}"] * self.params["time_scale"]

    def with_changes(self, **changes: Any) -> "GaitConfig":
        """A copy with some parameters changed (dotted names given with ``__`` for ``.``)."""
        params = dict(self.params)
        params.update({k.replace("__", "."): v for k, v in changes.items()})
        return GaitConfig(params, self.limits, self.speed_units)
