"""``morphoarms foxglove``: the graph to Foxglove's WebSocket protocol, read here by a
plain WebSocket client (``websockets``) speaking that protocol: every topic advertised with
its ros2msg schema, the latched robot topics reach a viewer that connects late, live /tf
follows /joint_states, the bytes are the graph's CDR."""
from __future__ import annotations

import json
import struct
import subprocess
import time

import pytest
import rclpy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage
from websockets.sync.client import connect

from helpers import VENV_BIN, spinning, wait_for
from morphoarms_ros.commands.foxglove import check_interface
from morphoarms_ros.description.tf_tree import default_urdf
from morphoarms_ros.nodes.foxglove_relay import FOXGLOVE_TYPES, FoxgloveRelay, ros2msg_schema
from morphoarms_ros.nodes.tf_publisher_node import TfPublisherNode

pytestmark = pytest.mark.ros


class Viewer:
    """A Foxglove client: the advertised channels, subscriptions, the binary message data."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}
        self.next_id = 1

    def advertised(self, wanted: set[str]) -> dict[str, dict]:
        while not wanted <= set(self.channels):
            message = self.ws.recv(timeout=30)
            if isinstance(message, str):
                data = json.loads(message)
                if data["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in data["channels"]})
        return self.channels

    def subscribe(self, topic: str) -> int:
        sub_id, self.next_id = self.next_id, self.next_id + 1
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sub_id, "channelId": self.channels[topic]["id"]}]}))
        return sub_id

    def message(self, sub_id: int, kind, accept=lambda m: True, timeout: float = 30.0):
        """The next message of a subscription that ``accept`` takes, deserialized
        (TimeoutError when none comes within ``timeout``, whatever else comes)."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"no accepted message on subscription {sub_id} in {timeout} s")
            frame = self.ws.recv(timeout=remaining)
            if isinstance(frame, bytes) and frame[0] == 0x01:
                got, _ = struct.unpack_from("<IQ", frame, 1)
                if got == sub_id:
                    decoded = deserialize_message(bytes(frame[13:]), kind)
                    if accept(decoded):
                        return decoded


def test_a_late_viewer_gets_the_robot_and_live_tf(ros_context):
    publisher = TfPublisherNode(context=ros_context)
    states = publisher.create_publisher(JointState, "/joint_states", 10)
    relay = FoxgloveRelay(port=0, relatch_period=0.2, context=ros_context)
    try:
        with spinning(ros_context, publisher, relay):
            # The relay has taken the latched topics before any viewer is there.
            assert wait_for(lambda: relay.counts["/robot_description"] and relay.counts["/tf_static"], 30)
            with connect(f"ws://127.0.0.1:{relay.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                viewer = Viewer(ws)
                channels = viewer.advertised(set(FOXGLOVE_TYPES))
                for topic, msgtype in FOXGLOVE_TYPES.items():
                    channel = channels[topic]
                    assert (channel["encoding"], channel["schemaEncoding"], channel["schemaName"]) == \
                        ("cdr", "ros2msg", msgtype)
                    assert channel["schema"] == ros2msg_schema(msgtype)
                description = viewer.message(viewer.subscribe("/robot_description"), String)
                assert description.data == default_urdf()
                static = viewer.message(viewer.subscribe("/tf_static"), TFMessage)
                assert "front_tip" in {t.child_frame_id for t in static.transforms}
                tf = viewer.subscribe("/tf")
                assert wait_for(lambda: publisher._tf.get_subscription_count() > 0
                                and states.get_subscription_count() > 0, 30)
                msg = JointState(name=["left_forearm"], position=[0.3])
                msg.header.stamp.sec = 9
                # The server takes the subscription in its own time: until it has, a
                # message is not sent to this viewer, so the joint state goes out again.
                for _ in range(60):
                    states.publish(msg)
                    try:
                        moved = viewer.message(tf, TFMessage, timeout=0.5,
                                               accept=lambda m: m.transforms[0].header.stamp.sec == 9)
                        break
                    except TimeoutError:
                        continue
                else:
                    pytest.fail("no /tf reached the viewer")
                assert [t.child_frame_id for t in moved.transforms] == ["left_forearm_link"]
    finally:
        relay.close()


def test_the_command_refuses_what_it_cannot_serve():
    check_interface("127.0.0.1", False)
    check_interface("0.0.0.0", True)
    with pytest.raises(ValueError, match="not loopback: add --allow-remote"):
        check_interface("0.0.0.0", False)
    with pytest.raises(ValueError, match="not an IP address"):
        check_interface("robot.local", False)
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "foxglove", "--interface", "0.0.0.0"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "add --allow-remote" in result.stderr
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "foxglove", "--port", "70000"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "70000" in result.stderr and "Traceback" not in result.stderr


def test_a_port_in_use_is_one_sentence(ros_context):
    first = FoxgloveRelay(port=0, types={}, context=ros_context)
    try:
        with pytest.raises(OSError, match=f"cannot serve Foxglove on 127.0.0.1:{first.port}"):
            FoxgloveRelay(port=first.port, types={}, context=ros_context)
    finally:
        first.close()
        first.destroy_node()
