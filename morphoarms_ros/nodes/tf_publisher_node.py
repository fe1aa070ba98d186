"""tf_publisher_node: the robot on the graph where robot_state_publisher is not installed.

Does robot_state_publisher's job from the same URDF (``robot_description``, default the
one ``morphoarms description`` prints): ``/robot_description`` (std_msgs/String, latched:
transient local), ``/tf_static`` for the fixed joints (latched) and ``/tf`` for the movable
joints of each ``/joint_states``, stamped with its stamp. Beside that, what the robot's
own nodes know of the body: odom -> base_link from ``/body_odom`` (gait_node's
estimate), world -> ``twin_frame`` from ``/twin/body_pose`` (the physics twin's ground
truth), world -> odom at the scene's start pose (latched), and the scene's ball and box
on ``/scene_markers`` (visualization_msgs/MarkerArray, latched; the ball follows
``/twin/ball_pose``). With ``robot_state`` false it leaves the URDF to
robot_state_publisher and publishes only the body frames and the scene. The transforms are computed by ``description.tf_tree``; a message
that cannot be used (lengths that differ, a zero quaternion) is counted and logged.
"""
from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from morphoarms_ros import topics
from morphoarms_ros.description.mjcf import SCENES
from morphoarms_ros.description.tf_tree import (TF_PUBLISHER_PARAMETERS, TfTree, default_urdf,
                                                pose_transform, scene_markers, scene_origin)
from morphoarms_ros.node_runtime import run_node
from morphoarms_ros.nodes.diagnostics import diagnostic_array
from morphoarms_ros.ros_params import declare_parameters

#: What tf2's static broadcaster and robot_state_publisher offer for latched topics.
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


def transform_message(transform, stamp) -> TransformStamped:
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = transform.parent
    msg.child_frame_id = transform.child
    t, q = msg.transform.translation, msg.transform.rotation
    t.x, t.y, t.z = (float(v) for v in transform.translation)
    q.x, q.y, q.z, q.w = (float(v) for v in transform.rotation)
    return msg


def marker_message(data, stamp) -> Marker:
    marker = Marker(ns=data.ns, id=data.id, action=Marker.ADD,
                    type=Marker.SPHERE if data.shape == "sphere" else Marker.CUBE)
    marker.header.stamp = stamp
    marker.header.frame_id = data.frame
    p = marker.pose.position
    p.x, p.y, p.z = (float(v) for v in data.position)
    marker.pose.orientation.w = 1.0
    marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in data.scale)
    c = marker.color
    c.r, c.g, c.b, c.a = (float(v) for v in data.rgba)
    return marker


class TfPublisherNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("tf_publisher_node", **kwargs)
        p = self._params = declare_parameters(self, TF_PUBLISHER_PARAMETERS)
        if p["scene"] not in SCENES and p["scene"] != "none":
            raise ValueError(f"tf_publisher_node: scene {p['scene']!r} is not one of "
                             f"{', '.join(sorted(SCENES))}, none")
        self.urdf = p["robot_description"] or default_urdf()
        self.tree = TfTree(self.urdf)  # ModelError (a ValueError): one line, exit 1
        self.scene = SCENES.get(p["scene"])
        self.rejected = 0
        self.published = 0
        self._ball = None
        self._description = self.create_publisher(String, topics.ROBOT_DESCRIPTION, LATCHED)
        self._static = self.create_publisher(TFMessage, topics.TF_STATIC, LATCHED)
        self._tf = self.create_publisher(TFMessage, topics.TF, 100)
        self._markers = self.create_publisher(MarkerArray, topics.SCENE_MARKERS, LATCHED)
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        robot_state = p["robot_state"]
        if robot_state:
            self.create_subscription(JointState, topics.JOINT_STATES, self._on_joint_states, 10)
        if p["publish_odom"]:
            self.create_subscription(Odometry, topics.BODY_ODOM, self._on_odom, 10)
        self.create_subscription(PoseStamped, topics.TWIN_BODY_POSE, self._on_twin_body, 10)
        self.create_subscription(PoseStamped, topics.TWIN_BALL_POSE, self._on_twin_ball, 10)
        self.create_timer(1.0, self._publish_diagnostics)
        stamp = self.get_clock().now().to_msg()
        if robot_state:
            self._description.publish(String(data=self.urdf))
        static = list(self.tree.static_transforms()) if robot_state else []
        if self.scene is not None:
            static.append(scene_origin(self.scene, p["world_frame"], p["odom_frame"]))
            self._publish_markers(stamp)
        if static:
            self._static.publish(TFMessage(transforms=[transform_message(t, stamp) for t in static]))
        self.get_logger().info(f"{len(self.tree.links)} links, {len(static)} fixed transforms, "
                               f"{len(self.tree.actuated_joints)} actuated joints")

    def _refuse(self, what: str, problem: str) -> None:
        self.rejected += 1
        self.get_logger().warning(f"{what} ignored: {problem}", throttle_duration_sec=1.0)

    def _send(self, transforms, stamp) -> None:
        if transforms:
            self._tf.publish(TFMessage(transforms=[transform_message(t, stamp) for t in transforms]))
            self.published += 1

    def _on_joint_states(self, msg: JointState) -> None:
        if len(msg.name) != len(msg.position):
            self._refuse("/joint_states", f"{len(msg.name)} names but {len(msg.position)} positions")
            return
        self._send(self.tree.joint_transforms(dict(zip(msg.name, msg.position))), msg.header.stamp)

    def _on_odom(self, msg: Odometry) -> None:
        self._pose(topics.BODY_ODOM, msg.header, msg.child_frame_id or self.tree.root, msg.pose.pose,
                   self._params["odom_frame"])

    def _on_twin_body(self, msg: PoseStamped) -> None:
        self._pose(topics.TWIN_BODY_POSE, msg.header, self._params["twin_frame"], msg.pose,
                   self._params["world_frame"])

    def _pose(self, topic: str, header, child: str, pose, default_parent: str) -> None:
        """``child`` in the message's frame (``default_parent`` when it names none)."""
        try:
            transform = pose_transform(header.frame_id or default_parent, child,
                                       (pose.position.x, pose.position.y, pose.position.z),
                                       (pose.orientation.x, pose.orientation.y,
                                        pose.orientation.z, pose.orientation.w))
        except ValueError as exc:
            self._refuse(topic, str(exc))
            return
        self._send([transform], header.stamp)

    def _on_twin_ball(self, msg: PoseStamped) -> None:
        position = (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z)
        if self.scene is None or not all(abs(v) < 1e6 for v in position):  # NaN fails too
            if self.scene is not None:
                self._refuse(topics.TWIN_BALL_POSE, "the position is not finite")
            return
        self._ball = position
        self._publish_markers(msg.header.stamp)

    def _publish_markers(self, stamp) -> None:
        markers = scene_markers(self.scene, self._params["world_frame"], self._ball)
        self._markers.publish(MarkerArray(markers=[marker_message(m, stamp) for m in markers]))

    def _publish_diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.rejected else DiagnosticStatus.OK
        self._diagnostics.publish(diagnostic_array(
            self.get_clock().now().to_msg(), "tf_publisher_node: transforms", level,
            f"{self.rejected} message(s) ignored" if self.rejected else "ok", "morphoarms",
            {"tf_messages": self.published, "ignored": self.rejected}))


def main(args=None) -> int:
    return run_node(lambda: TfPublisherNode(), args)


if __name__ == "__main__":
    sys.exit(main())
