"""Realtime replay (``--mode ros --realtime``): gesture_node, gait_node and
serial_bridge_node run as processes on ``use_sim_time``, the bridge talking to the STM32
simulator on a pty; this driver publishes /clock paced on wall time and the recorded pose
CDR (unchanged bytes) and collects what the nodes publish. Its figures are those of real
timing (latency, jitter, lost messages under load); its report is not reproducible. The
deterministic ros mode is :mod:`morphoarms_ros.session.lockstep`. With ``record``,
tf_publisher_node runs too, so the recording shows the robot (/robot_description, /tf).

As rosbag2's own play tests do, it starts "paused": it waits until every node has
subscribed to /clock and the hand poses, and the gait's and gesture's outputs have
matched its subscriptions, before the first pose goes out. The clock advances on a grid
of ``clock_step`` sim seconds between poses, paced at ``rate`` x real time.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

from firmware_bridge.stm32_sim import PtySimulator, Stm32Sim
from morphoarms_ros import topics
from morphoarms_ros.session.bags import SessionBag
from morphoarms_ros.session.core_replay import ReplaySettings, check_hand_topics
from morphoarms_ros.session.from_topics import ReportBuilder
from morphoarms_ros.session.picture import SessionTrace
from morphoarms_ros.session.report import CommandEvent, SessionReport
from morphoarms_ros.session.session_topics import SESSION_TYPES

NODES = ("gesture_node", "gait_node", "serial_bridge_node")
DEFAULT_RATE = 1.0
#: --fast: the highest rate at which realtime mode stayed within the golden tolerance
#: (0.25 s) here with both hands at 100 Hz (2 cores); see docs/sessions.md.
FAST_RATE = 10.0
#: The rates --realtime accepts (sim time per wall time).
RATE_RANGE = (0.1, 20.0)


class RosReplayError(RuntimeError):
    """The nodes did not come up or did not match (the message says which)."""


class HashingSim(Stm32Sim):
    """The simulator, also hashing every byte the bridge writes to it."""

    def __init__(self, profile: str):
        super().__init__(profile)
        self.sha = hashlib.sha256()
        self.bytes_in = 0

    def receive(self, data: bytes, t: float):
        self.sha.update(data)
        self.bytes_in += len(data)
        return super().receive(data, t)


@dataclass
class RosReplayResult:
    report: SessionReport
    trace: SessionTrace
    wall_time: float
    node_logs: dict[str, str] = field(default_factory=dict)


def _node_command(name: str, settings: ReplaySettings, extra: list[str]) -> list[str]:
    exe = Path(sys.executable).parent / name
    args = [str(exe), "--ros-args", "-p", "use_sim_time:=true"]
    for path in settings.params_files(name):
        args += ["--params-file", str(path)]
    return args + extra + ["--log-level", "warn"]


class _Driver:
    def __init__(self, context, builder: ReportBuilder, on_command):
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from morphoarms_ros.session.session_topics import ros_message_class

        self.node = Node("morphoarms_replay", context=context)
        self.builder = builder
        self.on_command = on_command
        self.lock = threading.Lock()
        self.clock_pub = self.node.create_publisher(Clock, topics.CLOCK, 10)
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        PoseStamped = ros_message_class(SESSION_TYPES[topics.HAND_POSE["left"]])
        self.pose_pubs = {hand: self.node.create_publisher(PoseStamped, topic, reliable)
                          for hand, topic in topics.HAND_POSE.items()}
        self.subs = {}
        self.last_status = None
        self.gestures = 0
        for topic in (topics.GESTURE_COMMANDS, topics.GAIT_STATUS, topics.BODY_POSE,
                      topics.JOINT_COMMANDS, topics.BRIDGE_STATUS):
            self.subs[topic] = self.node.create_subscription(
                ros_message_class(SESSION_TYPES[topic]), topic,
                lambda msg, topic=topic: self._on(topic, msg), reliable)
        self._clock_msg = Clock

    def _on(self, topic: str, msg) -> None:
        t = self.node.get_clock().now().nanoseconds * 1e-9  # wall; stamps are used instead
        with self.lock:
            self.builder.add(topic, t, msg)
            if topic == topics.GAIT_STATUS:
                self.last_status = msg
            elif topic == topics.GESTURE_COMMANDS:
                self.gestures += 1
            if self.on_command is not None:
                for event in self.builder.newly_decided():
                    self.on_command(event)

    def publish_clock(self, ns: int) -> None:
        from builtin_interfaces.msg import Time

        self.clock_pub.publish(self._clock_msg(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))

    def matched(self) -> list[str]:
        """What is still missing before the replay can start (empty: all matched)."""
        missing = []
        if self.clock_pub.get_subscription_count() < len(NODES):
            missing.append(f"/clock subscribers ({self.clock_pub.get_subscription_count()}"
                           f"/{len(NODES)})")
        for hand, pub in self.pose_pubs.items():
            if pub.get_subscription_count() < 1:
                missing.append(f"gesture_node on {topics.HAND_POSE[hand]}")
        for topic in (topics.GESTURE_COMMANDS, topics.GAIT_STATUS, topics.JOINT_COMMANDS):
            if self.subs[topic].get_publisher_count() < 1:
                missing.append(f"a publisher of {topic}")
        return missing


def replay_ros(bag_path: str | Path, settings: ReplaySettings, rate: float = DEFAULT_RATE,
               serial_url: str | None = None,
               on_command: Callable[[CommandEvent], None] | None = None,
               progress: Callable[[float, float], None] | None = None,
               clock_step: float = 0.02, startup_timeout: float = 30.0,
               record: str | Path | None = None) -> RosReplayResult:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    check_rate(rate)
    # A replay is a local affair: keep DDS discovery on this machine unless told otherwise.
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wall_start = time.monotonic()
    bag = SessionBag(bag_path)
    bag.open()
    try:
        check_hand_topics(bag, settings.hand_topics, settings.required_hands)
    except BaseException:
        bag.close()
        raise
    info = bag.info
    by_topic = {topic: hand for hand, topic in settings.hand_topics.items()}
    # Streamed from the bag as they are played, not loaded up front.
    messages = ((m.log_time_ns, by_topic[m.topic], m.raw) for m in bag.messages(by_topic))
    start_ns, end_ns = info.start_ns, info.end_ns
    profile = settings.params("serial_bridge_node")["profile"]

    sim = None
    pty = None
    if serial_url is None:
        sim = HashingSim(profile)
        pty = PtySimulator(sim).start()
        serial_url = pty.path
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    procs: dict[str, subprocess.Popen] = {}
    logs: dict[str, str] = {}
    context = rclpy.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    builder = ReportBuilder(origin=start_ns * 1e-9)
    driver = _Driver(context, builder, on_command)
    recorder = None
    port_file = None
    executor.add_node(driver.node)
    if record is not None:
        from morphoarms_ros.session.recorder import SessionRecorder

        recorder = SessionRecorder(record, use_sim_time=True, context=context)
        executor.add_node(recorder)
    spin = threading.Thread(target=executor.spin, daemon=True)
    spin.start()
    try:
        # A node's section in a params file outranks a plain -p, so the port goes in a file.
        port_file = Path(tempfile.mkdtemp(prefix="morphoarms_replay_")) / "port.yaml"
        port_file.write_text(yaml.safe_dump({"serial_bridge_node": {"ros__parameters": {
            "port": serial_url, "profile": profile}}}))
        for name in NODES:
            extra = ["--params-file", str(port_file)] if name == "serial_bridge_node" else []
            procs[name] = _drained(subprocess.Popen(
                _node_command(name, settings, extra), env=env, stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT, text=True, errors="replace"))
        if recorder is not None:  # what shows the robot in the recording (docs/viewers.md)
            procs[TF_NODE] = _drained(subprocess.Popen(
                _tf_node_command(), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                text=True, errors="replace"))
        driver.publish_clock(start_ns)
        deadline = time.monotonic() + startup_timeout
        while driver.matched() or (recorder is not None and not _tf_recording(recorder)):
            for name, proc in procs.items():
                if proc.poll() is not None:
                    raise RosReplayError(f"{name} exited with code {proc.returncode} at start-up:\n"
                                         + _output(proc))
            if time.monotonic() > deadline:
                missing = driver.matched() or [f"{TF_NODE} and the recorder on /tf"]
                raise RosReplayError("the nodes did not match within "
                                     f"{startup_timeout:.0f} s: missing {', '.join(missing)}")
            driver.publish_clock(start_ns)
            time.sleep(0.05)
        if recorder is not None:
            recorder.discover()
        # Let the gait publish its first status at the start time, so the gesture node
        # knows the mode before any pose.
        time.sleep(0.3)
        _play(driver, messages, start_ns, end_ns, rate, clock_step, progress)
        _check_alive(procs)
        # Run on until the gait is idle (as the robot would finish its last primitive).
        t_ns = end_ns
        step_ns = int(clock_step * 1e9)
        limit_ns = end_ns + int(120e9)
        paced = time.monotonic()
        while t_ns < limit_ns:
            status = driver.last_status
            if status is not None and not status.busy and \
                    status.header.stamp.sec * 10**9 + status.header.stamp.nanosec >= end_ns:
                break
            t_ns += step_ns
            driver.publish_clock(t_ns)
            paced += clock_step / rate
            _sleep_until(paced)
        for _ in range(int(0.5 / clock_step)):  # half a sim second more: the final statuses
            t_ns += step_ns
            driver.publish_clock(t_ns)
            paced += clock_step / rate
            _sleep_until(paced)
        time.sleep(0.3)
        _check_alive(procs)
    finally:
        for name, proc in procs.items():
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for name, proc in procs.items():
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            logs[name] = _output(proc)
        executor.shutdown()
        spin.join(timeout=5)
        if recorder is not None:
            recorder.close()
            recorder.destroy_node()
            settings.write_session_params(Path(record))
        driver.node.destroy_node()
        context.try_shutdown()
        bag.close()
        if pty is not None:
            pty.stop()
        if port_file is not None:
            shutil.rmtree(port_file.parent, ignore_errors=True)
    with driver.lock:
        report = builder.report(str(bag_path), "realtime", info.duration_s,
                                serial_sha256=sim.sha.hexdigest() if sim else "",
                                frames_sent=sim.counts.received if sim else None)
    return RosReplayResult(report, builder.trace, time.monotonic() - wall_start, logs)


TF_NODE = "tf_publisher_node"


def _tf_node_command() -> list[str]:
    from morphoarms_ros.config import config_path

    return [str(Path(sys.executable).parent / TF_NODE), "--ros-args", "-p", "use_sim_time:=true",
            "--params-file", str(config_path("tf_publisher.yaml")), "--log-level", "warn"]


def _tf_recording(recorder) -> bool:
    """tf_publisher_node listens to /joint_states and the recorder to what it publishes."""
    recorder.discover()
    return all(topic in recorder.counts for topic in (topics.TF, topics.TF_STATIC,
                                                      topics.ROBOT_DESCRIPTION)) and \
        any(info.node_name == TF_NODE
            for info in recorder.get_subscriptions_info_by_topic(topics.JOINT_STATES))


def check_rate(rate: float) -> None:
    """ValueError (one sentence) unless ``rate`` is a number within RATE_RANGE."""
    low, high = RATE_RANGE
    if not (isinstance(rate, (int, float)) and low <= rate <= high):
        raise ValueError(f"--rate must be between {low:g} and {high:g} (sim seconds per wall "
                         f"second), got {rate!r}")


def _drained(proc: subprocess.Popen) -> subprocess.Popen:
    """Reads the node's output as it comes, keeping the last lines: a pipe nobody reads
    fills after 64 KB, and the node then blocks in its logger (a long session of rejected
    poses writes that much even at --log-level warn)."""
    lines: deque[str] = deque(maxlen=OUTPUT_LINES_KEPT)

    def read() -> None:
        for line in proc.stdout:
            lines.append(line)

    proc.reader = threading.Thread(target=read, daemon=True, name="replay-node-output")
    proc.reader.start()
    proc.kept_lines = lines
    return proc


#: The lines of a node's output a realtime replay keeps (for errors and the report).
OUTPUT_LINES_KEPT = 2000


def _output(proc: subprocess.Popen) -> str:
    """The output kept of a node that has ended (or the part read so far)."""
    proc.reader.join(timeout=5)
    return "".join(proc.kept_lines)


def _check_alive(procs: dict[str, subprocess.Popen]) -> None:
    for name, proc in procs.items():
        if proc.poll() is not None:
            raise RosReplayError(f"{name} exited with code {proc.returncode} during the "
                                 f"replay; its output:\n{_output(proc)[-3000:]}")


def _sleep_until(deadline: float) -> None:
    delay = deadline - time.monotonic()
    if delay > 0:
        time.sleep(delay)


def _play(driver: _Driver, messages, start_ns: int, end_ns: int, rate: float,
          clock_step: float, progress) -> None:
    wall0 = time.monotonic()
    step_ns = int(clock_step * 1e9)
    next_clock = start_ns
    total = max(1e-9, (end_ns - start_ns) * 1e-9)
    for index, (log_ns, hand, raw) in enumerate(messages):
        while next_clock < log_ns:  # the clock moves on its grid up to the pose
            _sleep_until(wall0 + (next_clock - start_ns) * 1e-9 / rate)
            driver.publish_clock(next_clock)
            next_clock += step_ns
        _sleep_until(wall0 + (log_ns - start_ns) * 1e-9 / rate)
        driver.pose_pubs[hand].publish(raw)
        if progress is not None and index % 200 == 0:
            progress((log_ns - start_ns) * 1e-9, total)
    if progress is not None:
        progress(total, total)
