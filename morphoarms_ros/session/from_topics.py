"""A session report from the pipeline's own topics (/gesture_commands, /gait_status,
/body_pose, /joint_commands, /bridge_status), as the ros replay collects them or as a
session recorded on the robot holds them.

Messages may be rclpy or rosbags objects: only field names are used. Each command the
gait decides on makes gait_node publish a /gait_status whose counters
(``commands_accepted + commands_rejected``) went up by one, carrying the verdict; the
n-th /gesture_commands message is paired with the n-th verdict. Primitives are read off
the status stream: one starts when a status shows it running after an accepted command,
and ends at the first status that no longer shows it (a primitive with nothing to do,
which starts and ends at once, shows up only as an accepted command).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from morphoarms_ros import topics
from morphoarms_ros.session.metrics import compute_metrics
from morphoarms_ros.session.picture import SessionTrace
from morphoarms_ros.session.report import (BodyPose2D, CommandEvent, PrimitiveEvent,
                                           SessionReport)

HAND_NAMES = {0: "left", 1: "right"}


def stamp_seconds(msg: Any) -> float:
    stamp = msg.header.stamp
    return stamp.sec + stamp.nanosec * 1e-9


def yaw_of(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


@dataclass
class _Running:
    name: str
    t_start: float
    stretched: bool = False


@dataclass
class ReportBuilder:
    """Feed ``add(topic, t, msg)`` in arrival order (t: seconds on the session clock, from
    the session's first message); then ``report()``."""
    origin: float = 0.0  # seconds subtracted from header stamps
    use_stamps: bool = True
    gesture_topic: str = topics.GESTURE_COMMANDS
    status_topic: str = topics.GAIT_STATUS
    body_topic: str = topics.BODY_POSE
    joints_topic: str = topics.JOINT_COMMANDS
    bridge_topic: str = topics.BRIDGE_STATUS
    #: None: no picture asked for, so no series are kept.
    trace: SessionTrace | None = field(default_factory=SessionTrace)
    gestures: list[tuple[float, str, str]] = field(default_factory=list)
    verdicts: list[tuple[float, str, bool, str]] = field(default_factory=list)
    primitives: list[PrimitiveEvent] = field(default_factory=list)
    frames_sent: int = 0
    final_pose: BodyPose2D = field(default_factory=BodyPose2D)
    statuses: int = 0
    #: The gait types the statuses named, in the order they first did.
    gait_types: list[str] = field(default_factory=list)
    _decided: int | None = None
    _accepted: int | None = None
    _running: _Running | None = None
    _last_t: float = 0.0
    _latest: tuple[float, bool] | None = None
    _announced: int = 0

    def _time(self, t: float, msg: Any) -> float:
        if self.use_stamps:
            stamped = stamp_seconds(msg)
            if stamped > 0:
                return stamped - self.origin
        return t

    def add(self, topic: str, t: float, msg: Any) -> None:
        if topic == self.gesture_topic:
            self.gesture(self._time(t, msg), HAND_NAMES.get(msg.hand, "right"), msg.command)
        elif topic == self.status_topic:
            self.status(self._time(t, msg), msg)
        elif topic == self.body_topic:
            p = msg.pose.position
            self.body(self._time(t, msg), p.x, p.y, yaw_of(msg.pose.orientation))
        elif topic == self.joints_topic:
            if self.trace is not None:
                self.trace.add_joints(self._time(t, msg), dict(zip(msg.name, msg.position)))
        elif topic == self.bridge_topic:
            self.frames_sent = max(self.frames_sent, int(msg.frames_sent))

    # The typed entry points: the core replay feeds its cores' outputs here directly, so
    # both replay modes make their report in this one place.
    def gesture(self, t: float, hand: str, command: str) -> None:
        self.gestures.append((t, hand, command))

    def body(self, t: float, x: float, y: float, yaw: float) -> None:
        self.final_pose = BodyPose2D(x, y, yaw)
        if self.trace is not None:
            self.trace.body.append((t, x, y, yaw))

    @property
    def last_status(self) -> tuple[float, bool] | None:
        """(time, busy) of the latest status, None before the first."""
        return self._latest

    def status(self, t: float, msg: Any) -> None:
        """A /gait_status (or an EngineStatus: the same field names)."""
        self._latest = (t, bool(msg.busy))
        self.statuses += 1
        gait_type = getattr(msg, "gait_type", "")  # bags recorded before it was a field
        if gait_type and gait_type not in self.gait_types:
            self.gait_types.append(gait_type)
        self._last_t = max(self._last_t, t)
        decided = int(msg.commands_accepted) + int(msg.commands_rejected)
        new_accept = False
        if self._decided is None:
            # The first status we see: counters may already be non-zero (a recording that
            # started late); only later increments are commands of this session.
            self._decided, self._accepted = decided, int(msg.commands_accepted)
        elif decided > self._decided:
            # One verdict per increment; if statuses were lost, only the last one is known.
            for _ in range(decided - self._decided - 1):
                self.verdicts.append((t, "?", False, "verdict lost (a status message missed)"))
            self.verdicts.append((t, msg.last_command, bool(msg.last_accepted), msg.last_reason))
            new_accept = int(msg.commands_accepted) > (self._accepted or 0)
            self._decided, self._accepted = decided, int(msg.commands_accepted)
        running = self._running
        shows = msg.active_primitive if msg.busy else ""
        if running is not None and (shows != running.name or (new_accept and shows)):
            self.primitives.append(PrimitiveEvent(running.name, running.t_start, t, running.stretched))
            self._running = running = None
        if shows and running is None:
            self._running = _Running(shows, t, bool(getattr(msg, "stretched", False)))
        elif new_accept and not shows and msg.last_accepted:
            self.primitives.append(PrimitiveEvent(msg.last_command, t, t))

    def newly_decided(self) -> list[CommandEvent]:
        """The commands that got their verdict since the last call (printed live)."""
        start = self._announced
        self._announced = max(start, min(len(self.gestures), len(self.verdicts)))
        out = []
        for index in range(start, self._announced):
            _, hand, word = self.gestures[index]
            vt, _, accepted, reason = self.verdicts[index]
            out.append(CommandEvent(vt, hand, word, accepted, reason))
        return out

    def commands(self) -> list[CommandEvent]:
        out = []
        for index, (t, hand, word) in enumerate(self.gestures):
            if index < len(self.verdicts):
                vt, vword, accepted, reason = self.verdicts[index]
                if vword not in (word, "?"):
                    accepted, reason = False, f"verdict mismatch: gait decided on {vword}"
                out.append(CommandEvent(vt, hand, word, accepted, reason))
            else:
                out.append(CommandEvent(t, hand, word, False, "no verdict from the gait"))
        return out

    def report(self, source: str, mode: str, duration: float, serial_sha256: str = "",
               frames_sent: int | None = None) -> SessionReport:
        primitives = list(self.primitives)
        if self._running is not None:  # still running when the session ended
            primitives.append(PrimitiveEvent(self._running.name, self._running.t_start,
                                             max(self._last_t, self._running.t_start),
                                             self._running.stretched))
        commands = self.commands()
        if self.trace is not None:
            self.trace.commands = commands
            self.trace.primitives = primitives
        return SessionReport(commands=commands, primitives=primitives,
                             frames_sent=self.frames_sent if frames_sent is None else frames_sent,
                             serial_sha256=serial_sha256, final_body_pose=self.final_pose,
                             metrics=compute_metrics(primitives).to_dict(), source=source,
                             mode=mode, duration=duration, gait_types=list(self.gait_types))


def report_from_recording(bag_path, builder: ReportBuilder | None = None) -> SessionReport | None:
    """The report of a bag that recorded the pipeline's outputs (None if it has no
    /gait_status, i.e. only inputs: replay it instead)."""
    from morphoarms_ros.session.bags import SessionBag

    with SessionBag(bag_path) as bag:
        info = bag.info
        status = info.topics.get(topics.GAIT_STATUS)
        if status is None or not status.count or not status.decodable:
            return None
        builder = builder or ReportBuilder(origin=info.start_ns * 1e-9)
        wanted = [t for t in (builder.gesture_topic, builder.status_topic, builder.body_topic,
                              builder.joints_topic, builder.bridge_topic)
                  if t in info.topics and info.topics[t].decodable]
        for message in bag.messages(wanted):
            builder.add(message.topic, (message.log_time_ns - info.start_ns) * 1e-9,
                        bag.decode(message))
        return builder.report(str(bag_path), "recorded", info.duration_s)
