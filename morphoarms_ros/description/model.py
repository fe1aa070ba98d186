"""The robot as one kinematic tree (pure, no ROS, no MuJoCo): links, joints, masses.

Built from the parameters the gait uses (config/gait.yaml geometry, config/robot.yaml
limits) and the servos' manufacturer data (servos.yaml); both MJCF and URDF are emitted
from this tree, so the two formats cannot disagree.

Frames follow morphoarms_ros.kinematics: ``base_link`` at the body centre in the plane
of the shoulder yaw axes, x forward, z up. Each limb's chain starts on the body rim,
rotated to the limb's direction, so in a limb's own frames x points along the limb.
The pitch joints turn about -y, so a positive angle raises the tip (the authors'
convention: upper arm from the horizontal, forearm relative to the upper arm).

Mass assumptions (the paper gives 10.4 kg in all and nothing else):
- each servo's mass is the e-manual's; the MX-28 (shoulder yaw) is fixed to the body,
  the MX-106 sits at the upper-arm joint on the shoulder link, the MX-64 at the elbow on
  the upper arm, the AX-12A on the forearm next to the gripper;
- links (carbon tube and PLA mounts): shoulder link 40 g, upper arm 60 g, forearm 80 g,
  each finger 15 g, each uniform along its length;
- everything else (two carbon disks, six MN4010 rotors and arms, battery, electronics,
  the four MX-28) is lumped into the body, a disk with the inertia of a 0.25 m radius
  plate (the rotor arms reach past the shoulders).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Mapping

import yaml

from firmware_bridge.joints import JOINT_KINDS, LIMBS, JointLimits, joint_name
from firmware_bridge.servo import KIND_MODELS
from morphoarms_ros.kinematics import LIMB_DIRECTIONS, LimbGeometry

SERVOS_FILE = Path(__file__).with_name("servos.yaml")

#: The paper's total mass (hexacopter included).
TOTAL_MASS_KG = 10.4
#: Assumed link masses (kg): see the module docstring.
LINK_MASSES_KG: Mapping[str, float] = {
    "shoulder_link": 0.040, "upper_arm": 0.060, "forearm": 0.080, "finger": 0.015}
#: Radius of the inertia disk standing for the body with its rotor arms (m).
BODY_INERTIA_RADIUS = 0.25
#: Body collision disk thickness (m).
BODY_THICKNESS = 0.06
#: Link tube radius (m), for collision and looks.
LINK_RADIUS = 0.012
#: Gripper geometry (m): fingers pivot FINGER_BASE before the tip, FINGER_GAP off the
#: forearm axis; closed, their tips meet at the forearm tip (which is the foot).
FINGER_BASE = 0.08
FINGER_GAP = 0.05
FINGER_RADIUS = 0.006
#: Each finger is a pad, not a single rod: two more rods this far above and below the
#: finger's plane (a 36 mm tall finger). A single 12 mm rod pinches the ball at one point
#: per finger; any offset of the ball from the fingers' plane then tilts the contact
#: normals, and the squeeze itself pushes the ball out of the plane (docs/twin.md, "The
#: grasp"): it slipped out during a 10 cm lift.
FINGER_PAD_HALF_HEIGHT = 0.012
#: Gripper angle at which the two fingertips touch (closed is 0 rad): the hard stop of
#: both formats (a gripper goal below it, allowed by config/robot.yaml, only squeezes).
FINGERS_MEET_RAD = 0.0
#: Where a grasped ball sits, measured back from the tip along the forearm (m).
GRASP_DEPTH = 0.03
#: The palm sits this far in front of the finger pivots, where a grasped ball's back is.
PALM_OFFSET = FINGER_BASE - GRASP_DEPTH - 0.0335 - 0.006


class DescriptionError(ValueError):
    """A parameter the robot description cannot be built from."""


@dataclass(frozen=True)
class ServoSpec:
    name: str
    mass_kg: float
    stall_torque_nm: float
    no_load_speed_rpm: float
    size_m: tuple[float, float, float]

    @property
    def no_load_speed_rad_s(self) -> float:
        return self.no_load_speed_rpm * 2 * math.pi / 60

    @property
    def back_emf_damping(self) -> float:
        """N·m·s/rad such that stall torque minus damping * speed falls to zero at the
        no-load speed: the linear torque-speed curve of a DC motor at full voltage."""
        return self.stall_torque_nm / self.no_load_speed_rad_s


@lru_cache(maxsize=4)
def load_servo_specs(path: str = str(SERVOS_FILE)) -> dict[str, ServoSpec]:
    try:
        document = yaml.safe_load(Path(path).read_text()) or {}
        specs = {}
        for name, fields in document.items():
            specs[name] = ServoSpec(name, float(fields["mass_kg"]), float(fields["stall_torque_nm"]),
                                    float(fields["no_load_speed_rpm"]),
                                    tuple(float(v) for v in fields["size_m"]))
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise DescriptionError(f"{path}: servo data is malformed: {exc}") from exc
    for spec in specs.values():
        if not (spec.mass_kg > 0 and spec.stall_torque_nm > 0 and spec.no_load_speed_rpm > 0):
            raise DescriptionError(f"{path}: {spec.name} needs positive mass, torque and speed")
    return specs


def servo_of(kind: str) -> ServoSpec:
    """The servo data of a joint kind (shoulder, upper_arm, forearm, gripper)."""
    return load_servo_specs()[KIND_MODELS[kind]]


@dataclass(frozen=True)
class Inertial:
    mass: float
    com: tuple[float, float, float]
    diag: tuple[float, float, float]  # principal moments about the com, along the link axes


@dataclass(frozen=True)
class Shape:
    """A collision/visual shape in its link's frame: a capsule from ``a`` to ``b``, a
    sphere at ``a``, a cylinder (axis z) at ``a`` or a box at ``a``."""

    kind: str  # capsule, sphere, cylinder, box
    a: tuple[float, float, float]
    b: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    half_size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = ""
    contact: bool = True


@dataclass(frozen=True)
class Joint:
    name: str
    axis: tuple[float, float, float]
    lower: float
    upper: float
    servo: ServoSpec | None  # None: a passive joint coupled to another
    mimic: str | None = None
    mimic_multiplier: float = 1.0


@dataclass(frozen=True)
class Link:
    name: str
    parent: str | None
    origin_xyz: tuple[float, float, float]
    origin_yaw: float
    joint: Joint | None
    inertial: Inertial
    shapes: tuple[Shape, ...] = ()
    sites: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)


def _rod_and_points(rod_mass: float, length: float,
                    points: list[tuple[float, float, tuple[float, float, float]]]) -> Inertial:
    """A uniform rod on the x axis from 0 to ``length`` plus boxes (mass, x, size) centred
    on the axis: combined com and principal moments (everything lies on x, so the inertia
    tensor about the com is diagonal in the link frame)."""
    parts = [(rod_mass, length / 2, (length, 2 * LINK_RADIUS, 2 * LINK_RADIUS))] + points
    mass = sum(m for m, _, _ in parts)
    com = sum(m * x for m, x, _ in parts) / mass
    ixx = iyy = izz = 0.0
    for m, x, (sx, sy, sz) in parts:
        d2 = (x - com) ** 2
        ixx += m * (sy * sy + sz * sz) / 12
        iyy += m * (sx * sx + sz * sz) / 12 + m * d2
        izz += m * (sx * sx + sy * sy) / 12 + m * d2
    return Inertial(mass, (com, 0.0, 0.0), (ixx, iyy, izz))


@dataclass(frozen=True)
class RobotModel:
    geometry: LimbGeometry
    limits: JointLimits
    links: tuple[Link, ...]

    @property
    def total_mass(self) -> float:
        return sum(link.inertial.mass for link in self.links)

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(link.joint for link in self.links if link.joint is not None)


def _limb_links(limb: str, geometry: LimbGeometry, limits: JointLimits) -> list[Link]:
    def joint(kind: str, axis) -> Joint:
        lo, hi = limits[joint_name(limb, kind)]
        return Joint(joint_name(limb, kind), axis, lo, hi, servo_of(kind))

    pitch = (0.0, -1.0, 0.0)
    direction = LIMB_DIRECTIONS[limb]
    lsh, lua, lfa = geometry.shoulder_link, geometry.upper_arm, geometry.forearm
    mx106, mx64, ax12 = servo_of("upper_arm"), servo_of("forearm"), servo_of("gripper")
    r = LINK_RADIUS
    links = [
        Link(f"{limb}_shoulder_link", "base_link",
             (geometry.body_radius * math.cos(direction), geometry.body_radius * math.sin(direction), 0.0),
             direction, joint("shoulder", (0.0, 0.0, 1.0)),
             _rod_and_points(LINK_MASSES_KG["shoulder_link"], max(lsh, 1e-3),
                             [(mx106.mass_kg, lsh, mx106.size_m)]),
             (Shape("capsule", (0.0, 0.0, 0.0), (lsh, 0.0, 0.0), r, contact=False),)),
        Link(f"{limb}_upper_arm_link", f"{limb}_shoulder_link", (lsh, 0.0, 0.0), 0.0,
             joint("upper_arm", pitch),
             _rod_and_points(LINK_MASSES_KG["upper_arm"], lua, [(mx64.mass_kg, lua, mx64.size_m)]),
             (Shape("capsule", (0.0, 0.0, 0.0), (lua, 0.0, 0.0), r, contact=False),)),
        Link(f"{limb}_forearm_link", f"{limb}_upper_arm_link", (lua, 0.0, 0.0), 0.0,
             joint("forearm", pitch),
             _rod_and_points(LINK_MASSES_KG["forearm"], lfa - FINGER_BASE,
                             [(ax12.mass_kg, lfa - FINGER_BASE - 0.02, ax12.size_m)]),
             (Shape("capsule", (0.0, 0.0, 0.0), (lfa - FINGER_BASE - 0.01, 0.0, 0.0), r,
                    name=f"{limb}_forearm_geom", contact=False),
              # The palm: the gripper housing between the finger pivots.
              Shape("box", (lfa - FINGER_BASE + PALM_OFFSET, 0.0, 0.0), radius=0.0,
                    half_size=(0.006, FINGER_GAP - 0.01, 0.018), name=f"{limb}_palm")),
             {f"{limb}_tip": (lfa, 0.0, 0.0), f"{limb}_grasp": (lfa - GRASP_DEPTH, 0.0, 0.0)}),
    ]
    # Fingers: each pivots about the forearm's z axis (in the limb's frame) at the palm;
    # closed (gripper 0) the fingertip is on the forearm axis at the tip.
    reach = math.hypot(FINGER_BASE, FINGER_GAP)
    lo, hi = limits[joint_name(limb, "gripper")]
    for side, sign in (("a", 1.0), ("b", -1.0)):
        closed_angle = -sign * math.atan2(FINGER_GAP, FINGER_BASE)
        tip = (reach * math.cos(closed_angle), reach * math.sin(closed_angle), 0.0)
        gripper_joint = Joint(joint_name(limb, "gripper") if side == "a" else f"{limb}_finger_b",
                              (0.0, 0.0, sign), lo, hi, ax12 if side == "a" else None,
                              mimic=None if side == "a" else joint_name(limb, "gripper"))
        links.append(Link(
            f"{limb}_finger_{side}", f"{limb}_forearm_link", (lfa - FINGER_BASE, sign * FINGER_GAP, 0.0),
            0.0, gripper_joint,
            Inertial(LINK_MASSES_KG["finger"], tuple(v / 2 for v in tip), (1e-6, 1e-5, 1e-5)),
            (Shape("capsule", (0.0, 0.0, 0.0), tip, FINGER_RADIUS, name=f"{limb}_finger_{side}_geom"),
             *(Shape("capsule", (0.0, 0.0, z), (tip[0], tip[1], z), FINGER_RADIUS,
                     name=f"{limb}_finger_{side}_pad_{level}")
               for level, z in (("upper", FINGER_PAD_HALF_HEIGHT), ("lower", -FINGER_PAD_HALF_HEIGHT))),
             Shape("sphere", tip, radius=FINGER_RADIUS, name=f"{limb}_foot_{side}"))))
    return links


def build_robot(geometry: LimbGeometry | None = None, limits: JointLimits | None = None,
                total_mass: float = TOTAL_MASS_KG) -> RobotModel:
    """The robot tree; raises DescriptionError for a geometry it cannot be built from."""
    geometry = geometry or LimbGeometry()
    limits = limits or JointLimits()
    if geometry.forearm <= FINGER_BASE + 0.02:
        raise DescriptionError(f"geometry.forearm {geometry.forearm} m is too short for the "
                               f"gripper ({FINGER_BASE + 0.02:.3f} m at least)")
    if geometry.body_radius < 0.05:
        raise DescriptionError(f"geometry.body_radius {geometry.body_radius} m leaves no room "
                               f"for the body (0.05 m at least)")
    limb_links = [link for limb in LIMBS for link in _limb_links(limb, geometry, limits)]
    body_mass = total_mass - sum(link.inertial.mass for link in limb_links)
    if body_mass <= 0.5:
        raise DescriptionError(f"total mass {total_mass} kg does not cover the limbs "
                               f"({total_mass - body_mass:.2f} kg)")
    radius = BODY_INERTIA_RADIUS
    body = Link("base_link", None, (0.0, 0.0, 0.0), 0.0, None,
                Inertial(body_mass, (0.0, 0.0, 0.0),
                         (body_mass * radius ** 2 / 4, body_mass * radius ** 2 / 4,
                          body_mass * radius ** 2 / 2)),
                (Shape("cylinder", (0.0, 0.0, 0.0), radius=geometry.body_radius,
                       half_size=(0.0, 0.0, BODY_THICKNESS / 2), name="body"),))
    return RobotModel(geometry, limits, (body, *limb_links))


def model_from_config(config=None) -> RobotModel:
    """The robot of a GaitConfig (default: config/gait.yaml and config/robot.yaml)."""
    from morphoarms_ros.gait.config import GaitConfig

    config = config or GaitConfig.from_files()
    return build_robot(config.geometry, config.limits)


#: Joints of the description that the firmware drives (the 16 of firmware_bridge.joints).
def actuated_joint_names() -> tuple[str, ...]:
    return tuple(joint_name(l, k) for l in LIMBS for k in JOINT_KINDS)
