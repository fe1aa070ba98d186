"""MJCF of the robot (and optionally the paper's task scene), from description.model.

Each servo is a MuJoCo position actuator whose force is limited to the model's stall
torque; the joint's damping is the motor's back-EMF (stall torque / no-load speed), so a
saturated servo cannot turn faster than its no-load speed and slows under load, as the
DC motor's linear torque-speed curve says. The gains are assumptions (documented in
docs/twin.md): the proportional gain saturates at SATURATION_ERROR_RAD of error, the
armature stands for the geared rotor's reflected inertia.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from firmware_bridge.joints import MANIPULATOR_LIMB
from morphoarms_ros.description.model import FINGERS_MEET_RAD, Link, RobotModel, Shape

#: The physics time step (s): the largest at which a step's displacement, a turn and the
#: torques change by less than 2 % when it is halved (docs/twin.md, "Speed and time step";
#: at 2 ms a step's displacement moved by 5 to 10 %).
DEFAULT_TIMESTEP = 0.001
#: Joint error at which a servo's proportional torque reaches its stall torque (rad).
SATURATION_ERROR_RAD = 0.05
#: Reflected rotor inertia (kg m^2) of the MX geared motors and of the AX-12A.
ARMATURE = {"MX": 0.01, "AX": 0.002}
#: Sliding friction of the feet (hard plastic fingertips on a lab floor; docs/twin.md
#: "Foot friction": the gait's sweep drags one foot, and the real robot's 210 mm steps
#: rule out much more than 0.5) and of the ball's felt.
FOOT_FRICTION = 0.5
BALL_FRICTION = 1.0
#: Contact bits. The robot's geoms collide only with the scene, never with each other
#: (its limbs are too far apart to touch): the body and the fingertip spheres (the feet)
#: are ROBOT_BIT, the fingers and palm GRIP_BIT (they touch the ball only), and all have no
#: conaffinity; the floor and box are SCENE_BIT with a conaffinity for ROBOT_BIT; the ball
#: collides with all three.
ROBOT_BIT, GRIP_BIT, SCENE_BIT = 1, 2, 4


@dataclass(frozen=True)
class Scene:
    """The paper's task in the world frame (x east, y north, z up, metres)."""

    name: str = "paper_task"
    ball_xy: tuple[float, float] = (0.0, 0.0)
    ball_radius: float = 0.0335  # ITF 6.54..6.86 cm diameter
    ball_mass: float = 0.057     # ITF 56.0..59.4 g
    #: "the box was near the object, which was located 0.2 meters north": read as the box
    #: 0.2 m north of the ball (the sentence allows other readings).
    box_xy: tuple[float, float] = (0.0, 0.2)
    box_inner: float = 0.16      # inner width of the open box (m)
    box_height: float = 0.07
    box_wall: float = 0.006
    robot_xy: tuple[float, float] = (2.0, 1.0)

    @property
    def robot_yaw(self) -> float:
        """Facing the ball with the forward limb."""
        return math.atan2(self.ball_xy[1] - self.robot_xy[1], self.ball_xy[0] - self.robot_xy[0])


SCENES = {"paper_task": Scene()}


def _f(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _shape(body: ET.Element, shape: Shape) -> None:
    attrs = {"name": shape.name} if shape.name else {}
    # Only the manipulator grasps: the other limbs' finger pads are drawn but never collide.
    pad_of_a_walker = "_pad_" in shape.name and not shape.name.startswith(MANIPULATOR_LIMB + "_")
    if not shape.contact or pad_of_a_walker:
        attrs.update(contype="0", conaffinity="0")
    elif shape.kind == "capsule" or shape.name.endswith("palm"):
        # Fingers and palm touch the ball, never the floor: the feet are the fingertip
        # spheres.
        attrs.update(contype=str(GRIP_BIT), conaffinity="0", condim="4")
    else:
        attrs.update(contype=str(ROBOT_BIT), conaffinity="0")
    if shape.kind == "capsule":
        ET.SubElement(body, "geom", type="capsule", fromto=_f(shape.a + shape.b),
                      size=f"{shape.radius:.9g}", **attrs)
    elif shape.kind == "sphere":
        ET.SubElement(body, "geom", type="sphere", pos=_f(shape.a), size=f"{shape.radius:.9g}",
                      **attrs)
    elif shape.kind == "cylinder":
        ET.SubElement(body, "geom", type="cylinder", pos=_f(shape.a),
                      size=_f((shape.radius, shape.half_size[2])), **attrs)
    else:
        ET.SubElement(body, "geom", type="box", pos=_f(shape.a), size=_f(shape.half_size), **attrs)


def _body(parent: ET.Element, link: Link, children: dict[str, list[Link]]) -> None:
    attrs = {"name": link.name, "pos": _f(link.origin_xyz)}
    if link.origin_yaw:
        attrs["euler"] = _f((0.0, 0.0, link.origin_yaw))
    body = ET.SubElement(parent, "body", **attrs)
    if link.parent is None:
        ET.SubElement(body, "freejoint", name="base")
    inertial = link.inertial
    ET.SubElement(body, "inertial", pos=_f(inertial.com), mass=f"{inertial.mass:.9g}",
                  diaginertia=_f(inertial.diag))
    joint = link.joint
    if joint is not None:
        family = "AX" if (joint.servo is None or joint.servo.name.startswith("AX")) else "MX"
        damping = joint.servo.back_emf_damping if joint.servo else 0.0
        lower = joint.lower
        if family == "AX":
            # Closed fingers meet at the tip and cannot pass each other: a hard stop, which
            # carries the floor's load on a standing foot (a goal below it only squeezes).
            lower = max(lower, FINGERS_MEET_RAD)
        ET.SubElement(body, "joint", name=joint.name, type="hinge", axis=_f(joint.axis),
                      range=f"{lower:.17g} {joint.upper:.17g}", damping=f"{damping:.9g}",
                      armature=f"{ARMATURE[family]:g}")
    for shape in link.shapes:
        _shape(body, shape)
    for site, xyz in link.sites.items():
        ET.SubElement(body, "site", name=site, pos=_f(xyz), size="0.005")
    for child in children.get(link.name, []):
        _body(body, child, children)


def standing_height(model: RobotModel) -> float:
    """Height of base_link over the floor in the stance (forearm vertical), fingertip
    spheres touching the floor."""
    from firmware_bridge.joints import STANCE
    from morphoarms_ros.description.model import FINGER_RADIUS

    g = model.geometry
    return -(g.upper_arm * math.sin(STANCE["upper_arm"])
             + g.forearm * math.sin(STANCE["upper_arm"] + STANCE["forearm"])) + FINGER_RADIUS


def _box(world: ET.Element, scene: Scene) -> None:
    box = ET.SubElement(world, "body", name="box", pos=_f((*scene.box_xy, 0.0)))
    half, wall, height = scene.box_inner / 2, scene.box_wall, scene.box_height
    scenery = {"contype": str(SCENE_BIT), "conaffinity": str(ROBOT_BIT), "rgba": "0.6 0.4 0.2 1"}
    ET.SubElement(box, "geom", name="box_floor", type="box", pos=_f((0, 0, wall / 2)),
                  size=_f((half + wall, half + wall, wall / 2)), **scenery)
    for name, pos, size in (
            ("box_north", (0, half + wall / 2, height / 2), (half + wall, wall / 2, height / 2)),
            ("box_south", (0, -half - wall / 2, height / 2), (half + wall, wall / 2, height / 2)),
            ("box_east", (half + wall / 2, 0, height / 2), (wall / 2, half, height / 2)),
            ("box_west", (-half - wall / 2, 0, height / 2), (wall / 2, half, height / 2))):
        ET.SubElement(box, "geom", name=name, type="box", pos=_f(pos), size=_f(size), **scenery)


def to_mjcf(model: RobotModel, scene: Scene | None = None, timestep: float = DEFAULT_TIMESTEP,
            foot_friction: float = FOOT_FRICTION) -> str:
    """The MJCF document: floor, the robot on a free joint (standing at the origin, or at
    the scene's start pose), 16 position actuators named after the joints, and with a
    scene the ball (free body) and the open box."""
    root = ET.Element("mujoco", model="morphoarms" + (f"_{scene.name}" if scene else ""))
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    # A sparse Jacobian gives the same motion as a dense one, a few per cent faster here.
    ET.SubElement(root, "option", timestep=f"{timestep:g}", integrator="implicitfast",
                  cone="elliptic", impratio="10", jacobian="sparse")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", friction=f"{foot_friction:g} 0.02 0.002", condim="3",
                  rgba="0.25 0.25 0.3 1")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="640", offheight="480")
    ET.SubElement(visual, "headlight", ambient="0.45 0.45 0.45", diffuse="0.6 0.6 0.6")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", width="512",
                  height="512", rgb1="0.8 0.8 0.8", rgb2="0.7 0.7 0.7")
    ET.SubElement(asset, "material", name="grid", texture="grid", texrepeat="8 8")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0 0 4", dir="0 0 -1", directional="true")
    ET.SubElement(world, "geom", name="floor", type="plane", size="5 5 0.1", material="grid",
                  contype=str(SCENE_BIT), conaffinity=str(ROBOT_BIT))
    children: dict[str, list[Link]] = {}
    for link in model.links:
        if link.parent is not None:
            children.setdefault(link.parent, []).append(link)
    base = model.links[0]
    height = standing_height(model) + 0.002
    if scene:
        start = Link(base.name, None, (*scene.robot_xy, height), scene.robot_yaw, None,
                     base.inertial, base.shapes, base.sites)
    else:
        start = Link(base.name, None, (0.0, 0.0, height), 0.0, None, base.inertial, base.shapes,
                     base.sites)
    _body(world, start, children)
    if scene:
        ball = ET.SubElement(world, "body", name="ball",
                             pos=_f((*scene.ball_xy, scene.ball_radius + 0.0005)))
        ET.SubElement(ball, "freejoint", name="ball")
        ET.SubElement(ball, "geom", name="ball", type="sphere", size=f"{scene.ball_radius:g}",
                      mass=f"{scene.ball_mass:g}",
                      contype=str(SCENE_BIT), conaffinity=str(ROBOT_BIT | GRIP_BIT | SCENE_BIT),
                      condim="6",  # rolling resistance: a free tennis ball stops, it does not roll on
                      friction=f"{BALL_FRICTION:g} 0.02 0.002",
                      rgba="0.8 0.9 0.1 1")
        _box(world, scene)
    equality = ET.SubElement(root, "equality")
    for link in model.links:
        if link.joint is not None and link.joint.mimic:
            ET.SubElement(equality, "joint", joint1=link.joint.name, joint2=link.joint.mimic,
                          polycoef=f"0 {link.joint.mimic_multiplier:g} 0 0 0", solref="0.004 1")
    actuator = ET.SubElement(root, "actuator")
    for joint in model.joints:
        if joint.servo is None:
            continue
        stall = joint.servo.stall_torque_nm
        ET.SubElement(actuator, "position", name=joint.name, joint=joint.name,
                      kp=f"{stall / SATURATION_ERROR_RAD:.9g}",
                      ctrlrange=f"{joint.lower:.17g} {joint.upper:.17g}",
                      forcerange=f"{-stall:g} {stall:g}")
    ET.indent(root)
    return ("<!-- Generated by 'morphoarms description' from config/gait.yaml and "
            "config/robot.yaml: do not edit. -->\n" + ET.tostring(root, encoding="unicode") + "\n")
