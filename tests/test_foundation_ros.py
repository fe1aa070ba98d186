"""The stack is real: rclpy over Fast DDS between processes, our rosidl interfaces, and a
rosbag2 bag written with rosbags that rclpy deserializes."""
from __future__ import annotations

import math
import sys
import threading
from pathlib import Path

import pytest

from helpers import REPO, on_spin_thread, process, spinning, wait_for

pytestmark = pytest.mark.ros

PEER = Path(__file__).parent / "peers" / "minimal_server.py"


@pytest.fixture(scope="module")
def peer():
    with process([sys.executable, str(PEER)]) as proc:
        assert proc.stdout.readline().strip() == "ready"
        yield proc
        assert proc.poll() is None, "the peer process died during the tests"


def _command(word="step_forward"):
    from morphoarms_msgs.msg import GaitStatus, GestureCommand

    msg = GestureCommand()
    msg.header.frame_id = "operator"
    msg.header.stamp.sec = 42
    msg.hand = GestureCommand.RIGHT
    msg.command = word
    msg.mode = GaitStatus.LOCOMOTION
    msg.displacement.x, msg.displacement.y, msg.displacement.z = 0.21, -0.01, 0.02
    return msg


def test_gesture_command_round_trip_between_processes(peer, ros_context):
    import rclpy
    from morphoarms_msgs.msg import GestureCommand

    node = rclpy.create_node("foundation_client", context=ros_context)
    received = []
    node.create_subscription(GestureCommand, "/pong", received.append, 10)
    pub = node.create_publisher(GestureCommand, "/ping", 10)
    with spinning(ros_context, node):
        assert wait_for(lambda: pub.get_subscription_count() > 0, 15), "peer never subscribed"
        # Publish until the echo arrives: discovery of the return path may lag.
        assert wait_for(lambda: pub.publish(_command()) or bool(received), 15, interval=0.1)
    echoed = received[0]
    assert echoed.hand == GestureCommand.LEFT
    assert echoed.command == "step_forward"
    assert echoed.header.frame_id == "operator/echoed"
    assert echoed.header.stamp.sec == 42
    assert math.isclose(echoed.displacement.x, 0.21)


def test_set_mode_service_across_processes(peer, ros_context):
    import rclpy
    from morphoarms_msgs.srv import SetMode

    node = rclpy.create_node("foundation_service_client", context=ros_context)
    client = node.create_client(SetMode, "/gait/set_mode")
    with spinning(ros_context, node):
        assert client.wait_for_service(timeout_sec=15)
        ok = client.call(SetMode.Request(mode=SetMode.Request.MANIPULATION), timeout_sec=10)
        bad = client.call(SetMode.Request(mode=7), timeout_sec=10)
    assert ok.success and ok.mode == SetMode.Request.MANIPULATION
    assert not bad.success and "unknown mode 7" in bad.message
    assert bad.mode == SetMode.Request.MANIPULATION


def test_execute_action_across_processes(peer, ros_context):
    import rclpy
    from rclpy.action import ActionClient
    from morphoarms_msgs.action import Execute

    node = rclpy.create_node("foundation_action_client", context=ros_context)
    client = ActionClient(node, Execute, "/gait/execute")
    feedback = []
    with spinning(ros_context, node) as spinner:
        assert client.wait_for_server(timeout_sec=15)

        def run(command):
            done = threading.Event()
            outcome = {}

            def on_goal(future):
                handle = future.result()
                handle.get_result_async().add_done_callback(
                    lambda f: (outcome.update(result=f.result().result), done.set()))

            on_spin_thread(spinner, client.send_goal_async, Execute.Goal(command=command),
                           feedback_callback=lambda fb: feedback.append(fb.feedback)
                           ).add_done_callback(on_goal)
            assert done.wait(15), f"no result for {command}"
            return outcome["result"]

        good = run("rotate_left")
        bad = run("fly_away")
    assert good.accepted and good.finished
    assert [round(f.progress, 2) for f in feedback] == [0.25, 0.5, 0.75, 1.0]
    assert all(f.primitive == "rotate_left" for f in feedback)
    assert not bad.accepted and "fly_away" in bad.reason


def test_gesture_command_in_a_rosbags_bag_reads_back_in_rclpy(tmp_path):
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from morphoarms_msgs.msg import GestureCommand

    typestore = get_typestore(Stores.ROS2_JAZZY)
    msg_type = "morphoarms_msgs/msg/GestureCommand"
    typestore.register(get_types_from_msg(
        (REPO / "morphoarms_msgs/msg/GestureCommand.msg").read_text(), msg_type))
    RosbagsGesture = typestore.types[msg_type]
    Header = typestore.types["std_msgs/msg/Header"]
    Time = typestore.types["builtin_interfaces/msg/Time"]
    Vector3 = typestore.types["geometry_msgs/msg/Vector3"]
    written = RosbagsGesture(
        header=Header(stamp=Time(sec=7, nanosec=500), frame_id="operator"),
        hand=RosbagsGesture.RIGHT, command="arm_up", mode=1,
        displacement=Vector3(x=0.01, y=-0.02, z=0.3))

    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/gesture_commands", msg_type, typestore=typestore)
        writer.write(conn, 1_000, typestore.serialize_cdr(written, msg_type))

    with AnyReader([bag], default_typestore=typestore) as reader:
        raws = [raw for _, _, raw in reader.messages()]
    assert len(raws) == 1
    read = deserialize_message(bytes(raws[0]), GestureCommand)
    assert read.command == "arm_up" and read.hand == GestureCommand.RIGHT and read.mode == 1
    assert (read.header.stamp.sec, read.header.stamp.nanosec, read.header.frame_id) == (7, 500, "operator")
    assert (read.displacement.x, read.displacement.y, read.displacement.z) == (0.01, -0.02, 0.3)
