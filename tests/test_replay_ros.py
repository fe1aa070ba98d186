"""Through the real nodes. Lockstep ros mode (the node classes in one executor on stepped
sim time) gives core mode's report byte for byte, serial stream included; its recording
replays to the same report; realtime mode runs the nodes as processes; recording works
as a process and survives Ctrl-C."""
from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import rclpy

from morphoarms_ros.session.bags import SessionBag
from morphoarms_ros.session.core_replay import replay_core, settings_for_bag
from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS, SHORT_SESSION_S,
                                             task_round, task_session_gestures,
                                             write_scripted_session)
from tests.helpers import LONG_WORK_TIMEOUT, process, wait_for

pytestmark = [pytest.mark.ros]

DEMO_BAG = Path(__file__).resolve().parent.parent / "data" / "demo_session" / "bag"


def _same_but_mode(ros, core) -> None:
    """The whole report, as JSON, equals core mode's (only the mode field differs)."""
    assert (ros.mode, core.mode) == ("ros", "core")
    ros_json = ros.to_json().replace('"mode": "ros"', '"mode": "core"')
    assert ros_json == core.to_json()


def test_lockstep_report_equals_core_mode_on_the_demo_session():
    from morphoarms_ros.session.lockstep import replay_lockstep

    settings = settings_for_bag(DEMO_BAG)
    core = replay_core(DEMO_BAG, settings)
    seen = []
    ros = replay_lockstep(DEMO_BAG, settings, on_command=seen.append)
    _same_but_mode(ros.report, core.report)
    assert len(ros.report.serial_sha256) == 64 and ros.report.frames_sent > 1000
    assert seen == core.report.commands  # printed live, with their verdicts
    # The picture's data too: path, joints, grasps and drops.
    assert ros.trace.body == core.trace.body and len(core.trace.body) > 1000
    assert ros.trace.joint_times == core.trace.joint_times
    assert ros.trace.joints == core.trace.joints
    assert ros.trace.gripper_points == core.trace.gripper_points
    assert len(core.trace.gripper_points) == 5


@pytest.mark.slow
@pytest.mark.timeout(LONG_WORK_TIMEOUT)
def test_lockstep_report_equals_core_mode_on_a_long_session_ticks_profile(tmp_path):
    from morphoarms_ros.session.lockstep import replay_lockstep

    length = 2 * task_round()[1] + 4.0  # two rounds of the task
    bag = write_scripted_session(tmp_path / "long", task_session_gestures(length), rate=100,
                                 duration=length, noise=0.001)
    settings = settings_for_bag(bag, profile="ticks")
    core = replay_core(bag, settings, trace=False).report
    ros = replay_lockstep(bag, settings, trace=False).report
    assert len(core.commands) == 2 * 17 and core.frames_sent > 5000
    _same_but_mode(ros, core)


def test_a_recorded_lockstep_replay_replays_to_the_same_report(tmp_path):
    from morphoarms_ros.session.lockstep import replay_lockstep

    bag = write_scripted_session(tmp_path / "bag", SHORT_SESSION, rate=50, duration=SHORT_SESSION_S,
                                 noise=0.001, **SHORT_SESSION_PARAMS)
    recorded = tmp_path / "recorded"
    first = replay_lockstep(bag, settings_for_bag(bag), record=recorded, trace=False).report
    with SessionBag(bag) as original, SessionBag(recorded) as rec:
        topics = rec.info.topics
        for name in ("/hand/left/pose", "/hand/right/pose"):  # every input, same time base
            assert topics[name].count == original.info.topics[name].count
        assert rec.info.start_ns == original.info.start_ns
        for name in ("/gesture_commands", "/gait_status", "/joint_commands", "/body_pose",
                     "/joint_states", "/bridge_status"):
            assert topics[name].count > 0, rec.info.describe()
    again = replay_core(recorded).report
    assert again.to_dict() | {"source": ""} == first.to_dict() | {"source": "", "mode": "core"}
    # Its outputs carry the original time base: the report read off the recording agrees.
    from morphoarms_ros.session.from_topics import report_from_recording

    read = report_from_recording(recorded)
    assert [(c.t, c.command, c.accepted) for c in read.commands] == \
        [(c.t, c.command, c.accepted) for c in first.commands]


def test_lockstep_replays_occluded_and_undecodable_poses_as_core_mode_does(tmp_path):
    from morphoarms_ros.session.lockstep import replay_lockstep
    from tests.helpers import write_garbled_session

    garbled = write_garbled_session(tmp_path)
    settings = settings_for_bag(garbled)
    core = replay_core(garbled, settings)
    assert core.bad_messages and core.hand_counters["left"]["invalid_samples"] >= 10
    _same_but_mode(replay_lockstep(garbled, settings, trace=False).report, core.report)


@pytest.mark.slow
def test_realtime_mode_runs_the_node_processes_against_a_pty(tmp_path):
    from morphoarms_ros.session.ros_replay import replay_ros

    bag = write_scripted_session(tmp_path / "bag", SHORT_SESSION, rate=50, duration=SHORT_SESSION_S,
                                 noise=0.001, **SHORT_SESSION_PARAMS)
    ros = replay_ros(bag, settings_for_bag(bag), rate=4.0)
    logs = "\n".join(f"--- {k}\n{v}" for k, v in ros.node_logs.items())
    # Real timing is not reproducible: what is checked is that every stage took part.
    assert ros.report.mode == "realtime" and ros.report.commands, logs
    assert ros.report.frames_sent > 0 and len(ros.report.serial_sha256) == 64, logs
    assert "Traceback" not in logs


def test_record_command_writes_a_bag_and_closes_it_on_ctrl_c(tmp_path, ros_context):
    from geometry_msgs.msg import PoseStamped
    from morphoarms_msgs.msg import GestureCommand
    from rclpy.node import Node

    from tests.helpers import console_script

    out = tmp_path / "rec"
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    node = Node("fake_pipeline", context=ros_context)
    # The publisher may see the recorder's reader before that reader has matched the
    # writer; a volatile sample sent in between is lost by DDS, not by the recorder.
    # Transient local (which the recorder mirrors) delivers every sample whenever the
    # match completes, so the count below does not depend on discovery timing.
    latched = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pose_pub = node.create_publisher(PoseStamped, "/hand/right/pose", latched)
    cmd_pub = node.create_publisher(GestureCommand, "/gesture_commands", latched)
    with process([console_script("morphoarms"), "record", str(out), "--storage", "sqlite3"]) as proc:
        assert wait_for(lambda: pose_pub.get_subscription_count() > 0
                        and cmd_pub.get_subscription_count() > 0, timeout=20), proc.stdout
        for i in range(50):
            msg = PoseStamped()
            msg.pose.position.x = float(i)
            pose_pub.publish(msg)
            time.sleep(0.005)
        cmd_pub.publish(GestureCommand(hand=1, command="step_forward"))
        from rclpy.duration import Duration
        # Every sample acknowledged by the recorder's reader before it is asked to stop.
        assert pose_pub.wait_for_all_acked(Duration(seconds=30))
        assert cmd_pub.wait_for_all_acked(Duration(seconds=30))
        # no sleep: the recorder takes every delivered sample before it closes the bag
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=15)
    node.destroy_node()
    assert proc.returncode == 0, output
    assert "Traceback" not in output
    with SessionBag(out) as bag:
        assert bag.info.storage == "sqlite3"
        xs = [bag.decode(m).pose.position.x for m in bag.messages(["/hand/right/pose"])]
        commands = [bag.decode(m).command for m in bag.messages(["/gesture_commands"])]
    assert xs == [float(i) for i in range(50)]
    assert commands == ["step_forward"]
    meta = (out / "metadata.yaml").read_text()
    assert "offered_qos_profiles" in meta and "reliability: reliable" in meta


def test_ros2_bag_record_line_names_every_session_topic():
    from morphoarms_ros import topics
    from morphoarms_ros.cli import main

    from morphoarms_ros.session.recorder import ros2_bag_record_line

    line = ros2_bag_record_line("session_1")
    assert line.startswith("ros2 bag record -s mcap -o session_1 ")
    assert all(t in line.split() for t in topics.SESSION_TOPICS)
    assert main(["record", "x", "--print-ros2-line"]) == 0


def test_record_stores_the_gait_it_ran_with(ros_context, tmp_path):
    """A live recording keeps gait_node's gait type and parameters in session_params.yaml,
    so that the bag replays under that gait."""
    from rclpy.parameter import Parameter

    from morphoarms_ros.config import load_node_params
    from morphoarms_ros.nodes.gait_node import GaitNode
    from tests.helpers import console_script, spinning

    gait = GaitNode(context=ros_context, parameter_overrides=[
        Parameter("gait.type", value="balanced"), Parameter("time_scale", value=0.5)])
    out = tmp_path / "rec"
    with spinning(ros_context, gait):
        with process([console_script("morphoarms"), "record", str(out), "--duration", "1"]) as proc:
            output, _ = proc.communicate(timeout=60)
    gait.destroy_node()
    assert proc.returncode == 0, output
    assert "gait: balanced" in output
    params = load_node_params(out / "session_params.yaml", "gait_node")
    assert params["gait.type"] == "balanced" and params["time_scale"] == 0.5
    assert settings_for_bag(out).params("gait_node")["gait.type"] == "balanced"


def test_the_lockstep_executor_refuses_a_publisher_made_after_its_node_was_added(ros_context):
    """The executor takes only what it counted its nodes publish: a publisher made later
    would go unseen, so the replay says so instead of reporting without it."""
    from std_msgs.msg import String

    from morphoarms_ros.session.lockstep import LockstepError, lockstep_executor

    node = rclpy.create_node("lockstep_late_publisher", context=ros_context)
    executor = lockstep_executor(ros_context)
    try:
        node.create_publisher(String, "/before", 10)
        executor.add_node(node)
        executor.check_counted()
        node.create_publisher(String, "/after", 10)
        with pytest.raises(LockstepError, match="/after"):
            executor.check_counted()
    finally:
        executor.shutdown()
        node.destroy_node()


def test_the_lockstep_executor_polls_the_timers_its_nodes_had_and_refuses_a_later_one(
        ros_context):
    """The executor keeps its nodes' timers as they were added: it fires those, and a
    timer made later, which it would never fire, is refused like a late publisher."""
    from morphoarms_ros.session.lockstep import LockstepError, lockstep_executor

    node = rclpy.create_node("lockstep_late_timer", context=ros_context)
    executor = lockstep_executor(ros_context)
    fired = []
    try:
        node.create_timer(0.001, lambda: fired.append("early"))
        executor.add_node(node)
        executor.check_counted()
        deadline = time.monotonic() + 5.0
        while not fired and time.monotonic() < deadline:  # a wall-clock timer of 1 ms
            executor.drain()
        assert fired and set(fired) == {"early"}
        node.create_timer(0.25, lambda: fired.append("late"))
        with pytest.raises(LockstepError, match="a timer of 0.25 s"):
            executor.check_counted()
    finally:
        executor.shutdown()
        node.destroy_node()


def test_a_realtime_replays_node_output_is_drained_as_it_comes():
    """A node's log to a pipe nobody read blocked it after 64 KB (a long session of
    rejected poses at --log-level warn writes that much): its output is read as it comes,
    the last lines kept."""
    import subprocess
    import sys

    from morphoarms_ros.session.ros_replay import OUTPUT_LINES_KEPT, _drained, _output

    proc = _drained(subprocess.Popen(
        [sys.executable, "-c", "import sys\nfor i in range(5000): print('warn: pose rejected', i, 'x' * 60)\n"
                               "print('still running', flush=True)"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace"))
    assert proc.wait(timeout=60) == 0  # 350 KB: it would block at 64 KB undrained
    lines = _output(proc).splitlines()
    assert len(lines) == OUTPUT_LINES_KEPT and lines[-1] == "still running"
