"""MorphoArms ROS 2 suite: mocap -> gestures -> gait -> serial bridge.

The core modules (kinematics, gait, gestures, sessions) are pure Python and do not
import rclpy; only ``morphoarms_ros.nodes`` does.
"""
__version__ = "0.1.0"
