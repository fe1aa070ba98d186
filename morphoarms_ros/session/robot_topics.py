"""What shows the robot in a recorded session: /robot_description, /tf_static, /tf and
/scene_markers written beside a replay's outputs (no rclpy).

A replay runs gesture_node, gait_node and serial_bridge_node (or their cores), not
tf_publisher_node; so its ``--record`` writes what that node would have published from
the same outputs, through the same ``description.tf_tree``: the URDF and its fixed joints
once at the start (latched, as the node offers them), the joints' transforms from each
/joint_states, odom -> base_link from each /body_pose, the scene's ball and box. A bag
opened in Foxglove then shows the robot walking with nothing else running. The report
is made before any of this and never reads it.
"""
from __future__ import annotations

from typing import Any, Iterable, Sequence

from morphoarms_ros import topics

ROBOT_TYPES: dict[str, str] = {
    topics.ROBOT_DESCRIPTION: "std_msgs/msg/String",
    topics.TF_STATIC: "tf2_msgs/msg/TFMessage",
    topics.TF: "tf2_msgs/msg/TFMessage",
    topics.SCENE_MARKERS: "visualization_msgs/msg/MarkerArray",
}
#: Latched on the graph (transient local): a late subscriber still gets them.
LATCHED_TOPICS = (topics.ROBOT_DESCRIPTION, topics.TF_STATIC, topics.SCENE_MARKERS)


class RobotTopics:
    """Writes the robot's topics into ``writer`` (a ``bags.BagWriter``)."""

    def __init__(self, writer, scene: str = "paper_task", world_frame: str = "world",
                 odom_frame: str = "odom"):
        from morphoarms_ros.description.mjcf import SCENES
        from morphoarms_ros.description.tf_tree import TfTree, default_urdf
        from morphoarms_ros.session.bags import default_qos, session_typestore

        self.writer = writer
        self.T = session_typestore().types
        self.urdf = default_urdf()
        self.tree = TfTree(self.urdf)
        self.scene = SCENES.get(scene)
        self.world_frame, self.odom_frame = world_frame, odom_frame
        for topic, msgtype in ROBOT_TYPES.items():
            latched = topic in LATCHED_TOPICS
            writer.add_topic(topic, msgtype, [default_qos(depth=1 if latched else 100,
                                                          transient_local=latched)])

    def _stamp(self, ns: int):
        return self.T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def _header(self, ns: int, frame: str):
        return self.T["std_msgs/msg/Header"](stamp=self._stamp(ns), frame_id=frame)

    def _tf(self, transforms: Iterable, ns: int):
        T = self.T
        return T["tf2_msgs/msg/TFMessage"](transforms=[T["geometry_msgs/msg/TransformStamped"](
            header=self._header(ns, t.parent), child_frame_id=t.child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](*map(float, t.translation)),
                rotation=T["geometry_msgs/msg/Quaternion"](*map(float, t.rotation))))
            for t in transforms])

    def start(self, log_ns: int) -> None:
        """The latched topics, once, at the recording's start."""
        from morphoarms_ros.description.tf_tree import scene_origin

        self.writer.write_message(topics.ROBOT_DESCRIPTION, log_ns,
                                  self.T["std_msgs/msg/String"](data=self.urdf))
        static = list(self.tree.static_transforms())
        if self.scene is not None:
            static.append(scene_origin(self.scene, self.world_frame, self.odom_frame))
            self.markers(log_ns)
        self.writer.write_message(topics.TF_STATIC, log_ns, self._tf(static, log_ns))

    def markers(self, log_ns: int, ball_xyz: Sequence[float] | None = None) -> None:
        from morphoarms_ros.description.tf_tree import scene_markers

        T = self.T
        marker_type = T["visualization_msgs/msg/Marker"]
        out = []
        for m in scene_markers(self.scene, self.world_frame, ball_xyz):
            out.append(marker_type(
                header=self._header(log_ns, m.frame), ns=m.ns, id=m.id,
                type=marker_type.SPHERE if m.shape == "sphere" else marker_type.CUBE,
                action=marker_type.ADD,
                pose=T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](*map(float, m.position)),
                    orientation=T["geometry_msgs/msg/Quaternion"](0.0, 0.0, 0.0, 1.0)),
                scale=T["geometry_msgs/msg/Vector3"](*map(float, m.scale)),
                color=T["std_msgs/msg/ColorRGBA"](*map(float, m.rgba)),
                lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
                frame_locked=False, points=[], colors=[], texture_resource="",
                texture=T["sensor_msgs/msg/CompressedImage"](
                    header=self._header(0, ""), format="", data=_bytes()),
                uv_coordinates=[], text="", mesh_resource="",
                mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=_bytes()),
                mesh_use_embedded_materials=False))
        self.writer.write_message(topics.SCENE_MARKERS, log_ns,
                                  T["visualization_msgs/msg/MarkerArray"](markers=out))

    def joints(self, log_ns: int, stamp_ns: int, names: Sequence[str], positions: Sequence[float]) -> None:
        """/tf for a /joint_states stamped ``stamp_ns``."""
        transforms = self.tree.joint_transforms(dict(zip(names, map(float, positions))))
        if transforms:
            self.writer.write_message(topics.TF, log_ns, self._tf(transforms, stamp_ns))

    def body(self, log_ns: int, stamp_ns: int, parent: str, child: str, xyz: Sequence[float],
             quat_xyzw: Sequence[float]) -> None:
        """/tf for a body pose (odom -> base_link from /body_pose)."""
        from morphoarms_ros.description.tf_tree import pose_transform

        try:
            transform = pose_transform(parent or self.odom_frame, child, xyz, quat_xyzw)
        except ValueError:
            return  # tf_publisher_node counts such a pose and leaves it out too
        self.writer.write_message(topics.TF, log_ns, self._tf([transform], stamp_ns))


def _bytes() -> Any:
    import numpy as np

    return np.zeros(0, dtype=np.uint8)
