"""The message type of each session topic, for recording and for replay through DDS."""
from __future__ import annotations

import importlib
from typing import Any

from morphoarms_ros import topics
from morphoarms_ros.session.robot_topics import ROBOT_TYPES

POSE = "geometry_msgs/msg/PoseStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"

SESSION_TYPES: dict[str, str] = {
    topics.HAND_POSE["left"]: POSE,
    topics.HAND_POSE["right"]: POSE,
    topics.GESTURE_COMMANDS: "morphoarms_msgs/msg/GestureCommand",
    topics.GAIT_STATUS: "morphoarms_msgs/msg/GaitStatus",
    topics.JOINT_COMMANDS: JOINT_STATE,
    topics.JOINT_STATES: JOINT_STATE,
    topics.BODY_POSE: POSE,
    topics.BRIDGE_STATUS: "morphoarms_msgs/msg/BridgeStatus",
    **ROBOT_TYPES,
}
assert set(SESSION_TYPES) == set(topics.SESSION_TOPICS)


def ros_message_class(msgtype: str) -> Any:
    """``geometry_msgs/msg/PoseStamped`` -> the rclpy message class (imports rclpy's)."""
    package, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)
