"""The graph to Foxglove, live, where foxglove_bridge is not installed (the PyPI wheels).

An rclpy node that subscribes to the robot's and the session's topics as raw CDR and
logs each message, unchanged, to a Foxglove WebSocket server (the ``foxglove-sdk``
package) on a channel with the topic's ``ros2msg`` schema, so Foxglove decodes it as it
does from foxglove_bridge or a bag. The latched topics (``/robot_description``,
``/tf_static``, ``/scene_markers``) are logged again every ``relatch_period`` seconds:
the server keeps no history, and a viewer that connects later still gets the robot.
Serves loopback unless told otherwise. ``morphoarms foxglove`` runs it.
"""
from __future__ import annotations

from typing import Mapping

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from morphoarms_ros import topics
from morphoarms_ros.session.robot_topics import LATCHED_TOPICS
from morphoarms_ros.session.session_topics import SESSION_TYPES, ros_message_class

#: What goes to Foxglove: the session topics (the robot's included) and the twin's.
FOXGLOVE_TYPES: dict[str, str] = {
    **SESSION_TYPES,
    topics.BODY_ODOM: "nav_msgs/msg/Odometry",
    topics.TWIN_BODY_POSE: "geometry_msgs/msg/PoseStamped",
    topics.TWIN_BALL_POSE: "geometry_msgs/msg/PoseStamped",
    topics.TWIN_JOINT_TORQUES: "sensor_msgs/msg/JointState",
}


def ros2msg_schema(msgtype: str) -> str:
    """The concatenated .msg text of a type and everything it uses, as rosbag2 stores it
    and Foxglove reads it (``ros2msg``)."""
    from morphoarms_ros.session.bags import session_typestore

    text, _ = session_typestore().generate_msgdef(msgtype, ros_version=2)
    return text


class FoxgloveRelay(Node):
    def __init__(self, host: str = "127.0.0.1", port: int = 8765, relatch_period: float = 1.0,
                 types: Mapping[str, str] | None = None, **kwargs) -> None:
        import foxglove

        super().__init__("morphoarms_foxglove", **kwargs)
        try:
            self.server = foxglove.start_server(name="morphoarms", host=host, port=port)
        except Exception as exc:  # the SDK's own error type: a port in use, a bad address
            raise OSError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        self.counts: dict[str, int] = {}
        self._latched: dict[str, bytes] = {}
        self._channels = {}
        for topic, msgtype in (types or FOXGLOVE_TYPES).items():
            self._channels[topic] = foxglove.Channel(
                topic, message_encoding="cdr",
                schema=foxglove.Schema(name=msgtype, encoding="ros2msg",
                                       data=ros2msg_schema(msgtype).encode()))
            latched = topic in LATCHED_TOPICS
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1 if latched else 100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                             else DurabilityPolicy.VOLATILE)
            self.counts[topic] = 0
            self.create_subscription(ros_message_class(msgtype), topic,
                                     lambda raw, topic=topic: self._relay(topic, bytes(raw)),
                                     qos, raw=True)
        self.create_timer(relatch_period, self._relatch)
        self.get_logger().info(f"Foxglove: ws://{host}:{self.port} ({len(self._channels)} topics)")

    @property
    def port(self) -> int:
        return self.server.port

    def _relay(self, topic: str, raw: bytes) -> None:
        self.counts[topic] += 1
        if topic in LATCHED_TOPICS:
            self._latched[topic] = raw
        self._channels[topic].log(raw, log_time=self.get_clock().now().nanoseconds)

    def _relatch(self) -> None:
        now = self.get_clock().now().nanoseconds
        for topic, raw in self._latched.items():
            self._channels[topic].log(raw, log_time=now)

    def close(self) -> None:
        self.server.stop()
