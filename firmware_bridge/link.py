"""The bridge core: a pure, deterministic model of the host side of the serial link.

The node (with a transport thread) and the session replay (``morphoarms replay --mode
core``) drive the same object, so both produce exactly the same bytes. It never reads a
clock: every call takes ``t``, seconds on any monotonic time base.

Usage::

    config = BridgeConfig.from_params(flat_params)   # config/bridge.yaml + config/robot.yaml
    core = BridgeCore("ticks", config)                # or "morphogear"
    out = core.startup(t)          # on every (re)connect: frames due now; the rest follow
    data = core.step(t, replies)   # one turn: reply bytes in, bytes to write out
    core.set_goals({"front_shoulder": 0.1}, t)        # LimitError: refused, nothing kept
    out += core.due_frames(t)      # call often: start-up, commands, goals (rate-limited,
                                   # latest wins), heartbeats / torque polls
    frames = core.on_reply_bytes(data, t)             # updates stats and joint positions
    core.stats                     # BridgeStats (the BridgeStatus counters)
    core.joint_positions           # {joint: rad}: ticks present positions, or for
                                   # morphogear the last goals the firmware acknowledged
    core.joint_reading()           # JointReading: names, positions, velocities, loads
    core.request_torque(on, t); core.request_reboot(t)

Goals merge (a message may carry a subset of joints). For ``morphogear`` a 0x01 frame is
only sent once all 12 limb joints have a goal and a 0x02 once all 4 grippers have one.
"""
from __future__ import annotations

import math
from collections import OrderedDict, deque
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from firmware_bridge import morphogear, ticks
from firmware_bridge.codec import Frame
from firmware_bridge.joints import (JOINT_NAMES, LIMB_KINDS, LIMBS, JointLimits, LimitError,
                                    joint_name, limits_from_params, split_joint_name)
from firmware_bridge.params import SERVO_SPEED_PARAMS, ParamSpec, defaults
from firmware_bridge.servo import KIND_MODELS, TicksCalibration, load_models

PROFILES = ("morphogear", "ticks")
#: An unanswered frame is overdue after ``reply_timeout`` and counted missing after this
#: many reply timeouts (or as soon as a later frame's answer passes it).
LATE_REPLY_FACTOR = 10
#: The goal rate limit lets a goal through this much early. Times in seconds are sums of
#: whole-nanosecond periods made floats: 2.32 - 2.30 is 0.01999999999999957, so without it
#: a 50 Hz publisher met a 50 Hz limit on sim time is held every other tick, and the
#: servos get half the goals, each one tick old.
RATE_SLACK_S = 1e-6
DEFAULT_PORT = "/dev/serial/by-id/usb-Silicon_Labs_CP2102_USB_to_UART_Bridge_Controller_0001-if00-port0"


def _default_mx_constant(limb: str, kind: str) -> int:
    return morphogear.DEFAULT_MX_CONSTANTS[morphogear.DEFAULT_SLOTS[limb]][LIMB_KINDS.index(kind)]


def _spec(name: str, default: Any, description: str,
          bounds: tuple[float, float] | None = None,
          choices: tuple[str, ...] | None = None) -> ParamSpec:
    # Every bridge parameter is fixed after start: a new port or profile means a restart.
    return ParamSpec(name, default, description, bounds, read_only=True, choices=choices)


def _table() -> list[ParamSpec]:
    rows: list[ParamSpec] = [
        _spec("profile", "morphogear", "wire profile: morphogear (today's firmware) or ticks",
              choices=PROFILES),
        _spec("port", DEFAULT_PORT, "pyserial URL or device path (loop://, /dev/ttyUSB0, a pty)"),
        _spec("baud", morphogear.BAUD, "baud rate", (1200, 4_000_000)),
        _spec("write_rate", 50.0, "most goal updates per second (latest goal wins)", (0.1, 1000.0)),
        _spec("reply_timeout", 0.1, "seconds after which an unanswered frame is overdue (the "
                                    "link shows stale; an answer after it counts late)",
              (0.001, 10.0)),
        _spec("stale_reconnect", 2.0, "seconds of firmware silence (while frames are unanswered) "
                                      "before the port is reopened; 0 never", (0.0, 60.0)),
        _spec("reconnect_backoff_min", 0.1, "first wait before reopening a lost port (s)",
              (0.01, 10.0)),
        _spec("reconnect_backoff_max", 2.0, "longest wait between reopening attempts (s)",
              (0.01, 60.0)),
        _spec("read_timeout", 0.005, "serial read timeout of the I/O thread (s)", (0.0005, 1.0)),
        *SERVO_SPEED_PARAMS,
        _spec("morphogear.startup_delay", 0.5, "wait after reboot and after speeds at start-up (s)",
              (0.0, 5.0)),
        _spec("morphogear.torque_poll_period", 1.0, "seconds between 0x04 torque reads (keep-alive "
                                                    "and upper-arm efforts); 0 never", (0.0, 60.0)),
        _spec("morphogear.speed_order", list(morphogear.MorphogearCalibration().speed_order),
              "the 16 joints in the order of the 0x03 speeds frame"),
    ]
    for limb in LIMBS:
        rows.append(_spec(f"morphogear.slots.{limb}", morphogear.DEFAULT_SLOTS[limb],
                          f"firmware slot (0..3) of the {limb} limb", (0, 3)))
    for limb in LIMBS:
        for kind in LIMB_KINDS:
            rows.append(_spec(f"morphogear.calibration.{joint_name(limb, kind)}",
                              _default_mx_constant(limb, kind),
                              "servo-frame degrees c of the joint (value = c -/+ angle)", (0, 360)))
        rows.append(_spec(f"morphogear.calibration.{joint_name(limb, 'gripper')}",
                          morphogear.DEFAULT_AX_CONSTANT, "AX value c (value = c + angle)",
                          (0, 300)))
    rows += [
        _spec("ticks.heartbeat_period", 0.1,
              "heartbeat when nothing else was sent for this long (s)", (0.01, 10.0)),
        _spec("ticks.watchdog_hold", 0.3,
              "firmware holds position after this much host silence (s)", (0.01, 60.0)),
        _spec("ticks.watchdog_torque_off", 2.0,
              "firmware turns torque off after this much silence (s)", (0.01, 65.0)),
    ]
    models = load_models()
    for index, name in enumerate(JOINT_NAMES):
        model = models[KIND_MODELS[split_joint_name(name)[1]]]
        rows += [
            _spec(f"ticks.{name}.servo_id", index + 1,
                  "Dynamixel id (1..16, bit id-1 of a goal mask)", (1, 16)),
            _spec(f"ticks.{name}.model", model.name, f"servo model ({', '.join(models)})"),
            _spec(f"ticks.{name}.zero_tick", model.centre, "tick at joint angle 0", (0, 4095)),
            _spec(f"ticks.{name}.direction", 1, "1 or -1: sign of joint angle vs. tick", (-1, 1)),
        ]
    return rows


#: Every bridge parameter: the node declares them, config/bridge.yaml holds the same
#: values, BridgeConfig.from_params reads them.
PARAMETERS: tuple[ParamSpec, ...] = tuple(_table())


def default_params() -> dict[str, Any]:
    return defaults(PARAMETERS)


@dataclass
class BridgeConfig:
    """Everything the core needs; build it with :meth:`from_params`."""

    params: dict[str, Any]
    limits: JointLimits
    morphogear: morphogear.MorphogearCalibration
    ticks: TicksCalibration

    @classmethod
    def from_params(cls, params: Mapping[str, Any] | None = None) -> "BridgeConfig":
        """From flat parameters (``load_node_params("bridge.yaml", "serial_bridge_node")``
        merged with robot.yaml's ``joint_limits.*``); missing keys take the defaults.
        ValueError names a bad value."""
        merged = default_params()
        merged.update(params or {})
        if merged["profile"] not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {merged['profile']!r}")
        for spec in PARAMETERS:
            value, bounds = merged[spec.name], spec.range
            if bounds is not None and not (isinstance(value, (int, float)) and
                                           bounds[0] <= value <= bounds[1]):
                raise ValueError(f"{spec.name} = {value!r} is outside [{bounds[0]}, {bounds[1]}]")
        limits = limits_from_params(merged)
        slots = {limb: int(merged[f"morphogear.slots.{limb}"]) for limb in LIMBS}
        inverse = {slot: limb for limb, slot in slots.items()}
        if len(inverse) != 4:
            raise ValueError(f"morphogear.slots must give each limb its own slot, got {slots}")
        cal = lambda name: int(merged[f"morphogear.calibration.{name}"])  # noqa: E731
        mg = morphogear.MorphogearCalibration(
            slots=slots,
            mx_constants=tuple(tuple(cal(joint_name(inverse[s], k)) for k in LIMB_KINDS)
                               for s in range(4)),
            ax_constants=tuple(cal(joint_name(inverse[s], "gripper")) for s in range(4)),
            speed_order=tuple(merged["morphogear.speed_order"] or ()))
        if merged["ticks.watchdog_hold"] > merged["ticks.watchdog_torque_off"]:
            raise ValueError("ticks.watchdog_hold must not exceed ticks.watchdog_torque_off")
        return cls(params=merged, limits=limits, morphogear=mg,
                   ticks=TicksCalibration.from_params(merged, limits))

    def __getitem__(self, name: str) -> Any:
        return self.params[name]


#: A Dynamixel Protocol 1.0 load of this magnitude is the servo's maximum torque (the
#: register's unit is about 0.1 % of it; bit 10, the direction, is the sign here).
LOAD_FULL_SCALE = 1023


@dataclass(frozen=True)
class JointReading:
    """What the firmware said about the joints, in the order of JOINT_NAMES (joints it
    never reported are left out). ``velocity`` (rad/s) and ``load`` (signed fraction of
    the servo's maximum torque, in the joint's direction) are empty when the profile
    reports none for any joint, and NaN for a joint without a value yet: the convention
    of sensor_msgs/JointState (arrays as long as ``names`` or empty)."""

    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    load: tuple[float, ...]


@dataclass
class BridgeStats:
    """The counters of morphoarms_msgs/BridgeStatus, plus what the firmware reports."""

    frames_sent: int = 0
    frames_acknowledged: int = 0
    replies_missing: int = 0
    #: Answers that came after ``reply_timeout``: the firmware was slow, not gone.
    replies_late: int = 0
    checksum_errors: int = 0
    bytes_discarded: int = 0
    reconnects: int = 0
    goals_rejected: int = 0
    last_round_trip: float = -1.0
    #: ticks only: frames the firmware said it refused, its own count of bad frames
    #: received (latest value), and the latest servo error bytes that were non-zero.
    firmware_rejected: int = 0
    firmware_rx_errors: int = 0
    servo_errors: dict[int, int] = field(default_factory=dict)
    #: ticks only: times the firmware watchdog had turned torque off (start-up replayed).
    watchdog_trips: int = 0
    #: morphogear only: loads beyond the register's range (+-1023), reported as unknown.
    loads_out_of_range: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass
class _Sent:
    t: float
    cmd: int
    goals: dict[str, float] | None = None


class BridgeCore:
    """Host side of the link for one profile; see the module docstring."""

    def __init__(self, profile_name: str, config: BridgeConfig):
        if profile_name not in PROFILES:
            raise ValueError(f"profile must be one of {PROFILES}, got {profile_name!r}")
        self.profile = profile_name
        self.config = config
        self.limits = config.limits
        self.stats = BridgeStats()
        self.joint_positions: dict[str, float] = {}
        #: ticks: rad/s between the two latest STATUS replies (their arrival times).
        self.joint_velocities: dict[str, float] = {}
        #: morphogear: the upper arms' loads, signed fraction of the maximum torque.
        self.joint_loads: dict[str, float] = {}
        self._position_time: float | None = None
        #: (command byte, time sent, time acknowledged) of the latest acknowledged frames.
        self.recent_acks: deque[tuple[int, float, float]] = deque(maxlen=256)
        #: Increments whenever joint_positions / joint_velocities / joint_loads change.
        self.joint_state_version = 0
        self.firmware_flags = 0
        self.started = False
        self.startups = 0
        self._goals: dict[str, float] = {}
        #: The servo value (morphogear degrees or ticks) of each goal in ``_goals``,
        #: computed once when the goal was validated.
        self._values: dict[str, int] = {}
        self._sent_goals: dict[str, float] = {}
        self._dirty = False
        self._last_goal_t = -math.inf
        self._last_send_t = -math.inf
        self._last_poll_t = -math.inf
        self._schedule: deque[tuple[float, bytes, int]] = deque()
        self._commands: deque[tuple[bytes, int]] = deque()
        self._outstanding: "OrderedDict[int, _Sent]" = OrderedDict()
        self._fifo: deque[_Sent] = deque()
        self._unanswered_since: float | None = None
        self._awaiting_torque_on = False
        self._seq = 0
        self._new_decoder()

    # -- inputs -------------------------------------------------------------------------
    def startup(self, t: float) -> list[bytes]:
        """Begin the start-up sequence (call on every connect). Forgets frames in flight,
        keeps the goals and replays the latest once start-up is done. Returns the frames
        due at ``t``; later ones come from :meth:`due_frames`."""
        if self.startups:
            self.stats.reconnects += 1
        self.startups += 1
        self._begin_startup(t)
        return self.due_frames(t)

    def request_reboot(self, t: float) -> None:
        """Reboot the firmware: the start-up sequence again (goals replayed afterwards);
        for ``ticks`` a REBOOT frame comes first (``morphogear``'s start-up begins with one)."""
        self._begin_startup(t, reboot=self.profile == "ticks")

    def request_torque(self, enable: bool, t: float) -> None:
        """Queue a torque on/off frame (replacing one still queued: the latest request
        wins). ValueError for ``morphogear`` off: that firmware has no torque-off command."""
        self._commands = deque(c for c in self._commands
                               if c[1] not in (morphogear.TORQUE_ENABLE, ticks.TORQUE))
        if self.profile == "morphogear":
            if not enable:
                raise ValueError("the morphogear firmware has no torque-off command "
                                 "(0x05 only enables torque)")
            self._commands.append((morphogear.encode_frame(morphogear.TORQUE_ENABLE),
                                   morphogear.TORQUE_ENABLE))
        else:
            self._commands.append((ticks.encode_torque(enable, self._next_seq()), ticks.TORQUE))

    def set_goals(self, goals: Mapping[str, float], t: float) -> None:
        """Validate and merge goals; the latest wins. LimitError (counted in
        ``stats.goals_rejected``) if any joint is unknown, not finite, outside its limits or
        its servo's range: then none of the message is kept."""
        try:
            values = self._servo_values(goals)
        except LimitError:
            self.stats.goals_rejected += 1
            raise
        self._goals.update(zip(goals, map(float, goals.values())))
        self._values.update(values)
        self._dirty = True

    def validate(self, goals: Mapping[str, float]) -> None:
        """LimitError unless every goal is encodable within limits; changes nothing."""
        self._servo_values(goals)

    def _servo_values(self, goals: Mapping[str, float]) -> dict[str, int]:
        """{joint: servo value} for the goals that differ from the goals held: those are
        all checked against the limits first, then converted (LimitError if a value is
        outside its servo's range). A float goal equal to the one held for its joint was
        validated and converted when it was set (``_values``)."""
        held = self._goals
        fresh = {name: angle for name, angle in goals.items()
                 if type(angle) is not float or held.get(name) != angle}
        if not fresh:
            return {}
        self.limits.check_all(fresh)
        if self.profile == "morphogear":
            return self.config.morphogear.servo_values_within_limits(fresh)
        joints = self.config.ticks.joints
        return {name: joints[name].to_ticks(angle) for name, angle in fresh.items()}

    def on_reply_bytes(self, data: bytes, t: float) -> list[Frame]:
        """Feed bytes read from the port; returns the valid frames and accounts for them."""
        frames = self._decoder.feed(data)
        counts = self._decoder.counts
        self.stats.checksum_errors = self._base_checksum + counts.checksum_errors
        self.stats.bytes_discarded = self._base_discarded + counts.bytes_discarded
        for frame in frames:
            if self.profile == "morphogear":
                self._on_morphogear_reply(frame, t)
            elif frame.cmd == ticks.STATUS:
                self._on_status(frame, t)
        return frames

    # -- outputs ------------------------------------------------------------------------
    def due_frames(self, t: float) -> list[bytes]:
        """Frames to write now, in order: start-up, queued commands, the latest goal (at most
        ``write_rate`` per second, only when it changed), then a heartbeat or torque poll."""
        self._expire(t)
        out: list[bytes] = []
        while self._schedule and self._schedule[0][0] <= t:
            _, frame, cmd = self._schedule.popleft()
            self._record(frame, cmd, t)
            out.append(frame)
        if self._schedule:
            return out
        self.started = True
        while self._commands:
            frame, cmd = self._commands.popleft()
            self._record(frame, cmd, t)
            out.append(frame)
        if self._dirty and t - self._last_goal_t >= 1.0 / self.config["write_rate"] - RATE_SLACK_S:
            goal_frames = self._goal_frames()
            if goal_frames:
                self._last_goal_t = t
                for frame, cmd, goals in goal_frames:
                    self._record(frame, cmd, t, goals)
                    out.append(frame)
        out += self._keepalive(t)
        return out

    def step(self, t: float, reply: bytes = b"") -> bytes:
        """One turn of the link at ``t`` (the node's I/O thread or sim-time timer, and the
        core replay, all call this): the bytes read since the last turn in, the bytes to
        write now out (:meth:`due_frames`, back to back)."""
        if reply:
            self.on_reply_bytes(reply, t)
        return b"".join(self.due_frames(t))

    def silent_for(self, t: float) -> float:
        """Seconds the firmware has said nothing while frames wait for its answer: since
        its latest reply, or since the first frame sent after a quiet spell (0 if all
        answered). A late reply is a reply: the firmware is slow, not gone."""
        return 0.0 if self._unanswered_since is None else t - self._unanswered_since

    @property
    def pending_replies(self) -> int:
        """Frames sent and neither answered nor yet counted missing."""
        return len(self._fifo) + len(self._outstanding)

    @property
    def goals(self) -> dict[str, float]:
        return dict(self._goals)

    def joint_reading(self) -> JointReading:
        """The joints as last reported (see :class:`JointReading`): ``ticks`` has present
        positions and velocities from consecutive ones, no load; ``morphogear`` has the
        acknowledged goals, no velocity (goals are not measurements), the upper arms' loads
        (NaN for the other joints until a torque reply came)."""
        positions = self.joint_positions
        names = tuple(n for n in JOINT_NAMES if n in positions)
        nan = math.nan
        velocity = tuple(self.joint_velocities.get(n, nan) for n in names) \
            if self.profile == "ticks" else ()
        load = tuple(self.joint_loads.get(n, nan) for n in names) if self.joint_loads else ()
        return JointReading(names, tuple(positions[n] for n in names), velocity, load)

    # -- internals ----------------------------------------------------------------------
    def _new_decoder(self) -> None:
        self._base_checksum = self.stats.checksum_errors
        self._base_discarded = self.stats.bytes_discarded
        self._decoder = morphogear.Decoder() if self.profile == "morphogear" else ticks.Decoder()

    def _begin_startup(self, t: float, reboot: bool = False) -> None:
        self._new_decoder()
        self._outstanding.clear()
        self._fifo.clear()
        self._unanswered_since = None
        self._schedule.clear()
        self.started = False
        self._dirty = bool(self._goals)
        self._sent_goals = {}
        self._last_goal_t = -math.inf
        self._last_poll_t = t
        if self.profile == "morphogear":
            mg = self.config.morphogear
            steps = morphogear.startup_frames(mg, int(self.config["mx_speed"]),
                                              int(self.config["ax_speed"]))
            delay = self.config["morphogear.startup_delay"]
            for index, (_, frame) in enumerate(steps):
                self._schedule.append((t + index * delay, frame, frame[3]))
        else:
            if reboot:
                self._schedule.append((t, ticks.encode_reboot(self._next_seq()), ticks.REBOOT))
            for frame, cmd in self._ticks_startup():
                self._schedule.append((t, frame, cmd))
        self._awaiting_torque_on = self.profile == "ticks"

    def _ticks_startup(self) -> list[tuple[bytes, int]]:
        cal = self.config.ticks
        speeds = {c.servo_id: int(self.config["ax_speed"] if c.model.name.startswith("AX")
                                  else self.config["mx_speed"]) for c in cal.joints.values()}
        return [(ticks.encode_watchdog(self.config["ticks.watchdog_hold"],
                                       self.config["ticks.watchdog_torque_off"],
                                       self._next_seq()), ticks.WATCHDOG),
                (ticks.encode_speeds(speeds, self._next_seq()), ticks.SPEEDS),
                (ticks.encode_torque(True, self._next_seq()), ticks.TORQUE)]

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq = (self._seq + 1) & 0xFF
        return seq

    def _goal_frames(self) -> list[tuple[bytes, int, dict[str, float]]]:
        sent = self._sent_goals
        changed = {n: a for n, a in self._goals.items() if sent.get(n) != a}
        self._dirty = False
        if not changed:
            return []
        frames = []
        values = self._values  # validated and converted by set_goals
        if self.profile == "ticks":
            calibration = self.config.ticks.joints
            goal = ticks.encode_goal({calibration[n].servo_id: values[n] for n in changed},
                                     self._next_seq())
            frames.append((goal, ticks.GOAL, changed))
        else:
            mg = self.config.morphogear
            for joints, encode, cmd in ((mg.mx_joints, morphogear.encode_mx, morphogear.SET_MX),
                                        (mg.ax_joints, morphogear.encode_ax, morphogear.SET_AX)):
                if (not changed.keys().isdisjoint(joints)
                        and all(map(self._goals.__contains__, joints))):
                    part = {n: self._goals[n] for n in joints}
                    frames.append((encode([values[n] for n in joints]), cmd, part))
        for _, _, part in frames:
            self._sent_goals.update(part)
        return frames

    def _keepalive(self, t: float) -> list[bytes]:
        if self.profile == "ticks":
            if t - self._last_send_t >= self.config["ticks.heartbeat_period"]:
                frame = ticks.encode_heartbeat(self._next_seq())
                self._record(frame, ticks.HEARTBEAT, t)
                return [frame]
            return []
        period = self.config.params["morphogear.torque_poll_period"]
        if period > 0 and t - self._last_poll_t >= period:
            self._last_poll_t = t
            frame = morphogear.encode_frame(morphogear.READ_TORQUES)
            self._record(frame, morphogear.READ_TORQUES, t)
            return [frame]
        return []

    def _record(self, frame: bytes, cmd: int, t: float, goals: dict[str, float] | None = None):
        self.stats.frames_sent += 1
        self._last_send_t = t
        sent = _Sent(t, cmd, goals)
        if self.profile == "ticks":
            self._outstanding[frame[3]] = sent
            self._outstanding.move_to_end(frame[3])
        else:
            self._fifo.append(sent)
        if self._unanswered_since is None:
            self._unanswered_since = t

    def _expire(self, t: float) -> None:
        # An overdue frame may still be answered (a loaded host reads late), so it is kept
        # for pairing until LATE_REPLY_FACTOR reply timeouts have passed.
        timeout = LATE_REPLY_FACTOR * self.config.params["reply_timeout"]
        fifo = self._fifo
        while fifo and t - fifo[0].t > timeout:
            fifo.popleft()
            self.stats.replies_missing += 1
        if not self._outstanding:  # morphogear pairs through the fifo
            return
        for seq in [s for s, sent in self._outstanding.items() if t - sent.t > timeout]:
            del self._outstanding[seq]
            self.stats.replies_missing += 1

    def _acknowledged(self, sent: _Sent, t: float) -> None:
        self.stats.frames_acknowledged += 1
        self.stats.last_round_trip = t - sent.t
        if t - sent.t > self.config.params["reply_timeout"]:
            self.stats.replies_late += 1
        self.recent_acks.append((sent.cmd, sent.t, t))
        self._heard_from_firmware(t)

    def _heard_from_firmware(self, t: float) -> None:
        self._unanswered_since = t if (self._fifo or self._outstanding) else None

    def _on_morphogear_reply(self, frame: Frame, t: float) -> None:
        fifo = self._fifo
        if not fifo:
            self._heard_from_firmware(t)
            return
        # The host of today does not check CMD; we pair with the oldest frame of that
        # command (frames before it count as missing), else with the oldest frame.
        match = 0 if fifo[0].cmd == frame.cmd else \
            next((i for i, s in enumerate(fifo) if s.cmd == frame.cmd), 0)
        for _ in range(match):
            fifo.popleft()
            self.stats.replies_missing += 1
        sent = fifo.popleft()
        self._acknowledged(sent, t)
        if sent.goals:
            self.joint_positions.update(sent.goals)
            self.joint_state_version += 1
        if frame.cmd == morphogear.READ_TORQUES and len(frame.data) == 32:
            for name, load in morphogear.upper_arm_loads(frame, self.config.morphogear).items():
                if abs(load) > LOAD_FULL_SCALE:
                    self.stats.loads_out_of_range += 1
                    self.joint_loads[name] = math.nan
                else:
                    # The upper arm's angle and its servo value grow together (value = c +
                    # angle), so a positive load pushes the joint positive.
                    self.joint_loads[name] = morphogear.upper_arm_sign() * load / LOAD_FULL_SCALE
            self.joint_state_version += 1

    def _on_status(self, frame: Frame, t: float) -> None:
        status = ticks.parse_status(frame)
        sent = self._outstanding.pop(status.ack_seq, None)
        if sent is None:
            self._heard_from_firmware(t)  # an answer to a frame already counted missing
            return
        # Replies come in order: frames sent before this one and still unanswered are lost.
        for seq in [s for s, other in self._outstanding.items() if other.t < sent.t]:
            del self._outstanding[seq]
            self.stats.replies_missing += 1
        self._acknowledged(sent, t)
        if sent.cmd == ticks.TORQUE:
            self._awaiting_torque_on = False
        elif status.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF and not self._awaiting_torque_on:
            # The firmware's watchdog turned torque off while we were silent: start again.
            self.stats.watchdog_trips += 1
            self._begin_startup(t)
        if status.flags & ticks.FLAG_REJECTED:
            self.stats.firmware_rejected += 1
        self.firmware_flags = status.flags
        self.stats.firmware_rx_errors = status.rx_errors
        self.stats.servo_errors = {i + 1: e for i, e in enumerate(status.errors) if e}
        by_id = self.config.ticks.by_id
        previous, dt = self.joint_positions, None
        if self._position_time is not None and t > self._position_time:
            dt = t - self._position_time
        positions = {}
        for index, tick in enumerate(status.present):
            calibration = by_id[index + 1]
            positions[calibration.joint] = angle = calibration.to_angle(tick)
            if dt is not None and calibration.joint in previous:
                self.joint_velocities[calibration.joint] = (angle - previous[calibration.joint]) / dt
        self.joint_positions = positions
        self._position_time = t
        self.joint_state_version += 1
