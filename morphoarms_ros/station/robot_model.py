"""The kinematic tree the page draws the robot from (pure, no rclpy).

The page receives the joints of a URDF (parent, child, origin, axis, mimic) and computes
every link's pose itself from the joint angles, so what it draws is the description's
forward kinematics, not a second model. The URDF comes from the physics twin's
``morphoarms_ros.description`` (the one source of MJCF and URDF) when that package is
installed; otherwise :func:`kinematic_urdf` writes the same chain from
``morphoarms_ros.kinematics.LimbGeometry``.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from firmware_bridge.joints import LIMBS, joint_name
from morphoarms_ros.kinematics import LIMB_DIRECTIONS, LimbGeometry


class ModelError(ValueError):
    """A URDF the page cannot draw; the message names what is wrong."""


def _floats(text: str | None, count: int, what: str) -> list[float]:
    if text is None:
        return [0.0] * count
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise ModelError(f"{what}: {text!r} is not {count} numbers") from None
    if len(values) != count or not all(map(math.isfinite, values)):
        raise ModelError(f"{what}: {text!r} is not {count} finite numbers")
    return values


def parse_urdf(text: str) -> dict:
    """The tree as JSON-able data: ``root``, ``joints`` (in an order where parents come
    first), ``tips`` (a segment to draw for each leaf link, from its visual) and ``shapes``
    (each link's visual boxes, cylinders and spheres, in the link's frame)."""
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"the URDF is not valid XML: {exc}") from None
    if robot.tag != "robot":
        raise ModelError(f"the URDF's root element is <{robot.tag}>, not <robot>")
    links = {link.get("name"): link for link in robot.findall("link")}
    joints = []
    children = set()
    for joint in robot.findall("joint"):
        name = joint.get("name")
        parent, child = joint.find("parent"), joint.find("child")
        if not name or parent is None or child is None:
            raise ModelError(f"joint {name!r} needs a name, a parent and a child")
        origin = joint.find("origin")
        axis = joint.find("axis")
        mimic = joint.find("mimic")
        entry = {
            "name": name, "type": joint.get("type", "fixed"),
            "parent": parent.get("link"), "child": child.get("link"),
            "xyz": _floats(origin.get("xyz") if origin is not None else None, 3, f"{name} origin xyz"),
            "rpy": _floats(origin.get("rpy") if origin is not None else None, 3, f"{name} origin rpy"),
            "axis": _floats(axis.get("xyz") if axis is not None else "1 0 0", 3, f"{name} axis"),
        }
        if mimic is not None:
            entry["mimic"] = {"joint": mimic.get("joint"),
                              "multiplier": float(mimic.get("multiplier", 1.0)),
                              "offset": float(mimic.get("offset", 0.0))}
        children.add(entry["child"])
        joints.append(entry)
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ModelError(f"the URDF needs exactly one root link, found {roots or 'none'}")
    ordered, known, pending = [], {roots[0]}, list(joints)
    while pending:
        ready = [j for j in pending if j["parent"] in known]
        if not ready:
            raise ModelError("joints " + ", ".join(j["name"] for j in pending)
                             + " hang from links that are not in the tree")
        for joint in ready:
            ordered.append(joint)
            known.add(joint["child"])
            pending.remove(joint)
    parents = {j["parent"] for j in joints}
    tips = []
    for name, link in links.items():
        if name in parents:
            continue
        visual = link.find("visual/origin")
        if visual is not None:
            centre = _floats(visual.get("xyz"), 3, f"{name} visual origin")
            if any(centre):
                tips.append({"link": name, "to": [2 * v for v in centre]})
    return {"root": roots[0], "joints": ordered, "tips": tips, "shapes": _shapes(links)}


def _shapes(links: dict) -> list[dict]:
    """The visual primitives the page draws solid (meshes are left to the stick figure)."""
    shapes = []
    for name, link in links.items():
        for visual in link.findall("visual"):
            origin = visual.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"{name} visual xyz")
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"{name} visual rpy")
            geometry = visual.find("geometry")
            for kind, attributes in (("box", ("size",)), ("cylinder", ("radius", "length")),
                                     ("sphere", ("radius",))):
                element = geometry.find(kind) if geometry is not None else None
                if element is None:
                    continue
                if kind == "box":
                    size = _floats(element.get("size"), 3, f"{name} box size")
                else:
                    size = [_floats(element.get(a), 1, f"{name} {kind} {a}")[0] for a in attributes]
                shapes.append({"link": name, "type": kind, "size": size, "xyz": xyz, "rpy": rpy})
    return shapes


def kinematic_urdf(geometry: LimbGeometry = LimbGeometry()) -> str:
    """A URDF of the limb chains of :mod:`morphoarms_ros.kinematics` (shoulder yaw on the
    rim, pitch joints about -y so a positive angle raises the tip), with a ``_tip`` link
    at each forearm's end. The fallback when the twin's description is not installed."""
    robot = ET.Element("robot", name="morphoarms")
    ET.SubElement(robot, "link", name="base_link")

    def joint(name, kind, parent, child, xyz, rpy=(0.0, 0.0, 0.0), axis=None):
        ET.SubElement(robot, "link", name=child)
        element = ET.SubElement(robot, "joint", name=name, type=kind)
        ET.SubElement(element, "parent", link=parent)
        ET.SubElement(element, "child", link=child)
        ET.SubElement(element, "origin", xyz=" ".join(f"{v:.12g}" for v in xyz),
                      rpy=" ".join(f"{v:.12g}" for v in rpy))
        if axis:
            ET.SubElement(element, "axis", xyz=" ".join(f"{v:g}" for v in axis))

    for limb in LIMBS:
        phi = LIMB_DIRECTIONS[limb]
        r = geometry.body_radius
        joint(joint_name(limb, "shoulder"), "revolute", "base_link", f"{limb}_shoulder_link",
              (r * math.cos(phi), r * math.sin(phi), 0.0), (0.0, 0.0, phi), (0, 0, 1))
        joint(joint_name(limb, "upper_arm"), "revolute", f"{limb}_shoulder_link",
              f"{limb}_upper_arm_link", (geometry.shoulder_link, 0.0, 0.0), axis=(0, -1, 0))
        joint(joint_name(limb, "forearm"), "revolute", f"{limb}_upper_arm_link",
              f"{limb}_forearm_link", (geometry.upper_arm, 0.0, 0.0), axis=(0, -1, 0))
        joint(f"{limb}_tip_joint", "fixed", f"{limb}_forearm_link", f"{limb}_tip",
              (geometry.forearm, 0.0, 0.0))
    return ET.tostring(robot, encoding="unicode")


def robot_urdf() -> tuple[str, str]:
    """(URDF text, where it came from): the twin's description, else the kinematic chain."""
    try:
        from morphoarms_ros.description import model_from_config, to_urdf
    except ImportError:
        return kinematic_urdf(), "morphoarms_ros.kinematics (the description is not installed)"
    return to_urdf(model_from_config()), "morphoarms_ros.description"


def forward_positions(tree: dict, angles: dict[str, float],
                      base: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)) -> dict[str, tuple]:
    """Each link's origin in the world for joint ``angles`` and a base pose (x, y, z, yaw):
    the same computation as the page's JavaScript, for tests to compare against."""
    def rotation(rpy):
        r, p, y = rpy
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
        return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr]]

    def axis_angle(axis, q):
        n = math.sqrt(sum(a * a for a in axis)) or 1.0
        x, y, z = (a / n for a in axis)
        c, s, t = math.cos(q), math.sin(q), 1 - math.cos(q)
        return [[t * x * x + c, t * x * y - s * z, t * x * z + s * y],
                [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
                [t * x * z - s * y, t * y * z + s * x, t * z * z + c]]

    def mul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

    def apply(m, v):
        return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]

    x, y, z, yaw = base
    frames = {tree["root"]: (rotation((0.0, 0.0, yaw)), [x, y, z])}
    for joint in tree["joints"]:
        rot, pos = frames[joint["parent"]]
        pos = [p + d for p, d in zip(pos, apply(rot, joint["xyz"]))]
        rot = mul(rot, rotation(joint["rpy"]))
        q = joint_value(joint, angles)
        if joint["type"] in ("revolute", "continuous"):
            rot = mul(rot, axis_angle(joint["axis"], q))
        elif joint["type"] == "prismatic":
            pos = [p + d * q for p, d in zip(pos, apply(rot, joint["axis"]))]
        frames[joint["child"]] = (rot, pos)
    return {name: tuple(pos) for name, (rot, pos) in frames.items()}


def joint_value(joint: dict, angles: dict[str, float]) -> float:
    mimic = joint.get("mimic")
    if mimic:
        return angles.get(mimic["joint"], 0.0) * mimic["multiplier"] + mimic["offset"]
    return angles.get(joint["name"], 0.0)
