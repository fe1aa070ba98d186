"""Bags that show the robot: a ``replay --record`` (core and lockstep) holds /tf,
/tf_static, /robot_description, /joint_states and /scene_markers beside the pipeline's
topics, read back with readers nobody here wrote (``mcap`` + ``mcap-ros2-support``); the
report does not change when recording."""
from __future__ import annotations

import glob
import math
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from firmware_bridge.joints import LIMB_KINDS, LIMBS, joint_name
from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.description import model_from_config
from morphoarms_ros.description.joint_states import stall_torques
from morphoarms_ros.description.tf_tree import IDENTITY, Transform, compose
from morphoarms_ros.kinematics import forward_kinematics
from morphoarms_ros.session.core_replay import replay_core, settings_for_bag
from morphoarms_ros.session.report import SessionReport
from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS,
                                             write_scripted_session)

ROBOT_TOPICS = {"/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
                "/robot_description": "std_msgs/msg/String",
                "/joint_states": "sensor_msgs/msg/JointState",
                "/scene_markers": "visualization_msgs/msg/MarkerArray"}
GEOMETRY = model_from_config().geometry


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    return write_scripted_session(tmp_path_factory.mktemp("session") / "bag", SHORT_SESSION,
                                  rate=50, duration=21, noise=0.001, **SHORT_SESSION_PARAMS)


def read_mcap(folder: Path) -> tuple[dict[str, str], dict[str, list]]:
    """{topic: schema name} and {topic: [(log time, decoded message)]}, every message
    decoded through its channel's stored ros2msg schema."""
    [path] = glob.glob(str(folder / "*.mcap"))
    schemas: dict[str, str] = {}
    messages: dict[str, list] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert (channel.message_encoding, schema.encoding) == ("cdr", "ros2msg")
            schemas[channel.topic] = schema.name
        for _, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return schemas, messages


def check_robot_bag(folder: Path) -> None:
    schemas, messages = read_mcap(folder)
    for topic, msgtype in ROBOT_TOPICS.items():
        assert schemas.get(topic) == msgtype, (topic, schemas)
        assert messages.get(topic), f"no {topic} in {folder}"
    assert set(messages) == set(schemas)  # every channel's messages decoded
    assert messages["/robot_description"][0][1].data.startswith("<?xml")
    static = {t.child_frame_id: t for t in messages["/tf_static"][0][1].transforms}
    assert {"base_inertia", "front_tip", "odom"} <= set(static)
    assert {m.ns for m in messages["/scene_markers"][0][1].markers} == {"ball", "box"}
    # Each joint effort within its servo's stall torque (NaN: not reported).
    torques = stall_torques()
    known = 0
    for _, state in messages["/joint_states"]:
        assert len(state.effort) in (0, len(state.name))
        for name, effort in zip(state.name, state.effort):
            if not math.isnan(effort):
                assert abs(effort) <= torques[name], (name, effort)
                known += 1
    assert known > 0  # the morphogear profile reports the upper arms' loads
    # The last /joint_states and the /tf stamped with it put the tips where kinematics.py does.
    state = messages["/joint_states"][-1][1]
    stamp = (state.header.stamp.sec, state.header.stamp.nanosec)
    moving = {}
    for _, tf in messages["/tf"]:
        for t in tf.transforms:
            if (t.header.stamp.sec, t.header.stamp.nanosec) == stamp and t.header.frame_id != "odom":
                moving[t.child_frame_id] = t
    assert len(moving) == 20  # the 16 joints and the 4 fingers that mimic the grippers
    frames = {**static, **moving}
    pose = dict(zip(state.name, state.position))
    for limb in LIMBS:
        chain, frame = [], f"{limb}_tip"
        while frame != "base_link":
            t = frames[frame]
            tr, q = t.transform.translation, t.transform.rotation
            chain.append(Transform(t.header.frame_id, frame, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w)))
            frame = t.header.frame_id
        total = Transform("base_link", "base_link", (0.0, 0.0, 0.0), IDENTITY)
        for t in reversed(chain):
            total = compose(total, t)
        expected = forward_kinematics(limb, [pose[joint_name(limb, k)] for k in LIMB_KINDS], GEOMETRY)
        assert max(abs(a - b) for a, b in zip(total.translation, expected)) < 1e-6
    odom = [t for _, tf in messages["/tf"] for t in tf.transforms if t.header.frame_id == "odom"]
    assert odom and odom[-1].child_frame_id == "base_link"
    assert len(odom) == len(messages["/body_pose"])


def test_a_core_replay_record_shows_the_robot_and_keeps_the_report(bag, tmp_path, capsys):
    plain = replay_core(bag).report
    out = tmp_path / "recorded"
    assert morphoarms(["replay", str(bag), "--record", str(out), "--json", str(tmp_path / "r.json")]) == 0
    capsys.readouterr()
    check_robot_bag(out)
    written = SessionReport.read(tmp_path / "r.json")
    assert written.to_dict() | {"source": ""} == plain.to_dict() | {"source": ""}
    # The recording replays to the same report (its extra topics are not inputs).
    assert replay_core(out).report.to_dict() | {"source": ""} == plain.to_dict() | {"source": ""}


@pytest.mark.ros
def test_a_lockstep_replay_record_shows_the_robot_and_keeps_the_report(bag, tmp_path):
    from morphoarms_ros.session.lockstep import replay_lockstep

    settings = settings_for_bag(bag)
    core = replay_core(bag, settings).report
    out = tmp_path / "recorded"
    ros = replay_lockstep(bag, settings, record=out, trace=False).report
    assert ros.to_json().replace('"mode": "ros"', '"mode": "core"') == core.to_json()
    check_robot_bag(out)
    counts = Counter(topic for topic in read_mcap(out)[1])
    assert "/bridge_status" in counts


@pytest.mark.ros
def test_record_command_records_the_robot_topics_of_tf_publisher_node(tmp_path, ros_context):
    import signal

    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState

    from helpers import console_script, process, spinning, wait_for
    from morphoarms_ros.nodes.tf_publisher_node import TfPublisherNode

    out = tmp_path / "rec"
    publisher = TfPublisherNode(context=ros_context)
    states = publisher.create_publisher(JointState, "/joint_states", 10)
    latched = (publisher._description, publisher._static, publisher._markers)
    with spinning(ros_context, publisher), \
            process([console_script("morphoarms"), "record", str(out)]) as proc:
        everything = latched + (publisher._tf, states)
        assert wait_for(lambda: all(p.get_subscription_count() > 0 for p in everything), 30), \
            proc.stdout
        msg = JointState(name=["front_shoulder", "front_gripper"], position=[0.1, 0.5])
        msg.header.stamp.sec = 5
        states.publish(msg)
        assert wait_for(lambda: publisher.published >= 1, 10)
        for pub in everything:  # every sample acknowledged by the recorder before the stop
            assert pub.wait_for_all_acked(Duration(seconds=30))
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0 and "Traceback" not in output, output
    schemas, messages = read_mcap(out)
    for topic in ("/robot_description", "/tf_static", "/scene_markers", "/tf", "/joint_states"):
        assert schemas[topic] == ROBOT_TOPICS[topic] and messages[topic], (topic, output)
    assert {t.child_frame_id for t in messages["/tf"][0][1].transforms} == {
        "front_shoulder_link", "front_finger_a", "front_finger_b"}
    meta = (out / "metadata.yaml").read_text()
    assert "durability: transient_local" in meta  # the latched topics stay latched on replay


@pytest.mark.slow
def test_a_physics_replay_record_holds_the_twins_ground_truth(tmp_path):
    from morphoarms_ros.twin.replay import replay_physics

    short = write_scripted_session(tmp_path / "bag", SHORT_SESSION, rate=50, duration=4,
                                   noise=0.001, **SHORT_SESSION_PARAMS)
    out = tmp_path / "recorded"
    run = replay_physics(short, record=out)
    schemas, messages = read_mcap(out)
    twin = [t for _, tf in messages["/tf"] for t in tf.transforms if t.child_frame_id == "twin/base_link"]
    assert twin and twin[0].header.frame_id == "world"
    body = run.twin.body()
    last = twin[-1].transform.translation
    assert abs(last.x - body.x) < 0.05 and abs(last.y - body.y) < 0.05  # where it ended
    ball = messages["/scene_markers"][-1][1].markers[0]
    assert ball.ns == "ball" and abs(ball.pose.position.x - run.twin.ball()[0]) < 1e-2


@pytest.mark.ros
@pytest.mark.slow
def test_a_realtime_replay_record_shows_the_robot_too(bag, tmp_path):
    """--realtime runs the nodes as processes; with --record tf_publisher_node runs beside
    them, and the recorder takes what it publishes (what DDS delivered: counts vary)."""
    from morphoarms_ros.session.ros_replay import replay_ros

    out = tmp_path / "recorded"
    result = replay_ros(bag, settings_for_bag(bag), rate=4.0, record=out)
    logs = "\n".join(f"--- {k}\n{v}" for k, v in result.node_logs.items())
    assert "tf_publisher_node" in result.node_logs and "Traceback" not in logs, logs
    schemas, messages = read_mcap(out)
    for topic, msgtype in ROBOT_TOPICS.items():
        assert schemas.get(topic) == msgtype and messages.get(topic), (topic, logs)
    children = {t.child_frame_id for _, tf in messages["/tf"] for t in tf.transforms}
    assert {"base_link", "front_shoulder_link", "left_finger_b"} <= children
