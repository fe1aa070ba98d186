"""Every node exits 0, without a traceback, on the first SIGINT or SIGTERM, 100 of 100 times.

The nodes start together (their start-up is not what is measured) while traffic
flows into each (hand poses, gesture commands, joint commands and states, Vicon datagrams): a busy
executor is where the signal used to land mid-wait-set and fail. Each node is stopped in
turn, at a different moment after it is up, so only one process shuts down at a time on
a loaded machine, and every stop is held to the 2 s the issue asks for.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import threading
import time
from contextlib import contextmanager

import rclpy
from geometry_msgs.msg import PoseStamped
from morphoarms_msgs.msg import GestureCommand
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from firmware_bridge.joints import stance_pose
from helpers import console_script
from morphoarms_ros import topics
from morphoarms_ros.mocap import build_vicon_datagram

RUNS = 100
STOP_WITHIN = 2.0  # seconds from the signal to the exit
TRAFFIC_PERIOD = 0.004  # s between bursts of input


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


RELAY_PORT = free_udp_port()
NODES = {
    # node: (arguments, a line it logs once it is built)
    "mocap_relay_node": (["-p", f"port:={RELAY_PORT}"], "relay"),
    "gesture_node": ([], "gestures:"),
    "gait_node": ([], "gait:"),
    "serial_bridge_node": (["-p", "port:=loop://"], "profile"),
    "tf_publisher_node": ([], "fixed transforms"),
}


class Started:
    """One node process whose output is collected by a thread until it exits."""

    def __init__(self, node: str, executor: str = "single"):
        extra, self.ready_text = NODES[node]
        self.node = node
        self.proc = subprocess.Popen(
            [console_script(node), "--ros-args", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0",
                     MORPHOARMS_EXECUTOR=executor))
        self.lines: list[str] = []
        self.ready = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)
            if self.ready_text in line:
                self.ready.set()
        self.ready.set()  # it ended; the assertions below say how

    def stop(self, signum: int) -> float:
        """Send ``signum``; returns the seconds until the process exited (inf if not in 10 s)."""
        sent = time.monotonic()
        self.proc.send_signal(signum)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            return float("inf")
        finally:
            self.reader.join(timeout=5)
        return time.monotonic() - sent

    def output(self) -> str:
        return "".join(self.lines)


@contextmanager
def traffic():
    """Inputs for all the nodes from a thread of this process, until the block ends."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("shutdown_traffic", context=context)
    poses = [node.create_publisher(PoseStamped, topics.HAND_POSE[hand], qos_profile_sensor_data)
             for hand in ("left", "right")]
    gestures = node.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    joints = node.create_publisher(JointState, topics.JOINT_COMMANDS, 10)
    states = node.create_publisher(JointState, topics.JOINT_STATES, 10)  # for tf_publisher_node
    stance = stance_pose()
    joint_msg = JointState(name=list(stance), position=list(stance.values()))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stop = threading.Event()

    def run():
        pose = PoseStamped()
        pose.header.frame_id = "operator"
        count = 0
        while not stop.wait(TRAFFIC_PERIOD):
            pose.header.stamp = joint_msg.header.stamp = node.get_clock().now().to_msg()
            for publisher in poses:
                publisher.publish(pose)
            joints.publish(joint_msg)
            states.publish(joint_msg)
            sock.sendto(build_vicon_datagram(count, [("left_glove", (0.0, 0.0, 1000.0), (0, 0, 0)),
                                                     ("right_glove", (0.0, 0.0, 1000.0), (0, 0, 0))]),
                        ("127.0.0.1", RELAY_PORT))
            if count % 100 == 0:
                gestures.publish(GestureCommand(hand=GestureCommand.RIGHT, command="step_forward"))
            count += 1

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=5)
        sock.close()
        node.destroy_node()
        context.try_shutdown()


def test_every_node_stops_cleanly_on_the_first_signal():
    with traffic():
        stops, failures = stop_every_node(RUNS)
    assert not failures, f"{len(failures)} of {RUNS} stops failed:\n" + "\n".join(failures[:5])
    assert len(stops) == RUNS
    print(f"slowest stop {max(stops):.2f} s, median {sorted(stops)[RUNS // 2]:.2f} s")


def test_every_node_stops_cleanly_on_the_events_executor_too():
    """`up --executor events` (rclpy's experimental EventsExecutor): the same stops, fewer."""
    runs = 20
    with traffic():
        stops, failures = stop_every_node(runs, executor="events")
    assert not failures, f"{len(failures)} of {runs} stops failed:\n" + "\n".join(failures[:5])
    assert len(stops) == runs


def stop_every_node(runs: int, executor: str = "single") -> tuple[list[float], list[str]]:
    failures = []
    stops = []
    run = 0
    while run < runs:
        batch = [Started(node, executor) for node in NODES]
        try:
            for index, started in enumerate(batch):
                assert started.ready.wait(60), f"{started.node} did not start: {started.output()}"
                assert started.proc.poll() is None, f"{started.node} ended: {started.output()}"
                # A different moment of the spin each time: 0 to 0.27 s after start-up.
                time.sleep((run % 10) * 0.03)
                signum = signal.SIGINT if run % 2 == 0 else signal.SIGTERM
                took = started.stop(signum)
                stops.append(took)
                output = started.output()
                code = started.proc.returncode
                if code != 0 or took > STOP_WITHIN or "Traceback" in output:
                    failures.append(f"run {run} {started.node} {signum.name}: exit {code} after "
                                    f"{took:.2f} s\n{output[-1500:]}")
                run += 1
        finally:
            for started in batch:
                if started.proc.poll() is None:
                    started.proc.kill()
                    started.proc.wait()
    return stops, failures
