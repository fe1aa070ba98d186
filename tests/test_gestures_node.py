"""gesture_node with real rclpy, in-process: poses and gait status in, commands and state out."""
from __future__ import annotations

import time

import pytest

import rclpy

from geometry_msgs.msg import Point, PoseStamped  # noqa: E402
from morphoarms_msgs.msg import GaitStatus, GestureCommand, HandState  # noqa: E402
from morphoarms_msgs.srv import CalibrateNeutral  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from rclpy.time import Time  # noqa: E402

from helpers import spinning, wait_for  # noqa: E402
from morphoarms_ros import topics  # noqa: E402
from morphoarms_ros.gestures import GESTURE_PARAMETERS  # noqa: E402
from morphoarms_ros.nodes.gesture_node import GestureNode  # noqa: E402

pytestmark = pytest.mark.ros


class Operator:
    """The test's side: hand poses and gait status out, commands and hand states in."""

    def __init__(self, context):
        self.node = rclpy.create_node("test_operator", context=context)
        self.poses = {hand: self.node.create_publisher(PoseStamped, topics.HAND_POSE[hand],
                                                       qos_profile_sensor_data)
                      for hand in ("left", "right")}
        self.gait = self.node.create_publisher(GaitStatus, topics.GAIT_STATUS, 10)
        self.commands: list[GestureCommand] = []
        self.states: dict[int, HandState] = {}
        self.node.create_subscription(GestureCommand, topics.GESTURE_COMMANDS,
                                      self.commands.append, 10)
        for hand in ("left", "right"):
            self.node.create_subscription(HandState, topics.HAND_STATE[hand],
                                          lambda m: self.states.__setitem__(m.hand, m), 10)
        self.calibrate = self.node.create_client(CalibrateNeutral, topics.CALIBRATE_NEUTRAL)
        self.t = self.node.get_clock().now().nanoseconds * 1e-9

    def send(self, hand, position, seconds, rate=100.0):
        for _ in range(int(seconds * rate)):
            self.t += 1.0 / rate
            msg = PoseStamped()
            msg.header.stamp = Time(nanoseconds=int(self.t * 1e9)).to_msg()
            msg.header.frame_id = "operator"
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = position
            msg.pose.orientation.w = 1.0
            self.poses[hand].publish(msg)
            time.sleep(0.002)

    def call(self, **fields):
        future = self.calibrate.call_async(CalibrateNeutral.Request(**fields))
        assert wait_for(future.done, timeout=5)
        return future.result()


def test_gesture_node_end_to_end(ros_context):
    gesture = GestureNode(context=ros_context, parameter_overrides=[
        Parameter("state_period", value=0.02)])
    operator = Operator(ros_context)
    with spinning(ros_context, gesture, operator.node):
        assert wait_for(lambda: all(p.get_subscription_count() for p in operator.poses.values())
                        and operator.gait.get_subscription_count()
                        and operator.calibrate.service_is_ready())
        # Every threshold is a declared parameter with a range.
        for info in GESTURE_PARAMETERS:
            assert gesture.has_parameter(info.name)
            if info.range:
                descriptor = gesture.describe_parameter(info.name)
                assert descriptor.floating_point_range[0].from_value == info.range[0]

        # No samples yet: calibrating from samples is refused, nothing changes.
        reply = operator.call(hand=CalibrateNeutral.Request.BOTH, use_given=False)
        assert not reply.success and "no recent valid sample" in reply.message
        assert wait_for(lambda: 0 in operator.states and operator.states[0].lost)

        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        operator.send("left", (0.3, 0.2, 1.0), 0.1)
        reply = operator.call(hand=CalibrateNeutral.Request.BOTH, use_given=False)
        assert reply.success, reply.message
        assert gesture.recognizer.hand_state("right", operator.t).neutral == pytest.approx((0.3, -0.2, 1.0))

        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        operator.send("right", (0.56, -0.2, 1.0), 0.4)  # +x: step_forward
        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        assert wait_for(lambda: len(operator.commands) == 1)
        command = operator.commands[0]
        assert (command.hand, command.command, command.mode) == (
            GestureCommand.RIGHT, "step_forward", GaitStatus.LOCOMOTION)
        assert command.displacement.x == pytest.approx(0.26)
        # It carries the stamp and frame of the pose that fired it.
        assert command.header.frame_id == "operator"
        assert 0 < Time.from_msg(command.header.stamp).nanoseconds * 1e-9 < operator.t

        # The hand state shows the excursion while the hand is held out.
        operator.send("right", (0.3, -0.46, 1.0), 0.3)  # -y mirrored to +y: step_left
        assert wait_for(lambda: operator.states.get(1) is not None
                        and operator.states[1].candidate == "step_left")
        state = operator.states[1]
        assert state.calibrated and state.firing and not state.lost
        assert state.displacement.y == pytest.approx(0.26)
        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        assert wait_for(lambda: len(operator.commands) == 2)
        assert operator.commands[1].command == "step_left"

        # The gait switches mode: manipulation bindings apply.
        operator.gait.publish(GaitStatus(mode=GaitStatus.MANIPULATION))
        assert wait_for(lambda: gesture.mode == GaitStatus.MANIPULATION)
        operator.send("right", (0.3, -0.2, 1.26), 0.3)  # +z: arm_up
        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        assert wait_for(lambda: len(operator.commands) == 3)
        assert (operator.commands[2].command, operator.commands[2].mode) == ("arm_up", GaitStatus.MANIPULATION)

        # Thresholds change at run time; out-of-range values are refused.
        result = gesture.set_parameters([Parameter("threshold", value=5.0)])[0]
        assert not result.successful
        result = gesture.set_parameters([Parameter("threshold", value=0.08)])[0]
        assert result.successful and gesture.recognizer.config.threshold == 0.08
        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        operator.send("right", (0.3, -0.2, 0.9), 0.3)  # -0.10 m z: below 0.15, above 0.08
        operator.send("right", (0.3, -0.2, 1.0), 0.1)
        assert wait_for(lambda: len(operator.commands) == 4)
        assert operator.commands[3].command == "arm_down"

        # Calibrating to a given neutral.
        reply = operator.call(hand=CalibrateNeutral.Request.LEFT, use_given=True,
                              neutral=Point(x=0.1, y=0.2, z=0.3))
        assert reply.success
        assert gesture.recognizer.hand_state("left", operator.t).neutral == (0.1, 0.2, 0.3)
        reply = operator.call(hand=7)
        assert not reply.success and "unknown hand" in reply.message

        # Non-finite poses are rejected and counted, and fire nothing.
        before = len(operator.commands)
        operator.send("right", (float("nan"), 0.0, 1.0), 0.1)
        assert wait_for(lambda: gesture.rejected_poses >= 5)
        assert len(operator.commands) == before


@pytest.mark.parametrize("frame_id", ["", "o", "operator", "left_glove_frame", "wörld"])
def test_the_node_reads_a_pose_from_its_bytes_as_rclpy_deserialises_it(frame_id):
    """gesture_node takes poses as CDR bytes (decode_pose_stamped); the fields must be
    rclpy's for every frame length (it moves the position's alignment)."""
    from rclpy.serialization import serialize_message

    from morphoarms_ros.mocap.pose_cdr import decode_pose_fast, decode_pose_stamped

    msg = PoseStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_765_000_123, 456_789_012
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = 0.1, -2.5e-3, 1.25
    msg.pose.orientation.w = 1.0
    raw = serialize_message(msg)
    assert decode_pose_stamped(raw) == (1_765_000_123, 456_789_012, frame_id, (0.1, -2.5e-3, 1.25))
    assert decode_pose_fast(raw) == (1_765_000_123_456_789_012, (0.1, -2.5e-3, 1.25))
    assert decode_pose_stamped(raw[:-1]) is None  # cut short: deserialised instead
    assert decode_pose_stamped(b"\x01" * 3) is None
