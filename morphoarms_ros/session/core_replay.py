"""Deterministic replay: the recorded hand poses drive the gesture, gait and protocol cores
on simulated time, with no DDS. The same bag gives the same report and the same serial
byte stream every time.

It runs what the nodes run, in the same order and on the same time bases:

- gesture_node: each pose is fed to :class:`GestureRecognizer` with its header stamp (its
  log time when unstamped), in the gait mode of the moment; the recogniser is ticked
  before each sample (gesture_node's lost-hand timer).
- gait_node: a recognised command reaches the engine at the log time of the pose that
  fired it (the node's sim clock when the pose arrives); the control loop runs at
  ``control_rate`` on the bag's clock and publishes joints as gait_node does (every tick
  while moving, at ``idle_publish_rate`` when idle); each published pose also updates the
  body simulator.
- serial_bridge_node: each published set of joint goals goes through :class:`BridgeCore`
  (validation, rate limit, encoding) and its frames to an in-process :class:`Stm32Sim`,
  whose replies come back to the core; every byte written is hashed.
"""
from __future__ import annotations

import hashlib
import math
import os
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, NamedTuple, Sequence

from firmware_bridge.joints import JOINT_NAMES, LimitError
from firmware_bridge.link import PROFILES, BridgeConfig, BridgeCore
from firmware_bridge.stm32_sim import Stm32Sim
from morphoarms_ros import topics
from morphoarms_ros.config import load_node_params, nested_params
from morphoarms_ros.gait import GAIT_DEFAULTS, GaitConfig, GaitEngine
from morphoarms_ros.gait.engine import GaitLoop, GaitOutputs, stamp_parts, status_key, timer_period_ns
from morphoarms_ros.gait.primitives import MANIPULATOR_LIMB
from morphoarms_ros.gestures import STATE_PERIOD, GestureConfig, GestureStage
from morphoarms_ros.mocap.pose_cdr import decode_pose_fast
from morphoarms_ros.mocap.relay import configured_workspace_radius, within_workspace
from morphoarms_ros.session.bags import BagError, SessionBag
from morphoarms_ros.session.from_topics import ReportBuilder, yaw_of
from morphoarms_ros.session.picture import SessionTrace
from morphoarms_ros.session.report import CommandEvent, SessionReport
from morphoarms_ros.session.session_topics import POSE
from morphoarms_ros.vocabulary import GRIPPER_COMMANDS

#: A bag folder may carry the parameters it was recorded with (a ROS params file); both
#: replay modes then apply them over config/ (e.g. the demo's gait time_scale).
SESSION_PARAMS_FILE = "session_params.yaml"
NODE_FILES = {
    "gesture_node": ("gestures.yaml",),
    "gait_node": ("robot.yaml", "gait.yaml"),
    "serial_bridge_node": ("robot.yaml", "bridge.yaml"),
}


class ReplayError(ValueError):
    """The bag cannot drive a replay (what is missing is named)."""


class ReplayOptionError(ReplayError):
    """An option names something the bag does not have (a usage error)."""


class HandSample(NamedTuple):
    """One recorded hand pose (a tuple: a replay makes one per pose)."""
    hand: str
    log_ns: int         # nanoseconds from the bag's first message (the replay's sim time)
    stamp_ns: int       # the header stamp (0: unstamped), the gesture core's time base
    position: tuple[float, float, float] | None

    @property
    def log_t(self) -> float:
        return self.log_ns * 1e-9

    @property
    def stamp_t(self) -> float:
        """The stamp in seconds as gesture_node computes it (rclpy Time nanoseconds)."""
        return self.stamp_ns * 1e-9


@dataclass
class ReplaySettings:
    """Configuration of a replay: which topics are the hands, the wire profile, and the
    parameter files applied over config/ (the files the nodes get in ros mode)."""
    hand_topics: dict[str, str] = field(default_factory=lambda: dict(topics.HAND_POSE))
    profile: str | None = None
    extra_params: tuple[Path, ...] = ()
    #: Hands whose topic the user named: a bag without it is an error, not one hand less.
    required_hands: tuple[str, ...] = ()
    _cache: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False, compare=False)

    def params(self, node: str) -> dict[str, Any]:
        """The node's flat parameters (read once; a copy each call)."""
        if node not in self._cache:
            self._cache[node] = self._read_params(node)
        return dict(self._cache[node])

    def _read_params(self, node: str) -> dict[str, Any]:
        merged: dict[str, Any] = {}
        for name in NODE_FILES[node]:
            merged.update(load_node_params(name, node))
        for extra in self.extra_params:
            merged.update(load_node_params(extra, node))
        if node == "serial_bridge_node" and self.profile:
            merged["profile"] = self.profile
        return merged

    def write_session_params(self, folder: Path) -> None:
        """Store every gait parameter of this replay and the other nodes' extra parameters
        as ``folder``'s session_params.yaml, so a bag recorded from the replay replays
        with the same configuration (the same gait type, whatever config/ says then)."""
        import yaml

        document = {}
        for node in NODE_FILES:
            flat: dict[str, Any] = {}
            if node == "gait_node":  # the gait type and every gait parameter it ran with
                flat.update({k: v for k, v in self.params(node).items() if k in GAIT_DEFAULTS})
            for extra in self.extra_params:
                flat.update(load_node_params(extra, node))
            if node == "serial_bridge_node" and self.profile:
                flat["profile"] = self.profile
            if flat:
                document[node] = {"ros__parameters": nested_params(flat)}
        if document:
            write_session_params_file(folder, "# Parameters of the replay this bag was recorded from.\n"
                                      + yaml.safe_dump(document, sort_keys=True))

    def validate(self) -> None:
        """ValueError (one sentence naming the parameter) if a node's parameters are not
        valid: the replay would fail the same way once started."""
        GestureConfig.from_params(self.params("gesture_node"))
        GaitConfig.from_params(self.params("gait_node"))
        BridgeConfig.from_params(self.params("serial_bridge_node"))

    def params_files(self, node: str) -> list[Path]:
        from morphoarms_ros.config import config_path

        return [config_path(name) for name in NODE_FILES[node]] + list(self.extra_params)


def write_session_params_file(folder: str | Path, text: str) -> Path:
    """``folder``/session_params.yaml, written whole or not at all."""
    from morphoarms_ros.outputs import write_output

    return write_output(Path(folder) / SESSION_PARAMS_FILE, text, SESSION_PARAMS_FILE).path


def settings_for_bag(bag_path: str | Path, hand_topics: Mapping[str, str] | None = None,
                     profile: str | None = None, extra_params: Sequence[Path] = ()) -> ReplaySettings:
    extras = list(extra_params)
    bag_path = Path(bag_path)
    folder = bag_path if bag_path.is_dir() else bag_path.parent
    if os.path.lexists(folder / SESSION_PARAMS_FILE):   # not a regular file: an error when read
        extras.insert(0, folder / SESSION_PARAMS_FILE)
    if profile is not None and profile not in PROFILES:
        raise ReplayError(f"unknown profile {profile!r}; choose {' or '.join(PROFILES)}")
    return ReplaySettings(dict(hand_topics or topics.HAND_POSE), profile, tuple(extras))


# --- reading the hands ---------------------------------------------------------------
def check_hand_topics(bag: SessionBag, hand_topics: Mapping[str, str],
                      required: Sequence[str] = ()) -> None:
    info = bag.info
    for hand in required:
        if hand_topics[hand] not in info.topics:
            raise ReplayOptionError(f"--{hand}-topic {hand_topics[hand]} is not in the bag; its "
                              f"topics: {', '.join(sorted(info.topics))}")
    missing = [f"{hand} hand {topic}" for hand, topic in hand_topics.items()
               if topic not in info.topics]
    wrong = [f"{topic} is {info.topics[topic].msgtype}, not {POSE}"
             for topic in hand_topics.values()
             if topic in info.topics and info.topics[topic].msgtype != POSE]
    if wrong:
        raise ReplayError(f"{info.path}: " + "; ".join(wrong))
    if len(missing) == len(hand_topics):
        poses = bag.topics_of_type(POSE)
        hint = (f"; PoseStamped topics in the bag: {', '.join(poses)} (remap with "
                f"--left-topic/--right-topic)") if poses else ""
        raise ReplayError(f"{info.path} has no hand pose topics: missing "
                          f"{' and '.join(missing)}{hint}\nwhat the bag holds:\n{info.describe()}")
    if not any(info.topics[t].count for t in hand_topics.values() if t in info.topics):
        raise ReplayError(f"{info.path}: the hand pose topics hold no messages\n"
                          f"what the bag holds:\n{info.describe()}")


def hand_samples(bag: SessionBag, hand_topics: Mapping[str, str],
                 on_bad: Callable[[str], None] | None = None,
                 recorder: "CoreRecorder | None" = None,
                 window=None, workspace_radius: float | None = None,
                 out_of_workspace: dict[str, int] | None = None) -> Iterator[HandSample]:
    """The hand poses in log-time order. A message that does not decode is reported through
    ``on_bad`` and replayed as an invalid sample (as a garbled tracker frame would be).
    ``window`` (a morphoarms_ros.session.clock.Span) keeps only the poses inside it, timed
    from its start (--longest-span of a bag whose clock jumps). A finite pose farther than
    ``workspace_radius`` from the origin (the relay's bound: 1e300 is no hand) is replayed
    as an invalid sample, as one that does not decode, and counted in
    ``out_of_workspace``."""
    by_topic = {topic: hand for hand, topic in hand_topics.items()}
    start = bag.info.start_ns if window is None else window.start_ns
    isfinite = math.isfinite
    for message in bag.messages(by_topic):
        log_time_ns = message.log_time_ns
        if window is not None and not window.start_ns <= log_time_ns <= window.end_ns:
            continue
        hand = by_topic[message.topic]
        log_ns = log_time_ns - start
        if recorder is not None:
            recorder.pose(hand, log_time_ns, message.raw)
        decoded = decode_pose_fast(message.raw)
        if decoded is None:
            try:
                msg = bag.decode(message)
                p = msg.pose.position
                stamp = msg.header.stamp
                decoded = (stamp.sec * 1_000_000_000 + stamp.nanosec, (p.x, p.y, p.z))
            except BagError as exc:
                if on_bad:
                    on_bad(str(exc))
                # stamped with its log time, as the tracker frame it stands for
                yield HandSample(hand, log_ns, log_time_ns, None)
                continue
        stamp, position = decoded
        # the distance first: it is cheap and almost always within
        if (workspace_radius is not None and not within_workspace(position, workspace_radius)
                and isfinite(position[0]) and isfinite(position[1]) and isfinite(position[2])):
            if out_of_workspace is not None:
                out_of_workspace[hand] = out_of_workspace.get(hand, 0) + 1
            yield HandSample(hand, log_ns, log_time_ns, None)
            continue
        yield HandSample(hand, log_ns, stamp, position)


# --- recording a core replay -------------------------------------------------------------
class CoreRecorder:
    """Writes what the nodes would publish during a core replay (and the input poses) into
    a bag, so a core replay can be inspected, replayed again or fed to ``metrics``."""

    def __init__(self, out: str | Path, start_ns: int, storage: str = "mcap"):
        from morphoarms_ros.session.bags import BagWriter, default_qos, session_typestore
        from morphoarms_ros.session.session_topics import SESSION_TYPES

        self.store = session_typestore()
        self.T = self.store.types
        self.start_ns = start_ns
        from morphoarms_ros.session.robot_topics import RobotTopics

        self.writer = BagWriter(Path(out), storage)
        for topic in (topics.HAND_POSE["left"], topics.HAND_POSE["right"], topics.GESTURE_COMMANDS,
                      topics.GAIT_STATUS, topics.JOINT_COMMANDS, topics.JOINT_STATES,
                      topics.BODY_POSE):
            self.writer.add_topic(topic, SESSION_TYPES[topic], [default_qos(depth=10)])
        self._status_key = None
        self.robot = RobotTopics(self.writer)
        self.robot.start(start_ns)
        #: With --physics: the twin, whose ground truth goes beside each /joint_states.
        self.twin = None
        self._ball = None

    def _ns(self, t: float) -> int:
        return self.start_ns + int(round(t * 1e9))

    def _header(self, t: float, frame: str = ""):
        ns = self._ns(t)
        return self.T["std_msgs/msg/Header"](
            stamp=self.T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
            frame_id=frame)

    def pose(self, hand: str, log_ns: int, raw: bytes) -> None:
        self.writer.write(topics.HAND_POSE[hand], log_ns, raw)

    def gesture(self, t: float, gesture) -> None:
        T = self.T
        msg = T["morphoarms_msgs/msg/GestureCommand"](
            header=self._header(t, "operator"), hand=0 if gesture.hand == "left" else 1,
            command=gesture.command, mode=int(gesture.mode),
            displacement=T["geometry_msgs/msg/Vector3"](*map(float, gesture.displacement)))
        self.writer.write_message(topics.GESTURE_COMMANDS, self._ns(t), msg)

    def status(self, t: float, status) -> None:
        key = status_key(status)
        if key == self._status_key:
            return
        self._status_key = key
        msg = self.T["morphoarms_msgs/msg/GaitStatus"](
            header=self._header(t), mode=int(status.mode), busy=status.busy,
            active_primitive=status.active_primitive, progress=float(status.progress),
            duration=float(status.duration), stretched=bool(status.stretched),
            gait_type=status.gait_type,
            last_command=status.last_command, last_accepted=status.last_accepted,
            last_reason=status.last_reason, commands_accepted=status.commands_accepted,
            commands_rejected=status.commands_rejected)
        self.writer.write_message(topics.GAIT_STATUS, self._ns(t), msg)

    def joints(self, t: float, joints: Mapping[str, float], pose) -> None:
        import numpy as np

        T = self.T
        msg = T["sensor_msgs/msg/JointState"](
            header=self._header(t), name=list(JOINT_NAMES),
            position=np.array([joints[n] for n in JOINT_NAMES], dtype=np.float64),
            velocity=np.array([], dtype=np.float64), effort=np.array([], dtype=np.float64))
        self.writer.write_message(topics.JOINT_COMMANDS, self._ns(t), msg)
        body = T["geometry_msgs/msg/PoseStamped"](
            header=self._header(t, "odom"), pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=pose.x, y=pose.y, z=pose.z),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(pose.yaw / 2), w=math.cos(pose.yaw / 2))))
        self.writer.write_message(topics.BODY_POSE, self._ns(t), body)
        q = body.pose.orientation
        self.robot.body(self._ns(t), self._ns(t), "odom", "base_link", (pose.x, pose.y, pose.z),
                        (q.x, q.y, q.z, q.w))

    def joint_states(self, t: float, values) -> None:
        """/joint_states as serial_bridge_node publishes it (REP 103 values), and its /tf."""
        import numpy as np

        msg = self.T["sensor_msgs/msg/JointState"](
            header=self._header(t), name=list(values.names),
            position=np.array(values.position, dtype=np.float64),
            velocity=np.array(values.velocity, dtype=np.float64),
            effort=np.array(values.effort, dtype=np.float64))
        self.writer.write_message(topics.JOINT_STATES, self._ns(t), msg)
        self.robot.joints(self._ns(t), self._ns(t), values.names, values.position)
        if self.twin is not None:
            self._twin_truth(self._ns(t))

    def _twin_truth(self, ns: int) -> None:
        """world -> twin/base_link, and the ball marker where the ball moved 1 mm or more
        (what tf_publisher_node makes of twin_node's /twin/body_pose and /twin/ball_pose)."""
        body = self.twin.body()
        w, x, y, z = body.quat
        self.robot.body(ns, ns, "world", "twin/base_link", (body.x, body.y, body.z), (x, y, z, w))
        ball = self.twin.ball()
        if ball is not None and (self._ball is None or
                                 max(abs(a - b) for a, b in zip(ball, self._ball)) >= 1e-3):
            self._ball = tuple(float(v) for v in ball)
            self.robot.markers(ns, self._ball)

    def close(self) -> None:
        self.writer.close()


# --- the replay ------------------------------------------------------------------------
@dataclass
class CoreReplayResult:
    report: SessionReport
    trace: SessionTrace
    serial_bytes: int
    bridge_goals_rejected: int
    bad_messages: list[str]
    #: per hand: the recogniser's counters (valid, invalid, out of order, losses ...)
    hand_counters: dict[str, dict[str, int]] = field(default_factory=dict)
    #: per hand: finite poses beyond the relay's workspace_radius, replayed as invalid
    out_of_workspace: dict[str, int] = field(default_factory=dict)

    def warnings(self) -> list[str]:
        """What a person should know about the input: nothing is dropped silently."""
        out = []
        for hand, n in sorted(self.out_of_workspace.items()):
            out.append(f"{hand} hand: {n} pose(s) farther from the origin than the relay's "
                       f"workspace_radius ({configured_workspace_radius():g} m) were rejected "
                       "and replayed as invalid samples")
        if self.bad_messages:
            out.append(f"{len(self.bad_messages)} hand pose message(s) did not decode and were "
                       f"replayed as invalid samples; first: {self.bad_messages[0]}")
        for hand, counts in self.hand_counters.items():
            if not any(counts.values()):
                out.append(f"the {hand} hand sent no pose (its topic is not in the bag)")
            skipped = {k: v for k, v in counts.items()
                       if k in ("invalid_samples", "out_of_order", "clock_resets", "losses") and v}
            if skipped:
                out.append(f"{hand} hand: " + ", ".join(f"{v} {k.replace('_', ' ')}"
                                                       for k, v in skipped.items()))
        if self.bridge_goals_rejected:
            out.append(f"the bridge refused {self.bridge_goals_rejected} joint goal set(s) "
                       "(out of limits or not encodable)")
        return out


def stamp_seconds_of(t: float) -> float:
    """``t`` as a reader of a message stamped with it gets it back (sec + nanosec)."""
    sec, nanosec = stamp_parts(t)
    return sec + nanosec * 1e-9


class _Quaternion(NamedTuple):
    x: float
    y: float
    z: float
    w: float


def body_yaw_as_published(yaw: float) -> float:
    """The yaw a reader of /body_pose gets back from gait_node's quaternion."""
    return yaw_of(_Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))


class TimerGrid:
    """The nodes' timers as rcl fires them on sim time: each from time 0 on its own grid
    of whole nanoseconds. Both replay modes step sim time through :meth:`next_ns`."""

    def __init__(self, periods_s: Sequence[float]):
        self.periods = [timer_period_ns(p) for p in periods_s]
        self.next = list(self.periods)
        #: When the next timer is due (:meth:`next_ns`), kept up to date by :meth:`fire`.
        self.due_ns = min(self.next)

    def next_ns(self) -> int:
        return self.due_ns

    def fire(self, t_ns: int) -> list[int]:
        """Indices of the timers due at ``t_ns`` (in creation order), moved to their next."""
        due = [i for i, when in enumerate(self.next) if when <= t_ns]
        for i in due:
            self.next[i] += self.periods[i]
        self.due_ns = min(self.next)
        return due


#: After the last pose the session runs on until the gait is idle, then this long more
#: (the final statuses), at most RUN_ON_LIMIT_S.
RUN_ON_S = 0.5
RUN_ON_LIMIT_S = 120.0


def session_duration(last_pose_ns: int) -> float:
    """The report's duration: the hand poses' span from the bag's first message (a bag
    recorded from a replay also holds the outputs that ran on after the last pose)."""
    return last_pose_ns * 1e-9


def note_gripper_point(trace: SessionTrace | None, event: CommandEvent, loop: GaitLoop) -> None:
    """For the picture: where the manipulator's gripper tip is (world frame) as an
    accepted gripper command starts (both replay modes, when its verdict is heard)."""
    if trace is None or not event.accepted or event.command not in GRIPPER_COMMANDS:
        return
    tip = loop.body.feet_world(loop.engine.sample(event.t))[MANIPULATOR_LIMB]
    trace.gripper_points.append((event.t, event.command, (tip[0], tip[1])))


def gait_idle_after(builder: ReportBuilder, end_t: float) -> bool:
    """Whether the latest /gait_status is idle and stamped at or after ``end_t``."""
    latest = builder.last_status
    return latest is not None and not latest[1] and latest[0] >= end_t


class CorePipeline:
    """The three nodes' cores, composed as the lockstep ros replay runs the nodes: the same
    methods, at the same sim times, in the same order.

    Time is whole nanoseconds from the bag's first message. At each time the timers due
    fire in the order the nodes' timers do (gesture state tick, gait control tick, gait
    status, bridge turn); what they publish is then delivered (joint goals to the bridge,
    which takes a turn at once; the status to the gesture stage); then a pose due at that
    time goes to the gesture stage, its commands to the gait, the gait's status back.
    The report is made from the published outputs by the same ReportBuilder as ros mode.
    """

    def __init__(self, settings: ReplaySettings, trace: bool = True,
                 on_command: Callable[[CommandEvent], None] | None = None,
                 recorder: CoreRecorder | None = None):
        self.settings = settings
        self.recorder = recorder
        gesture_params = settings.params("gesture_node")
        self.gesture = GestureStage(GestureConfig.from_params(gesture_params))
        self.gait_config = GaitConfig.from_params(settings.params("gait_node"))
        self.gait = GaitLoop(self.gait_config)
        bridge_params = settings.params("serial_bridge_node")
        self.bridge_config = BridgeConfig.from_params(bridge_params)
        self.profile = self.bridge_config["profile"]
        self.bridge = BridgeCore(self.profile, self.bridge_config)
        self.stm32 = Stm32Sim(self.profile)
        self._connected = False
        self._states_recorded = -1
        self.grid = TimerGrid((gesture_params.get("state_period", STATE_PERIOD.default),
                               self.gait.control_period, self.gait.status_period,
                               1.0 / self.bridge_config["write_rate"]))
        self._timers = (self._gesture_tick, self._gait_tick, self._gait_status, self._bridge_turn)
        self.on_command = on_command
        self.builder = ReportBuilder(trace=SessionTrace() if trace else None)
        self.trace = self.builder.trace
        self._hash = hashlib.sha256()
        self.serial_bytes = 0
        self.goals_rejected = 0
        #: What the timers of one instant published, delivered once they have all run
        #: (the executor takes new messages only after the batch of ready timers).
        self._pending: deque[Callable[[], None]] = deque()
        self.t_ns = 0
        #: Without a trace only the latest /body_pose makes the report (its final pose):
        #: (time, pose) of the latest, handed to the builder in :meth:`report`.
        self._latest_body: tuple[float, Any] | None = None

    @property
    def engine(self) -> GaitEngine:
        return self.gait.engine

    # -- the nodes' callbacks ---------------------------------------------------------------
    def _gesture_tick(self, t: float) -> None:
        self.gesture.tick(t)

    def _gait_tick(self, t: float) -> None:
        outputs = self.gait.tick(t)
        self._pending.append(lambda: self._deliver_gait(t, outputs))

    def _gait_status(self, t: float) -> None:
        status = self.gait.periodic_status(t)
        self._pending.append(lambda: self._deliver_status(t, status))

    def _bridge_turn(self, t: float) -> None:
        if not self._connected:  # the node's first turn opens the port: start-up
            self._connected = True
            self._write(b"".join(self.bridge.startup(t)), t)
            return
        self._write(self.bridge.step(t, self.stm32.output(t)), t)
        if self.recorder is not None and self.bridge.joint_state_version != self._states_recorded:
            from morphoarms_ros.description.joint_states import joint_state_values

            self._states_recorded = self.bridge.joint_state_version  # as the node publishes
            self.recorder.joint_states(t, joint_state_values(self.bridge.joint_reading()))

    def _write(self, data: bytes, t: float) -> None:
        if data:
            self._hash.update(data)
            self.serial_bytes += len(data)
            self.stm32.receive(data, t)

    def _bridge_goals(self, joints: Mapping[str, float], t: float) -> None:
        try:
            self.bridge.set_goals(joints, t)
        except LimitError:
            self.goals_rejected += 1
            return
        self._bridge_turn(t)

    def _deliver_gait(self, t: float, outputs: GaitOutputs) -> None:
        if outputs.joints is not None:
            pose = outputs.body
            if self.recorder is not None:
                self.recorder.joints(t, outputs.joints, pose)
            if self.trace is not None:
                stamp = stamp_seconds_of(t)
                self.trace.add_joints(stamp, outputs.joints)
                self._report_body(t, pose)
            else:
                self._latest_body = (t, pose)
            self._bridge_goals(outputs.joints, t)
        if outputs.status is not None:
            self._deliver_status(t, outputs.status)

    def _report_body(self, t: float, pose) -> None:
        """/body_pose as the report's builder reads it (gait_node's stamp and quaternion)."""
        self.builder.body(stamp_seconds_of(t), pose.x, pose.y, body_yaw_as_published(pose.yaw))

    def _deliver_status(self, t: float, status) -> None:
        if self.recorder is not None:
            self.recorder.status(t, status)
        self.builder.status(stamp_seconds_of(t), status)
        self.gesture.mode = status.mode
        self._announce()

    def _announce(self) -> None:
        for event in self.builder.newly_decided():
            note_gripper_point(self.trace, event, self.gait)
            if self.on_command:
                self.on_command(event)

    # -- time -------------------------------------------------------------------------------
    def start(self) -> None:
        """t = 0: gait_node publishes its start pose and status as it comes up."""
        self._deliver_gait(0.0, self.gait.start(0.0))

    def advance(self, until_ns: int) -> None:
        """Fire every timer due up to and including ``until_ns``."""
        grid = self.grid
        while grid.due_ns <= until_ns:
            self.t_ns = grid.due_ns
            t = self.t_ns * 1e-9
            for index in grid.fire(self.t_ns):
                self._timers[index](t)
            while self._pending:
                self._pending.popleft()()
        if until_ns > self.t_ns:
            self.t_ns = until_ns

    def pose(self, sample: HandSample) -> None:
        hand, log_ns, stamp_ns, position = sample
        self.advance(log_ns)
        t = log_ns * 1e-9
        for gesture in self.gesture.on_pose(hand, t, stamp_ns * 1e-9, position):
            if self.recorder is not None:
                self.recorder.gesture(t, gesture)
            # /gesture_commands carries the pose's stamp
            stamp = (stamp_ns // 10**9 + stamp_ns % 10**9 * 1e-9 if stamp_ns else t)
            self.builder.gesture(stamp, gesture.hand, gesture.command)
            _, outputs = self.gait.command(gesture.command, t)
            self._deliver_gait(t, outputs)

    def finish(self, end_ns: int) -> None:
        """Run on past the last pose until the gait is idle at or after ``end_ns`` (as the
        robot would finish its last primitive), then RUN_ON_S more."""
        self.advance(end_ns)
        limit = end_ns + int(RUN_ON_LIMIT_S * 1e9)
        while not gait_idle_after(self.builder, end_ns * 1e-9) and self.grid.next_ns() <= limit:
            self.advance(self.grid.next_ns())
        self.advance(self.t_ns + int(RUN_ON_S * 1e9))

    def report(self, source: str, duration: float) -> SessionReport:
        if self._latest_body is not None:
            self._report_body(*self._latest_body)
            self._latest_body = None
        return self.builder.report(source, "core", duration,
                                   serial_sha256=self._hash.hexdigest(),
                                   frames_sent=self.stm32.counts.received)


def replay_core(bag_path: str | Path, settings: ReplaySettings | None = None,
                on_command: Callable[[CommandEvent], None] | None = None,
                progress: Callable[[float, float], None] | None = None,
                trace: bool = True, record: str | Path | None = None,
                physics=None, longest_span: bool = False) -> CoreReplayResult:
    """Replay ``bag_path`` deterministically; raises BagError / ReplayError with a message.

    ``physics`` (a morphoarms_ros.twin.replay.PhysicsRun) puts the physics twin behind the
    simulated STM32; the replay ends early when it says ``stopped`` (a tip-over). A bag
    whose clock jumps is refused (ClockJumpError), or with ``longest_span`` replayed over
    its longest consistent span only (morphoarms_ros.session.clock)."""
    from morphoarms_ros.session.clock import check_clock

    settings = settings or settings_for_bag(bag_path)
    bad: list[str] = []
    absurd: dict[str, int] = {}
    with SessionBag(bag_path) as bag:
        check_hand_topics(bag, settings.hand_topics, settings.required_hands)
        window = check_clock(bag, settings.hand_topics.values(), longest_span)
        duration = bag.info.duration_s if window is None else window.duration_s
        start_ns = bag.info.start_ns if window is None else window.start_ns
        recorder = CoreRecorder(record, start_ns) if record else None
        pipeline = CorePipeline(settings, trace=trace, on_command=on_command, recorder=recorder)
        if physics is not None:
            physics.attach(pipeline)
            if recorder is not None:
                recorder.twin = physics.twin
        pipeline.start()
        count = 0
        end_ns = 0
        try:
            for sample in hand_samples(bag, settings.hand_topics, bad.append, recorder,
                                       window, configured_workspace_radius(), absurd):
                pipeline.pose(sample)
                end_ns = sample.log_ns
                count += 1
                if progress is not None and count % 2000 == 0:
                    progress(sample.log_t, duration)
                if physics is not None and physics.stopped:
                    break
            else:
                pipeline.finish(end_ns)
        finally:
            if recorder is not None:
                recorder.close()
                settings.write_session_params(Path(record))
    if progress is not None:
        progress(duration, duration)
    report = pipeline.report(str(bag_path), session_duration(end_ns))
    from dataclasses import asdict

    counters = {hand: asdict(pipeline.gesture.recognizer.counters(hand))
                for hand in settings.hand_topics}
    return CoreReplayResult(report, pipeline.trace or SessionTrace(), pipeline.serial_bytes,
                            pipeline.goals_rejected, bad, counters, absurd)
