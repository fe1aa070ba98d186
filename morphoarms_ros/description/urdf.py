"""URDF of the robot (for RViz and Foxglove), emitted from description.model."""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from morphoarms_ros.description.model import FINGERS_MEET_RAD, Link, RobotModel, Shape

#: The link that carries the body's inertia: KDL (robot_state_publisher) refuses an
#: inertia on the root link, so ``base_link`` (the root, the frame every other node
#: names) has none and this link, fixed at its origin, has the body's mass.
BODY_INERTIA_LINK = "base_inertia"


def _f(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _segment_origin(a, b) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """Origin (xyz, rpy) and length of a URDF cylinder (axis z) spanning a to b."""
    d = [q - p for p, q in zip(a, b)]
    length = math.sqrt(sum(v * v for v in d))
    mid = tuple((p + q) / 2 for p, q in zip(a, b))
    yaw = math.atan2(d[1], d[0])
    pitch = math.atan2(math.hypot(d[0], d[1]), d[2])
    return mid, (0.0, pitch, yaw), length


def _geometry(parent: ET.Element, shape: Shape) -> None:
    if shape.kind == "capsule":
        xyz, rpy, length = _segment_origin(shape.a, shape.b)
        ET.SubElement(parent, "origin", xyz=_f(xyz), rpy=_f(rpy))
        geometry = ET.SubElement(parent, "geometry")
        ET.SubElement(geometry, "cylinder", radius=f"{shape.radius:.9g}", length=f"{length:.9g}")
        return
    ET.SubElement(parent, "origin", xyz=_f(shape.a), rpy="0 0 0")
    geometry = ET.SubElement(parent, "geometry")
    if shape.kind == "sphere":
        ET.SubElement(geometry, "sphere", radius=f"{shape.radius:.9g}")
    elif shape.kind == "cylinder":
        ET.SubElement(geometry, "cylinder", radius=f"{shape.radius:.9g}",
                      length=f"{2 * shape.half_size[2]:.9g}")
    else:
        ET.SubElement(geometry, "box", size=_f(2 * h for h in shape.half_size))


def _inertial(element: ET.Element, link: Link) -> None:
    inertial = ET.SubElement(element, "inertial")
    ET.SubElement(inertial, "origin", xyz=_f(link.inertial.com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{link.inertial.mass:.9g}")
    ixx, iyy, izz = link.inertial.diag
    ET.SubElement(inertial, "inertia", ixx=f"{ixx:.9g}", ixy="0", ixz="0", iyy=f"{iyy:.9g}",
                  iyz="0", izz=f"{izz:.9g}")


def _link(robot: ET.Element, link: Link) -> None:
    element = ET.SubElement(robot, "link", name=link.name)
    if link.parent is not None:
        _inertial(element, link)
    else:
        holder = ET.SubElement(robot, "link", name=BODY_INERTIA_LINK)
        _inertial(holder, link)
        joint = ET.SubElement(robot, "joint", name=f"{BODY_INERTIA_LINK}_joint", type="fixed")
        ET.SubElement(joint, "parent", link=link.name)
        ET.SubElement(joint, "child", link=BODY_INERTIA_LINK)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    for shape in link.shapes:
        for tag in ("visual", "collision"):
            _geometry(ET.SubElement(element, tag), shape)


def to_urdf(model: RobotModel) -> str:
    """The URDF document: a ``base_link`` root without inertia (the body's mass is on
    the fixed ``base_inertia``) and, per limb, revolute joints
    ``{limb}_{shoulder|upper_arm|forearm|gripper}`` (the second finger mimics the
    gripper), and a fixed ``{limb}_tip`` frame at the forearm tip."""
    robot = ET.Element("robot", name="morphoarms")
    for link in model.links:
        _link(robot, link)
        if link.joint is None:
            continue
        joint = link.joint
        element = ET.SubElement(robot, "joint", name=joint.name, type="revolute")
        ET.SubElement(element, "parent", link=link.parent)
        ET.SubElement(element, "child", link=link.name)
        ET.SubElement(element, "origin", xyz=_f(link.origin_xyz), rpy=_f((0.0, 0.0, link.origin_yaw)))
        ET.SubElement(element, "axis", xyz=_f(joint.axis))
        servo = joint.servo
        effort = servo.stall_torque_nm if servo else 0.0
        velocity = servo.no_load_speed_rad_s if servo else 0.0
        # The fingers' hard stop (closed fingers meet at the tip), as in the MJCF: a goal
        # below it only squeezes, so RViz never draws the fingers through each other.
        lower = max(joint.lower, FINGERS_MEET_RAD) if link.name.endswith(("_finger_a", "_finger_b")) \
            else joint.lower
        ET.SubElement(element, "limit", lower=f"{lower:.17g}", upper=f"{joint.upper:.17g}",
                      effort=f"{effort:.9g}", velocity=f"{velocity:.9g}")
        if joint.mimic:
            ET.SubElement(element, "mimic", joint=joint.mimic, multiplier=f"{joint.mimic_multiplier:g}",
                          offset="0")
    for link in model.links:
        for site, xyz in link.sites.items():
            ET.SubElement(robot, "link", name=site)
            element = ET.SubElement(robot, "joint", name=f"{site}_joint", type="fixed")
            ET.SubElement(element, "parent", link=link.name)
            ET.SubElement(element, "child", link=site)
            ET.SubElement(element, "origin", xyz=_f(xyz), rpy="0 0 0")
    ET.indent(robot)
    return ('<?xml version="1.0"?>\n<!-- Generated by "morphoarms description" '
            'from config/gait.yaml and config/robot.yaml: do not edit. -->\n'
            + ET.tostring(robot, encoding="unicode") + "\n")
