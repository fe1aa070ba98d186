"""End to end with real rclpy: serial_bridge_node <-> a pty <-> the STM32 simulator."""
from __future__ import annotations

import math
import threading
from contextlib import contextmanager

import pytest

import rclpy
from rclpy.parameter import Parameter  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import SetBool, Trigger  # noqa: E402

from firmware_bridge import morphogear, ticks  # noqa: E402
from firmware_bridge.joints import stance_pose  # noqa: E402
from firmware_bridge.link import BridgeConfig  # noqa: E402
from firmware_bridge.stm32_sim import PtySimulator, SimConfig, SimFaults, Stm32Sim  # noqa: E402
from helpers import spinning, wait_for  # noqa: E402
from morphoarms_msgs.msg import BridgeStatus  # noqa: E402
from morphoarms_ros import topics  # noqa: E402
from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode  # noqa: E402

pytestmark = pytest.mark.ros
CONFIG = BridgeConfig.from_params({})


class Probe:
    """The rest of the robot: publishes commands, records what the bridge publishes."""

    def __init__(self, context):
        self.node = rclpy.create_node("bridge_probe", context=context)
        self.commands = self.node.create_publisher(JointState, topics.JOINT_COMMANDS, 10)
        self.states: list[JointState] = []
        self.statuses: list[BridgeStatus] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.node.create_subscription(JointState, topics.JOINT_STATES, self.states.append, 10)
        self.node.create_subscription(BridgeStatus, topics.BRIDGE_STATUS, self.statuses.append, 10)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append, 10)

    def send(self, goals):
        self.commands.publish(JointState(name=list(goals), position=[float(v) for v in goals.values()]))

    def latest(self) -> dict[str, float]:
        return dict(zip(self.states[-1].name, self.states[-1].position)) if self.states else {}

    def call(self, service_type, name, request, timeout=5.0):
        client = self.node.create_client(service_type, name)
        assert client.wait_for_service(timeout_sec=timeout)
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        assert done.wait(timeout)
        return future.result()


@contextmanager
def bridge(context, tmp_path, profile, faults=None, **params):
    link = str(tmp_path / "ttyMORPHO")
    runner = PtySimulator(Stm32Sim(profile, SimConfig(speed_scale=50), faults, log_frames=True),
                          link=link).start()
    overrides = {"port": link, "profile": profile, "morphogear.startup_delay": 0.05}
    overrides.update(params)
    node = SerialBridgeNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])
    probe = Probe(context)
    try:
        with spinning(context, node, probe.node):
            yield node, runner, probe
    finally:
        node.close()
        runner.stop()


def near(actual: dict, expected: dict, tolerance: float) -> bool:
    return all(name in actual and abs(actual[name] - value) <= tolerance
               for name, value in expected.items())


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_goals_reach_the_servos_and_joint_states_follow(ros_context, tmp_path, profile):
    with bridge(ros_context, tmp_path, profile) as (node, runner, probe):
        assert wait_for(lambda: node.link_state == BridgeStatus.CONNECTED, 5)
        goal = dict(stance_pose(0.4), front_shoulder=0.2)
        probe.send(goal)
        if profile == "morphogear":
            values = CONFIG.morphogear.mx_values(goal, CONFIG.limits) + \
                CONFIG.morphogear.ax_values(goal, CONFIG.limits)
            tolerance = math.radians(0.5)  # whole degrees on the wire
        else:
            by_id = CONFIG.ticks.goal_ticks(goal)
            values = [by_id[i] for i in range(1, 17)]
            tolerance = CONFIG.ticks.joints["front_gripper"].model.rad_per_tick
        assert wait_for(lambda: runner.sim.present() == values, 5), runner.sim.present()
        assert wait_for(lambda: near(probe.latest(), goal, tolerance), 5), probe.latest()
        assert probe.states[-1].name[0] == "front_shoulder"
        assert wait_for(lambda: any(s.frames_acknowledged > 0 for s in probe.statuses), 3)
        status = probe.statuses[-1]
        assert status.profile == profile and status.link_state == BridgeStatus.CONNECTED
        assert status.replies_missing == 0 and status.last_round_trip > 0
        assert wait_for(lambda: probe.diagnostics, 3)
        assert probe.diagnostics[-1].status[0].values


def test_unplug_and_replug_replays_startup_and_latest_goal(ros_context, tmp_path):
    with bridge(ros_context, tmp_path, "ticks", reconnect_backoff_min=0.05,
                reconnect_backoff_max=0.2) as (node, runner, probe):
        assert wait_for(lambda: node.link_state == BridgeStatus.CONNECTED, 5)
        probe.send(stance_pose())
        assert wait_for(lambda: near(probe.latest(), stance_pose(), 0.01), 5)
        runner.vanish(0.6)
        assert wait_for(lambda: node.link_state == BridgeStatus.DISCONNECTED, 3)
        received_before = len(runner.sim.received)
        latest = dict(stance_pose(), front_shoulder=-0.3, back_forearm=-1.2)
        probe.send(latest)  # while unplugged: must arrive after the replug
        assert wait_for(lambda: node.core.stats.reconnects == 1 and
                        node.link_state == BridgeStatus.CONNECTED, 5)
        assert wait_for(lambda: near(probe.latest(), latest, 0.01), 5), probe.latest()
        after = [f.cmd for f in runner.sim.received[received_before:]]
        assert after[:4] == [ticks.WATCHDOG, ticks.SPEEDS, ticks.TORQUE, ticks.GOAL]
        assert node._thread.is_alive()


def test_invalid_commands_are_rejected_counted_and_never_sent(ros_context, tmp_path):
    with bridge(ros_context, tmp_path, "morphogear") as (node, runner, probe):
        assert wait_for(lambda: node.link_state == BridgeStatus.CONNECTED, 5)
        probe.send(dict(stance_pose(), front_shoulder=0.9))            # out of limits
        probe.send(dict(stance_pose(), left_forearm=math.nan))         # not finite
        probe.send(dict(stance_pose(), tail=0.0))                      # unknown joint
        probe.commands.publish(JointState(name=["front_shoulder"], position=[]))  # malformed
        assert wait_for(lambda: node.core.stats.goals_rejected == 4, 5)
        assert not any(f.cmd == morphogear.SET_MX for f in runner.sim.received)
        assert wait_for(lambda: any(s.goals_rejected == 4 for s in probe.statuses), 3)


def test_injected_faults_are_counted(ros_context, tmp_path):
    faults = SimFaults(drop=0.2, corrupt=0.2)
    with bridge(ros_context, tmp_path, "ticks", faults, **{
            "ticks.heartbeat_period": 0.02, "reply_timeout": 0.05, "stale_reconnect": 0.5,
            "reconnect_backoff_min": 0.05}) as (node, runner, probe):
        stats = node.core.stats
        assert wait_for(lambda: runner.sim.counts.dropped >= 3 and runner.sim.counts.corrupted >= 3, 5)
        assert wait_for(lambda: stats.replies_missing >= 6 and stats.checksum_errors >= 1, 3)
        assert stats.bytes_discarded > 0
        with runner.lock:
            runner.sim.faults = SimFaults(delay=0.2)  # later than reply_timeout: late, not lost
        missing, late = stats.replies_missing, stats.replies_late
        assert wait_for(lambda: stats.replies_late >= late + 10, 3)
        assert stats.replies_missing - missing < stats.replies_late - late
        assert wait_for(lambda: any(v.key == "replies_late" and int(v.value) >= late + 10
                                    for d in probe.diagnostics for v in d.status[0].values), 3)
        with runner.lock:
            runner.sim.faults = SimFaults(silent=True)
        assert wait_for(lambda: node.link_state == BridgeStatus.STALE, 3)
        assert wait_for(lambda: stats.reconnects >= 1, 5)  # silence reopens the port
        with runner.lock:
            runner.sim.faults = SimFaults()
        assert wait_for(lambda: node.link_state == BridgeStatus.CONNECTED, 5)
        assert wait_for(lambda: any(s.checksum_errors >= 1 and s.reconnects >= 1
                                    for s in probe.statuses), 3)


def test_torque_and_reboot_services(ros_context, tmp_path):
    with bridge(ros_context, tmp_path, "ticks") as (node, runner, probe):
        assert wait_for(lambda: node.link_state == BridgeStatus.CONNECTED and runner.sim.torque_on, 5)
        response = probe.call(SetBool, topics.BRIDGE_TORQUE, SetBool.Request(data=False))
        assert response.success
        assert wait_for(lambda: not runner.sim.torque_on, 3)
        response = probe.call(Trigger, topics.BRIDGE_REBOOT, Trigger.Request())
        assert response.success
        assert wait_for(lambda: runner.sim.reboots == 1 and runner.sim.torque_on, 3)


def test_morphogear_refuses_torque_off(ros_context, tmp_path):
    with bridge(ros_context, tmp_path, "morphogear") as (node, runner, probe):
        response = probe.call(SetBool, topics.BRIDGE_TORQUE, SetBool.Request(data=False))
        assert not response.success and "no torque-off" in response.message


def test_missing_device_is_retried_without_crashing(ros_context, tmp_path):
    node = SerialBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=str(tmp_path / "absent")), Parameter("reconnect_backoff_min", value=0.05)])
    try:
        with spinning(ros_context, node):
            assert wait_for(lambda: "absent" in node._last_error, 3)
            assert node.link_state == BridgeStatus.DISCONNECTED and node._thread.is_alive()
    finally:
        node.close()
