"""gait_node with real rclpy on sim time: commands in, a full trajectory out, status,
rejection reasons, the Execute action and SetMode."""
from __future__ import annotations

import threading
import time

import pytest

import rclpy

from builtin_interfaces.msg import Time as TimeMsg  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from morphoarms_msgs.action import Execute  # noqa: E402
from morphoarms_msgs.msg import GaitStatus, GestureCommand  # noqa: E402
from morphoarms_msgs.srv import SetMode  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from firmware_bridge.joints import JOINT_NAMES, stance_pose  # noqa: E402
from morphoarms_ros import topics  # noqa: E402
from morphoarms_ros.gait import GaitConfig, GaitEngine  # noqa: E402
from morphoarms_ros.vocabulary import Mode  # noqa: E402
from morphoarms_ros.config import load_node_params  # noqa: E402
from morphoarms_ros.nodes.gait_node import PARAMETERS, GaitNode  # noqa: E402

from helpers import spinning, wait_for  # noqa: E402

pytestmark = pytest.mark.ros
TIME_SCALE = 0.2
#: Moving Speed 0: every servo at its maximum, as near the scaled durations as they can go.
SERVO_SPEEDS = {"mx_speed": 0, "ax_speed": 0}
REFERENCE = GaitConfig.from_params({**load_node_params("robot.yaml", "gait_node"),
                                    **load_node_params("gait.yaml", "gait_node"),
                                    "time_scale": TIME_SCALE, **SERVO_SPEEDS})


def planned(word: str, mode=Mode.LOCOMOTION) -> float:
    """How long ``word`` takes from the resting pose of ``mode`` on the node's settings."""
    engine = GaitEngine(REFERENCE, mode)
    return engine.plan(word, mode, engine.sample(0.0))[0].duration


class Probe:
    """The test's side: publishes /clock and commands, records what gait_node says."""

    def __init__(self, context):
        self.node = rclpy.create_node("gait_probe", context=context)
        self.clock = self.node.create_publisher(Clock, topics.CLOCK, 10)
        self.gestures = self.node.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
        self.joints: list[tuple[float, dict]] = []
        self.statuses: list[GaitStatus] = []
        self.poses: list[PoseStamped] = []
        self.lock = threading.Lock()
        self.node.create_subscription(JointState, topics.JOINT_COMMANDS, self._on_joints, 100)
        self.node.create_subscription(GaitStatus, topics.GAIT_STATUS, self._on_status, 100)
        self.node.create_subscription(PoseStamped, topics.BODY_POSE, self.poses.append, 100)
        self.set_mode = self.node.create_client(SetMode, topics.SET_MODE)
        self.execute = ActionClient(self.node, Execute, topics.EXECUTE)
        self.now = 0.0

    def _on_joints(self, msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with self.lock:
            self.joints.append((t, dict(zip(msg.name, msg.position))))

    def _on_status(self, msg):
        with self.lock:
            self.statuses.append(msg)

    def tick(self, seconds: float, step: float = 0.01) -> None:
        """Advance sim time by ``seconds`` in ``step``s, a little wall time each."""
        end = self.now + seconds
        while self.now < end - 1e-9:
            self.now = round(self.now + step, 6)
            sec = int(self.now)
            self.clock.publish(Clock(clock=TimeMsg(sec=sec, nanosec=int(round((self.now - sec) * 1e9)))))
            time.sleep(0.002)

    def tick_until(self, predicate, sim_seconds: float, step: float = 0.02,
                   lockstep: bool = False) -> bool:
        """Advance sim time until ``predicate()`` holds (at most ``sim_seconds``). With
        ``lockstep``, each step waits while the gait is busy until its /joint_commands
        of that instant has arrived, so a loaded machine cannot make the node skip ticks."""
        end = self.now + sim_seconds
        while self.now < end:
            if predicate():
                return True
            self.tick(step, step)
            if lockstep:
                wait_for(lambda: self._joints_at(self.now) or not self.last_status().busy,
                         timeout=2.0)
        return wait_for(predicate, timeout=2.0)

    def _joints_at(self, t: float) -> bool:
        with self.lock:
            return bool(self.joints) and self.joints[-1][0] >= t - 1e-6

    def command(self, word: str) -> None:
        self.gestures.publish(GestureCommand(hand=GestureCommand.RIGHT, command=word))

    def last_status(self) -> GaitStatus | None:
        with self.lock:
            return self.statuses[-1] if self.statuses else None


@pytest.fixture
def running(ros_context):
    overrides = [Parameter("use_sim_time", value=True), Parameter("time_scale", value=TIME_SCALE),
                 *(Parameter(name, value=value) for name, value in SERVO_SPEEDS.items())]
    gait = GaitNode(context=ros_context, parameter_overrides=overrides)
    probe = Probe(ros_context)
    with spinning(ros_context, gait, probe.node):
        assert wait_for(lambda: probe.gestures.get_subscription_count() >= 1
                        and probe.clock.get_subscription_count() >= 1)
        probe.tick(1.0)
        assert wait_for(lambda: probe.last_status() is not None and probe.joints)
        yield gait, probe


def test_a_step_command_gives_the_full_trajectory_on_sim_time(running):
    gait, probe = running
    assert probe.joints[-1][1] == pytest.approx(stance_pose())
    assert probe.last_status().mode == GaitStatus.LOCOMOTION and not probe.last_status().busy
    with probe.lock:
        probe.joints.clear()
    probe.command("step_forward")
    assert wait_for(lambda: (s := probe.last_status()) is not None and s.busy)
    status = probe.last_status()
    assert status.active_primitive == "step_forward" and status.last_accepted
    t_start = gait.engine.active_trajectory()[1]
    probe.command("rotate_left")  # busy: rejected, not queued
    assert wait_for(lambda: probe.last_status().last_command == "rotate_left")
    assert probe.last_status().last_reason == "busy" and not probe.last_status().last_accepted
    step_s = planned("step_forward")
    assert probe.tick_until(lambda: not probe.last_status().busy, step_s + 1.0, lockstep=True)
    final = probe.last_status()
    assert final.commands_accepted == 1 and final.commands_rejected == 1
    assert final.active_primitive == ""
    with probe.lock:
        joints = list(probe.joints)
    # Every message names all 16 joints and equals what the pure core gives at its stamp.
    reference = GaitEngine(REFERENCE)
    reference.command("step_forward", t_start)
    duration = reference.active_trajectory()[0].duration
    moving = [t for t, _ in joints if t_start <= t <= t_start + duration]
    assert len(moving) >= duration * 50 * 0.8  # control_rate 50 Hz of sim time
    for t, pose in joints:
        assert list(pose) == list(JOINT_NAMES)
        assert pose == pytest.approx(reference.sample(t), abs=1e-7)
    assert max(abs(p["left_shoulder"]) for _, p in joints) == pytest.approx(0.5236, abs=0.01)
    assert joints[-1][1] == pytest.approx(reference.sample(t_start + duration))  # swept back
    assert probe.poses and probe.poses[-1].pose.position.x == pytest.approx(0.23, abs=0.01)
    assert probe.poses[-1].header.frame_id == "odom"
    # Idle: no longer at the control rate (1 Hz).
    with probe.lock:
        probe.joints.clear()
    probe.tick(2.0)
    time.sleep(0.1)
    assert 1 <= len(probe.joints) <= 3


def test_invalid_commands_are_rejected_with_their_reason(running):
    gait, probe = running
    probe.command("gripper_open")
    assert wait_for(lambda: probe.last_status().last_command == "gripper_open")
    assert probe.last_status().last_reason == "gripper_open is not valid in locomotion mode"
    probe.command("cancel_rotation")
    assert wait_for(lambda: probe.last_status().last_command == "cancel_rotation")
    assert probe.last_status().last_reason == "no rotation in progress"
    probe.command("fly")
    assert wait_for(lambda: probe.last_status().last_command == "fly")
    assert probe.last_status().commands_rejected == 3


def _wait_future(probe, future, seconds=10.0, sim_step=0.05):
    deadline = time.monotonic() + seconds
    while not future.done() and time.monotonic() < deadline:
        probe.tick(sim_step)
    assert future.done()
    return future.result()


def test_set_mode_and_execute_action(running):
    gait, probe = running
    assert probe.set_mode.wait_for_service(timeout_sec=5)
    response = _wait_future(probe, probe.set_mode.call_async(SetMode.Request(mode=SetMode.Request.MANIPULATION)))
    assert response.success and response.mode == GaitStatus.TRANSITION
    assert wait_for(lambda: probe.last_status().mode == GaitStatus.TRANSITION)
    assert probe.tick_until(lambda: probe.last_status().mode == GaitStatus.MANIPULATION,
                            planned("switch_mode") + 1.0)

    assert probe.execute.wait_for_server(timeout_sec=5)
    feedback = []
    goal = _wait_future(probe, probe.execute.send_goal_async(
        Execute.Goal(command="gripper_open"), feedback_callback=lambda f: feedback.append(f.feedback)))
    assert goal.accepted
    result = _wait_future(probe, goal.get_result_async()).result
    assert result.accepted and result.finished, result.reason
    assert feedback and feedback[-1].primitive == "gripper_open"
    assert gait.engine.sample(probe.now)["front_gripper"] == pytest.approx(1.2)

    # Already open: nothing to do, the goal finishes at once instead of hanging.
    goal = _wait_future(probe, probe.execute.send_goal_async(Execute.Goal(command="gripper_open")))
    result = _wait_future(probe, goal.get_result_async(), seconds=3).result
    assert result.accepted and result.finished

    goal = _wait_future(probe, probe.execute.send_goal_async(Execute.Goal(command="step_forward")))
    result = _wait_future(probe, goal.get_result_async()).result
    assert not result.accepted and not result.finished
    assert result.reason == "step_forward is not valid in manipulation mode"

    bad = _wait_future(probe, probe.set_mode.call_async(SetMode.Request(mode=7)))
    assert not bad.success and "unknown mode" in bad.message


def test_cancelling_a_rotation_goal_runs_cancel_rotation(running):
    gait, probe = running
    assert probe.execute.wait_for_server(timeout_sec=5)
    goal = _wait_future(probe, probe.execute.send_goal_async(Execute.Goal(command="rotate_right")))
    probe.tick(0.3)
    cancel = _wait_future(probe, goal.cancel_goal_async())
    assert len(cancel.goals_canceling) == 1
    result = _wait_future(probe, goal.get_result_async(), seconds=15).result
    assert result.accepted and not result.finished and "cancel" in result.reason
    assert wait_for(lambda: probe.last_status().active_primitive == "cancel_rotation")
    assert probe.tick_until(lambda: not probe.last_status().busy, planned("rotate_right") + 1.0)
    assert gait.engine.sample(probe.now) == pytest.approx(stance_pose())


def test_node_parameters_are_declared_with_ranges_and_refused_while_busy(running):
    gait, probe = running
    numeric = [p for p in PARAMETERS if isinstance(p.default, float)]
    assert numeric and all(p.range is not None for p in numeric)
    assert "straight" in gait.describe_parameter("step.xi_formula").additional_constraints
    assert gait.get_parameter("control_rate").value == 50.0
    result = gait.set_parameters([Parameter("time_scale", value=50.0)])[0]
    assert not result.successful  # outside its range
    assert gait.set_parameters([Parameter("time_scale", value=0.2)])[0].successful
    probe.command("step_left")
    assert wait_for(lambda: probe.last_status().busy)
    refused = gait.set_parameters([Parameter("time_scale", value=0.3)])[0]
    assert not refused.successful and "while a primitive runs" in refused.reason
    assert not gait.set_parameters([Parameter("control_rate", value=20.0)])[0].successful


def test_the_gait_type_switches_at_run_time_after_a_return_to_stance(running):
    gait, probe = running
    assert probe.last_status().gait_type == "paper"
    probe.command("step_forward")
    assert wait_for(lambda: probe.last_status().busy)
    refused = gait.set_parameters([Parameter("gait.type", value="balanced")])[0]
    assert not refused.successful and "while a primitive runs" in refused.reason
    assert probe.tick_until(lambda: not probe.last_status().busy, planned("step_forward") + 1.0,
                            lockstep=True)
    swept = gait.engine.sample(probe.now)
    assert swept != pytest.approx(stance_pose())  # the paper's step ends swept back
    assert gait.set_parameters([Parameter("gait.type", value="balanced")])[0].successful
    assert probe.tick_until(lambda: probe.last_status().gait_type == "balanced"
                            and probe.last_status().active_primitive == "to_stance", 0.5)
    assert probe.tick_until(lambda: not probe.last_status().busy, 10.0, lockstep=True)
    assert gait.engine.sample(probe.now) == pytest.approx(stance_pose())
    assert not gait.set_parameters([Parameter("gait.type", value="crawl")])[0].successful
    probe.command("step_left")
    assert probe.tick_until(lambda: probe.last_status().active_primitive == "step_left", 0.5)
    assert probe.last_status().duration > planned("step_left")  # the balanced step is slower
