"""Lockstep ros mode: the real node classes (the ones ``gesture_node``, ``gait_node`` and
``serial_bridge_node`` start) in one process, one executor (ROS 2's composition pattern),
on ``use_sim_time``. The driver owns the sim clock and moves it tick by tick; after each
step it runs every callback that became ready, and the callbacks those made ready, until
nothing is left, before the next step. Nothing races wall time, so the report, serial
stream included, equals core mode's byte for byte (see docs/sessions.md for the measurements
behind one process rather than several with a handshake).

Sim time is nanoseconds from the bag's first message, stepped through the same
:class:`TimerGrid` as the core replay (rcl fires each timer on its own grid from 0). The
bridge talks to the STM32 simulator through its real Transport and pyserial, on the
in-process ``stm32sim://`` port, stamped with sim time.
"""
from __future__ import annotations

import inspect
import itertools
import math
import os
import time
from pathlib import Path
from typing import Callable

from firmware_bridge.stm32_sim import serve_loopback, stop_loopback
from morphoarms_ros import topics
from morphoarms_ros.mocap.pose_cdr import decode_pose_fast
from morphoarms_ros.mocap.relay import configured_workspace_radius, within_workspace
from morphoarms_ros.session.bags import BagError, SessionBag
from morphoarms_ros.session.core_replay import (RUN_ON_LIMIT_S, RUN_ON_S, ReplaySettings,
                                                TimerGrid, check_hand_topics, gait_idle_after,
                                                note_gripper_point, session_duration)
from morphoarms_ros.session.from_topics import ReportBuilder
from morphoarms_ros.session.picture import SessionTrace
from morphoarms_ros.session.report import CommandEvent
from morphoarms_ros.session.ros_replay import HashingSim, RosReplayResult
from morphoarms_ros.session.session_topics import SESSION_TYPES, ros_message_class

_NAMES = itertools.count()
#: Topics the driver listens to: what the report is made of, the joint commands for a
#: picture, and when recording, all the session's outputs.
REPORT_TOPICS = (topics.GESTURE_COMMANDS, topics.GAIT_STATUS, topics.BODY_POSE)
TRACE_TOPICS = REPORT_TOPICS + (topics.JOINT_COMMANDS,)
RECORD_TOPICS = TRACE_TOPICS + (topics.JOINT_STATES, topics.BRIDGE_STATUS)


class LockstepError(RuntimeError):
    """The nodes could not be run in lockstep (the message says why)."""


def lockstep_executor(context):
    """A SingleThreadedExecutor for lockstep: nodes are visited in the order they were
    added (rclpy keeps them in a set), and :meth:`drain` runs until idle.

    drain() keeps the executor's batch semantics (what is ready is collected first, in
    node order; what those callbacks publish is taken in the next batch) but polls timers
    and takes from subscriptions directly instead of building a wait set: a wait set of
    four nodes (their services, QoS event handlers ...) costs about 1 ms here, most of a
    lockstep step; one of the subscriptions alone still costs more than taking from each
    (measured: 170 us against 55 us for ten). Services, clients, guard conditions and
    action servers are not served while draining: a replay calls none of them.

    The timers are the nodes' as they were added, in node order (asking each node for its
    timers on every batch was a tenth of a lockstep replay); like a publisher, a timer made
    later is a LockstepError (check_counted).

    Every publisher of the nodes added is counted (all of the replay's publishers are in
    this process, and DDS delivers to a reader of the same process as it publishes), so a
    subscription is taken from only while its topic has messages it has not taken: most
    take_message calls of a step found nothing, some 5 us each. A subscription not yet
    taken from (messages published before its node was added) is taken from until empty
    once."""
    from collections import defaultdict

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.subscription import Subscription

    MessageOnly = Subscription.CallbackType.MessageOnly

    class LockstepExecutor(SingleThreadedExecutor):
        def __init__(self):
            super().__init__(context=context)
            self._order: list = []
            #: (timer, its handle's is_timer_ready) of the nodes added, in node order.
            self._timers: list[tuple] = []
            #: Per topic, the messages published on it by the nodes added.
            self._published: defaultdict[str, int] = defaultdict(int)
            #: Per subscription in node order: [subscription, topic, messages taken] (None
            #: taken: not known yet, take until empty). The nodes create their
            #: subscriptions as they are made, before they are added.
            self._subscriptions: list[list] = []

        def add_node(self, node) -> bool:
            added = super().add_node(node)
            if added:
                self._order.append(node)
                self._timers += [(timer, timer.handle.is_timer_ready) for timer in node.timers]
                for publisher in node.publishers:
                    self._count_publishes(publisher)
                self._subscriptions += [[sub, sub.topic_name, None] for sub in node.subscriptions]
            return added

        def _count_publishes(self, publisher) -> None:
            published, topic, publish = self._published, publisher.topic_name, publisher.publish

            def counted(msg) -> None:
                publish(msg)
                published[topic] += 1

            publisher.publish = counted

        def check_counted(self) -> None:
            """LockstepError if a node made a publisher or subscription after it was
            added: what it published would not have been taken in step."""
            counted = {id(entry[0]) for entry in self._subscriptions}
            polled = {id(timer) for timer, _ in self._timers}
            for node in self._order:
                late = [p.topic_name for p in node.publishers
                        if getattr(p.publish, "__name__", "") != "counted"]
                late += [s.topic_name for s in node.subscriptions if id(s) not in counted]
                late += [f"a timer of {t.timer_period_ns * 1e-9:g} s" for t in node.timers
                         if id(t) not in polled]
                if late:
                    raise LockstepError(f"{node.get_name()} made {', '.join(late)} after it "
                                        "was added to the lockstep executor")

        def remove_node(self, node) -> None:
            super().remove_node(node)
            if node in self._order:
                self._order.remove(node)
                gone = set(node.subscriptions)
                self._subscriptions = [entry for entry in self._subscriptions
                                       if entry[0] not in gone]
                stopped = {id(timer) for timer in node.timers}
                self._timers = [entry for entry in self._timers if id(entry[0]) not in stopped]

        def get_nodes(self):
            return list(self._order)

        def drain(self) -> int:
            """Run ready callbacks, batch after batch, until a batch finds none."""
            total = 0
            published = self._published
            while True:
                timers = [timer for timer, ready in self._timers if ready()]
                takes = []
                for entry in self._subscriptions:
                    sub, topic, taken = entry
                    if taken is not None and taken >= published[topic]:
                        continue
                    info = sub.handle.take_message(sub.msg_type, sub.raw)
                    if info is None:   # nothing (left) for it: what its QoS depth dropped
                        entry[2] = published[topic]
                        continue
                    if taken is not None:
                        entry[2] = taken + 1
                    takes.append((sub, info))
                if not timers and not takes:
                    return total
                # Timers come first in rclpy's order; within a node they do, and what a
                # timer publishes is only taken in the next batch either way.
                for timer in timers:
                    timer.handle.call_timer()
                    _returned(timer.callback())
                for sub, info in takes:
                    if sub._callback_type is MessageOnly:
                        _returned(sub.callback(info[0]))
                    else:
                        _returned(sub.callback(*info))
                total += len(timers) + len(takes)

    return LockstepExecutor()


def _returned(value) -> None:
    if value is not None and inspect.isawaitable(value):
        if hasattr(value, "close"):
            value.close()
        raise LockstepError("a callback awaited something during a lockstep replay")


class _Driver:
    """The driver node: /clock, the recorded poses, and the outputs the report is made of."""

    def __init__(self, context, builder: ReportBuilder, record_topics: tuple[str, ...],
                 on_message: Callable[[str, object], None]):
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.node = Node(f"morphoarms_lockstep_{os.getpid()}", context=context)
        self.builder = builder
        self.t_ns = 0
        #: The one /clock message, handed to each node's time source (see set_clock).
        self.clock = Clock()
        self.time_sources: list = []
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        pose_type = ros_message_class(SESSION_TYPES[topics.HAND_POSE["left"]])
        self.pose_pubs = {hand: self.node.create_publisher(pose_type, topic, reliable)
                          for hand, topic in topics.HAND_POSE.items()}
        self.received = {topic: 0 for topic in record_topics}
        for topic in record_topics:
            self.node.create_subscription(
                ros_message_class(SESSION_TYPES[topic]), topic,
                lambda msg, topic=topic: self._on(topic, msg), reliable)
        self._on_message = on_message
        #: What a message that does not decode is replayed as (core mode: an invalid
        #: sample): no position.
        self.invalid_pose = pose_type()
        p = self.invalid_pose.pose.position
        p.x = p.y = p.z = float("nan")

    def _on(self, topic: str, msg) -> None:
        self.received[topic] += 1
        if topic in TRACE_TOPICS:
            self.builder.add(topic, self.t_ns * 1e-9, msg)
        self._on_message(topic, msg)

    def set_clock(self, t_ns: int) -> None:
        """Sim time ``t_ns`` on every node: each node's time source gets the /clock message
        as its subscription would hand it over. Published on /clock, it would cost each
        node a take and an executor batch per step (about a fifth of a lockstep replay)
        and change nothing else: a node takes /clock before anything else of a step."""
        self.t_ns = t_ns
        stamp = self.clock.clock
        stamp.sec, stamp.nanosec = divmod(t_ns, 10**9)
        for source in self.time_sources:
            source.clock_callback(self.clock)


class _Recording:
    """--record of a lockstep replay: every input pose as it was in the bag, and every
    output at the original time base (log time and header stamps shifted by the bag's
    start, so the recording replays and reports like the original)."""

    def __init__(self, out: Path, start_ns: int, hand_topics: dict[str, str]):
        from morphoarms_ros.session.bags import BagWriter, default_qos

        from morphoarms_ros.session.bags import session_typestore

        self.start_ns = start_ns
        self.types = session_typestore().types
        self.writer = BagWriter(Path(out), "mcap")
        self.hand_topics = dict(hand_topics)
        for topic in list(topics.HAND_POSE.values()) + list(RECORD_TOPICS):
            self.writer.add_topic(topic, SESSION_TYPES[topic], [default_qos(depth=10)])
        from morphoarms_ros.session.robot_topics import RobotTopics

        # What tf_publisher_node would publish from these outputs (it does not run here).
        self.robot = RobotTopics(self.writer)
        self.robot.start(start_ns)

    def pose(self, hand: str, log_ns: int, raw: bytes) -> None:
        self.writer.write(topics.HAND_POSE[hand], log_ns, raw)

    def output(self, topic: str, msg, t_ns: int) -> None:
        message = _as_rosbags(msg, self.types)
        header = getattr(message, "header", None)
        # /gesture_commands carries the pose's own stamp (already on the original base).
        if header is not None and topic != topics.GESTURE_COMMANDS:
            ns = header.stamp.sec * 10**9 + header.stamp.nanosec + self.start_ns
            sec, nanosec = divmod(ns, 10**9)
            message.header = self.types["std_msgs/msg/Header"](
                stamp=self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                frame_id=header.frame_id)
        log_ns = self.start_ns + t_ns
        self.writer.write_message(topic, log_ns, message)
        if topic == topics.JOINT_STATES:
            stamp = message.header.stamp
            self.robot.joints(log_ns, stamp.sec * 10**9 + stamp.nanosec, message.name,
                              message.position)
        elif topic == topics.BODY_POSE:
            stamp, pose = message.header.stamp, message.pose
            self.robot.body(log_ns, stamp.sec * 10**9 + stamp.nanosec, message.header.frame_id,
                            "base_link", (pose.position.x, pose.position.y, pose.position.z),
                            (pose.orientation.x, pose.orientation.y, pose.orientation.z,
                             pose.orientation.w))

    def close(self) -> None:
        self.writer.close()


def _as_rosbags(msg, types):
    """An rclpy message as the rosbags message of the same type (rclpy's CDR pads empty
    sequences of doubles, which rosbags refuses to read back)."""
    import numpy as np

    package = type(msg).__module__.split(".")[0]
    kind = type(msg).__module__.split(".")[1]
    values = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            value = _as_rosbags(value, types)
        elif isinstance(value, (list, tuple)) and value and \
                hasattr(value[0], "get_fields_and_field_types"):
            value = [_as_rosbags(item, types) for item in value]
        elif not isinstance(value, (str, bytes, list, bool, int, float)):
            value = np.asarray(value)  # array.array and numpy arrays of numbers
        values[name] = value
    return types[f"{package}/{kind}/{type(msg).__name__}"](**values)


def _make_nodes(context, settings: ReplaySettings, port_url: str, profile: str):
    """The three nodes as ``ros2 run`` starts them with the replay's params files, on sim
    time; the bridge's port is the in-process simulator."""
    from rclpy.logging import LoggingSeverity
    from rclpy.parameter import Parameter

    from morphoarms_ros.nodes.gait_node import GaitNode
    from morphoarms_ros.nodes.gesture_node import GestureNode
    from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode

    def args(name: str) -> list[str]:
        out = ["--ros-args"]
        for path in settings.params_files(name):
            out += ["--params-file", str(path)]
        return out

    sim_time = Parameter("use_sim_time", value=True)
    made = []
    try:
        # Created subscribers first, so the gait's start pose and status reach them.
        gesture = GestureNode(context=context, cli_args=args("gesture_node"),
                              parameter_overrides=[sim_time])
        made.append(gesture)
        bridge = SerialBridgeNode(context=context, cli_args=args("serial_bridge_node"),
                                  parameter_overrides=[sim_time, Parameter("port", value=port_url),
                                                       Parameter("profile", value=profile)])
        made.append(bridge)
        gait = GaitNode(context=context, cli_args=args("gait_node"),
                        parameter_overrides=[sim_time])
        made.append(gait)
    except BaseException:
        for node in made:
            node.destroy_node()
        raise
    for node in made:
        # Their warnings (a refused command ...) are the report's business here.
        node.get_logger().set_level(LoggingSeverity.ERROR)
    return gesture, gait, bridge


def replay_lockstep(bag_path: str | Path, settings: ReplaySettings,
                    on_command: Callable[[CommandEvent], None] | None = None,
                    progress: Callable[[float, float], None] | None = None,
                    record: str | Path | None = None, trace: bool = True):
    """Replay ``bag_path`` through the real nodes in lockstep; returns a RosReplayResult."""
    import rclpy


    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    wall_start = time.monotonic()
    profile = settings.params("serial_bridge_node")["profile"]
    sim = HashingSim(profile)
    port_name = f"lockstep-{os.getpid()}-{next(_NAMES)}"
    builder = ReportBuilder(trace=SessionTrace() if trace else None)

    nodes_made: dict[str, object] = {}

    def announce(topic: str, msg) -> None:
        if topic != topics.GAIT_STATUS:
            return
        for event in builder.newly_decided():
            if "gait" in nodes_made:  # the node runs in this process: its loop is at hand
                note_gripper_point(builder.trace, event, nodes_made["gait"].loop)
            if on_command is not None:
                on_command(event)

    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--log-level", "error"])
    nodes = []
    recording = None
    executor = None
    try:
        with SessionBag(bag_path) as bag:
            check_hand_topics(bag, settings.hand_topics, settings.required_hands)
            info = bag.info
            end_ns = 0
            if record is not None:
                recording = _Recording(Path(record), info.start_ns, settings.hand_topics)

            def on_message(topic: str, msg) -> None:
                announce(topic, msg)
                if recording is not None:
                    recording.output(topic, msg, driver.t_ns)

            listen = RECORD_TOPICS if recording is not None else \
                TRACE_TOPICS if trace else REPORT_TOPICS
            driver = _Driver(context, builder, listen, on_message)
            url = serve_loopback(port_name, sim, lambda: driver.t_ns * 1e-9)
            gesture, gait, bridge = _make_nodes(context, settings, url, profile)
            nodes_made["gait"] = gait
            nodes = [gesture, gait, bridge]
            driver.time_sources = [node._time_source for node in nodes]
            clocks = [node.get_clock().handle for node in nodes]
            executor = lockstep_executor(context)
            for node in (driver.node, gesture, gait, bridge):
                executor.add_node(node)
            grid = TimerGrid((gesture.get_parameter("state_period").value,
                              gait.loop.control_period, gait.loop.status_period,
                              1.0 / bridge.config["write_rate"]))

            def step_to(t_ns: int) -> None:
                driver.set_clock(t_ns)
                _settle(executor, clocks, t_ns)

            def advance(until_ns: int, settle: bool = True) -> None:
                """Step through the timers due by ``until_ns``, then the clock to it (left
                to settle with what is published next when ``settle`` is False)."""
                while grid.next_ns() <= until_ns:
                    t_ns = grid.next_ns()
                    grid.fire(t_ns)
                    step_to(t_ns)
                if driver.t_ns < until_ns:
                    if settle:
                        step_to(until_ns)
                    else:
                        driver.set_clock(until_ns)

            step_to(0)
            duration = info.duration_s
            count = 0
            by_topic = {topic: hand for hand, topic in settings.hand_topics.items()}
            for message in bag.messages(by_topic):
                hand = by_topic[message.topic]
                log_ns = message.log_time_ns - info.start_ns
                # No timer is due at the pose's time once advance() returns, so the clock
                # moves to it and the pose goes out in the same step.
                advance(log_ns, settle=False)
                if recording is not None:
                    recording.pose(hand, message.log_time_ns, message.raw)
                driver.pose_pubs[hand].publish(_deliverable(bag, message, driver.invalid_pose))
                _settle(executor, clocks, log_ns)
                end_ns = log_ns
                count += 1
                if progress is not None and count % 2000 == 0:
                    progress(log_ns * 1e-9, duration)
            advance(end_ns)
            limit = end_ns + int(RUN_ON_LIMIT_S * 1e9)
            while not gait_idle_after(builder, end_ns * 1e-9) and grid.next_ns() <= limit:
                advance(grid.next_ns())
            advance(driver.t_ns + int(RUN_ON_S * 1e9))
            if progress is not None:
                progress(duration, duration)
            # Every pose counts once: valid, invalid or out of order (a clock reset is
            # also counted as valid or invalid).
            poses_taken = sum(gesture.recognizer.counters(h).valid_samples +
                              gesture.recognizer.counters(h).invalid_samples +
                              gesture.recognizer.counters(h).out_of_order
                              for h in ("left", "right"))
            executor.check_counted()
            if poses_taken != count:
                raise LockstepError(f"gesture_node took {poses_taken} of the {count} poses "
                                    "published: a message was lost")
            report = builder.report(str(bag_path), "ros", session_duration(end_ns),
                                    serial_sha256=sim.sha.hexdigest(),
                                    frames_sent=sim.counts.received)
    finally:
        if executor is not None:
            executor.shutdown()
        for node in nodes:
            node.destroy_node()
        if recording is not None:
            recording.close()
            settings.write_session_params(Path(record))
        stop_loopback(port_name)
        context.try_shutdown()
    return RosReplayResult(report, builder.trace or SessionTrace(),
                           time.monotonic() - wall_start, {})


def _deliverable(bag: SessionBag, message, invalid):
    """The bag's bytes unchanged, or for a message that does not decode, or whose finite
    position lies beyond the relay's workspace_radius, ``invalid`` (NaN position) stamped
    with the message's log time (core mode: an invalid sample then)."""
    decoded = decode_pose_fast(message.raw)
    if decoded is not None:
        position = decoded[1]
        if not within_workspace(position, configured_workspace_radius()) and \
                all(math.isfinite(v) for v in position):
            invalid.header.stamp.sec, invalid.header.stamp.nanosec = divmod(
                message.log_time_ns, 10**9)
            return invalid
        return message.raw
    try:
        bag.decode(message)
    except BagError:
        invalid.header.stamp.sec, invalid.header.stamp.nanosec = divmod(message.log_time_ns,
                                                                        10**9)
        return invalid
    return message.raw


def _settle(executor, clocks, t_ns: int, timeout: float = 10.0) -> None:
    """Run callbacks until every node's clock (``clocks``: their handles) reads ``t_ns`` and
    no timer of theirs is due (drain() returns only once no timer is ready)."""
    deadline = None
    while True:
        executor.drain()
        for clock in clocks:
            if clock.get_now().nanoseconds != t_ns:
                break
        else:
            return
        if deadline is None:
            deadline = time.monotonic() + timeout
        elif time.monotonic() > deadline:
            raise LockstepError(f"the nodes did not settle at sim time {t_ns * 1e-9:.3f} s")
        executor.spin_once(timeout_sec=0.001)
