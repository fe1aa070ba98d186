"""A faithful STM32 simulator: the firmware side of both profiles.

:class:`Stm32Sim` is a pure state machine (time passed in): it decodes host frames,
answers as the firmware does, moves 16 servos towards their goals at their configured
speed, runs the ``ticks`` watchdog, and injects faults (drop, corrupt or delay replies,
go silent). :class:`PtySimulator` serves it on a real pty pair, optionally behind a stable
symlink, and can make the device disappear and come back (a USB unplug and replug).
"""
from __future__ import annotations

import math
import os
import random
import select
import stat
import struct
import sys
import threading
import time
import tty
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

from firmware_bridge import morphogear, ticks
from firmware_bridge.codec import Frame
from firmware_bridge.joints import JOINT_NAMES, LIMB_KINDS, split_joint_name
from firmware_bridge.servo import KIND_MODELS, ServoModel, load_models

#: Dynamixel error byte bit for an out-of-range goal ("angle limit error").
ANGLE_LIMIT_ERROR = 0x02


@dataclass
class SimFaults:
    """Fault injection: probabilities per reply, a delay, silence."""

    drop: float = 0.0
    corrupt: float = 0.0
    delay: float = 0.0
    silent: bool = False


@dataclass
class SimCounts:
    received: int = 0
    replies: int = 0
    dropped: int = 0
    corrupted: int = 0
    silenced: int = 0
    rx_errors: int = 0


@dataclass
class SimConfig:
    #: Speed of a servo whose Moving Speed is 0 ("maximum"), degrees per second.
    max_speed_deg_s: float = 300.0
    #: Speed scale for every servo (tests and benchmarks use large values).
    speed_scale: float = 1.0
    #: Dynamixel Protocol 1.0 load (0..1023, bit 10 direction) per degree of error.
    load_per_degree: float = 8.0


def _morphogear_models() -> list[ServoModel]:
    models = load_models()
    mx = [models[KIND_MODELS[k]] for _ in range(4) for k in LIMB_KINDS]
    return mx + [models[KIND_MODELS["gripper"]]] * 4


def _ticks_models() -> list[ServoModel]:
    models = load_models()
    return [models[KIND_MODELS[split_joint_name(n)[1]]] for n in JOINT_NAMES]


class ServoPhysics(Protocol):
    """Physical servos behind the firmware (the physics twin). ``drive`` receives, up to
    time ``t``, the positions the servos' own motion profiles command (the applied goals
    moved at each servo's Moving Speed, in the profile's servo units) and whether torque
    is on; ``present`` gives the positions the servos actually reached."""

    def drive(self, t: float, setpoints: Sequence[float], torque_on: bool) -> None: ...

    def present(self) -> Sequence[float]: ...


class Stm32Sim:
    """The firmware. Positions are in the profile's servo units: whole degrees (servo
    frame) for ``morphogear`` (index 0..11 the MX in slot order, 12..15 the AX), ticks for
    ``ticks`` (index = servo id - 1)."""

    def __init__(self, profile: str, config: SimConfig | None = None,
                 faults: SimFaults | None = None, seed: int = 0,
                 models: list[ServoModel] | None = None, physics: ServoPhysics | None = None,
                 log_frames: bool = False):
        if profile not in ("morphogear", "ticks"):
            raise ValueError(f"unknown profile {profile!r}")
        self.profile = profile
        self.config = config or SimConfig()
        self.faults = faults or SimFaults()
        self.counts = SimCounts()
        self.models = models or (_morphogear_models() if profile == "morphogear" else _ticks_models())
        if profile == "morphogear":
            start = [180.0] * 12 + [150.0] * 4
        else:
            start = [float(m.centre) for m in self.models]
        self.positions: list[float] = start
        self.goals: list[float] = list(start)
        self.speeds: list[int] = [0] * 16
        self.torque_on = False
        self.reboots = 0
        #: Every frame received, only with ``log_frames`` (tests); otherwise None, so a
        #: long session does not grow the simulator (counts has the number).
        self.received: list[Frame] | None = [] if log_frames else None
        self.watchdog_hold = math.inf
        self.watchdog_torque_off = math.inf
        self.flags = 0
        self._decoder = morphogear.Decoder() if profile == "morphogear" else ticks.Decoder()
        self._out: list[tuple[float, bytes]] = []
        self._last_rx = None
        self._last_step = None
        self._random = random.Random(seed)
        self._rates_cache: tuple[tuple, list[tuple[float, float]]] | None = None
        #: With physics, ``positions`` is the servos' motion profile (their setpoints) and
        #: the present positions come from the physics; it starts where the physics stands.
        self.physics = physics
        if physics is not None:
            self.positions = [float(p) for p in physics.present()]
            self.goals = list(self.positions)

    # -- the wire -----------------------------------------------------------------------
    def receive(self, data: bytes, t: float) -> list[Frame]:
        """Bytes from the host: decode, act, queue the replies. Returns the frames."""
        self.step(t)
        frames = self._decoder.feed(data)
        self.counts.rx_errors = self._decoder.counts.checksum_errors
        for frame in frames:
            self.counts.received += 1
            if self.received is not None:
                self.received.append(frame)
            self._last_rx = t
            reply = self._handle_morphogear(frame) if self.profile == "morphogear" \
                else self._handle_ticks(frame)
            if reply is not None:
                self._queue(reply, t)
        return frames

    def output(self, t: float) -> bytes:
        """Reply bytes due by ``t`` (delayed replies wait their turn)."""
        self.step(t)
        if not self._out:
            return b""
        due = [b for when, b in self._out if when <= t]
        self._out = [(when, b) for when, b in self._out if when > t]
        return b"".join(due)

    def _queue(self, reply: bytes, t: float) -> None:
        faults = self.faults
        if faults.silent:
            self.counts.silenced += 1
            return
        if faults.drop and self._random.random() < faults.drop:
            self.counts.dropped += 1
            return
        if faults.corrupt and self._random.random() < faults.corrupt:
            corrupted = bytearray(reply)
            # Flip a bit in the checksum / CRC or payload, never in the sync header.
            index = self._random.randrange(2, len(corrupted))
            corrupted[index] ^= 1 << self._random.randrange(8)
            reply = bytes(corrupted)
            self.counts.corrupted += 1
        self.counts.replies += 1
        self._out.append((t + faults.delay, reply))

    # -- servos -------------------------------------------------------------------------
    def step(self, t: float) -> None:
        """Move the servos towards their goals up to ``t``; run the watchdog."""
        if self._last_step is None:
            self._last_step = t
        dt = max(0.0, t - self._last_step)
        self._last_step = t
        self._watchdog(t)
        if self.torque_on and dt > 0.0:
            self._profile(dt)
        if self.physics is not None:
            self.physics.drive(t, self.positions, self.torque_on)

    def _profile(self, dt: float) -> None:
        goals, positions = self.goals, self.positions
        if positions == goals:  # every servo at its goal (most turns): nothing moves
            return
        for i, (speed_deg, per_unit) in enumerate(self._rates()):
            step = speed_deg * dt / per_unit
            error = goals[i] - positions[i]
            positions[i] = goals[i] if abs(error) <= step else \
                positions[i] + math.copysign(step, error)

    def _rates(self) -> list[tuple[float, float]]:
        """Per servo (degrees per second, degrees per position unit), recomputed only when
        the speeds, the models or the speed configuration change."""
        key = (tuple(self.speeds), tuple(self.models), self.config.max_speed_deg_s,
               self.config.speed_scale)
        cached = self._rates_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        rates = []
        for i, model in enumerate(self.models):
            speed_deg = (self.speeds[i] * model.speed_unit_rpm * 6.0 if self.speeds[i]
                         else self.config.max_speed_deg_s) * self.config.speed_scale
            per_unit = 1.0 if self.profile == "morphogear" else math.degrees(model.rad_per_tick)
            rates.append((speed_deg, per_unit))
        self._rates_cache = (key, rates)
        return rates

    def present(self) -> list[int]:
        positions = self.physics.present() if self.physics is not None else self.positions
        return [int(round(p)) for p in positions]

    def _watchdog(self, t: float) -> None:
        if self.profile != "ticks" or self._last_rx is None:
            return
        silence = t - self._last_rx
        if silence >= self.watchdog_torque_off and self.torque_on:
            self.torque_on = False
            self.flags |= ticks.FLAG_WATCHDOG_TORQUE_OFF | ticks.FLAG_WATCHDOG_HOLD
        elif silence >= self.watchdog_hold and not self.flags & ticks.FLAG_WATCHDOG_HOLD:
            self.goals = list(self.positions)
            self.flags |= ticks.FLAG_WATCHDOG_HOLD

    # -- the firmware's answers -----------------------------------------------------------
    def _handle_morphogear(self, frame: Frame) -> bytes | None:
        if not frame.data and frame.cmd not in (morphogear.READ_TORQUES, morphogear.TORQUE_ENABLE,
                                                morphogear.REBOOT):
            return None  # an acknowledgement echoed back at us: not a request
        if frame.cmd == morphogear.SET_MX:
            self.goals[:12] = [float(v) for v in struct.unpack("<12H", frame.data)]
        elif frame.cmd == morphogear.SET_AX:
            self.goals[12:] = [float(v) for v in struct.unpack("<4H", frame.data)]
        elif frame.cmd == morphogear.SET_SPEEDS:
            self.speeds = list(struct.unpack("<16H", frame.data))
        elif frame.cmd == morphogear.TORQUE_ENABLE:
            self.torque_on = True
        elif frame.cmd == morphogear.REBOOT:
            self.torque_on = False
            self.reboots += 1
        elif frame.cmd == morphogear.READ_TORQUES:
            return morphogear.torque_reply(self._loads())
        return morphogear.reply_ack(frame.cmd)

    def _loads(self) -> list[int]:
        loads = []
        for goal, position in zip(self.goals, self.present()):
            load = max(-1023, min(1023, round((goal - position) * self.config.load_per_degree)))
            loads.append(load if self.torque_on else 0)
        return loads

    def _handle_ticks(self, frame: Frame) -> bytes | None:
        if frame.cmd == ticks.STATUS:
            return None
        errors = [0] * 16
        rejected = False
        if frame.cmd == ticks.GOAL:
            goals = ticks.goal_ticks(frame)
            bad = [i for i, v in goals.items() if not self.models[i - 1].in_range(v)]
            for i in bad:
                errors[i - 1] |= ANGLE_LIMIT_ERROR
            rejected = bool(bad)
            if not rejected and not self.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF:
                for i, v in goals.items():
                    self.goals[i - 1] = float(v)
        elif frame.cmd == ticks.SPEEDS:
            for i, v in ticks.speeds_of(frame).items():
                self.speeds[i - 1] = v
        elif frame.cmd == ticks.TORQUE:
            self.torque_on = bool(frame.data[0])
            if self.torque_on:
                self.flags = 0
                self.goals = list(self.positions)
        elif frame.cmd == ticks.REBOOT:
            self.torque_on = False
            self.reboots += 1
            self.flags = 0
        elif frame.cmd == ticks.WATCHDOG:
            hold_ms, off_ms = struct.unpack("<HH", frame.data)
            self.watchdog_hold, self.watchdog_torque_off = hold_ms / 1000, off_ms / 1000
        if self.flags & ticks.FLAG_WATCHDOG_HOLD and not self.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF:
            self.flags &= ~ticks.FLAG_WATCHDOG_HOLD  # the host is back: obey goals again
        flags = self.flags | (ticks.FLAG_TORQUE_ON if self.torque_on else 0) | (
            ticks.FLAG_REJECTED if rejected else 0)
        return ticks.encode_status(frame.seq or 0, flags, self.counts.rx_errors, self.present(),
                                   errors)


_LOOPBACK: dict[str, tuple["Stm32Sim", "Callable[[], float]"]] = {}


def serve_loopback(name: str, sim: "Stm32Sim", clock: "Callable[[], float]") -> str:
    """Serve ``sim`` in this process as the pyserial URL ``stm32sim://NAME`` (returned):
    bytes written reach it at once, stamped with ``clock()``. See protocol_stm32sim."""
    import serial

    if "firmware_bridge" not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append("firmware_bridge")
    _LOOPBACK[name] = (sim, clock)
    return f"stm32sim://{name}"


def stop_loopback(name: str) -> None:
    _LOOPBACK.pop(name, None)


def loopback_endpoint(name: str):
    return _LOOPBACK.get(name)


@dataclass
class _Pty:
    master: int
    slave: int
    path: str


#: Where a simulator on a pty appends one line per frame it receives: the monotonic time
#: it read the frame (CLOCK_MONOTONIC, the same in every process) and its command byte.
#: For latency measurements across processes (benchmarks/bench_latency.py); unset: none.
FRAME_LOG_ENV = "MORPHOARMS_SIM_FRAME_LOG"


def _open_frame_log(path: str):
    """The frame log, appended to (never through a symlink, only a regular file); OSError
    naming the path and where it came from."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        raise OSError(f"the frame log {path} (${FRAME_LOG_ENV}) cannot be opened: "
                      f"{exc.strerror}") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OSError(f"the frame log {path} (${FRAME_LOG_ENV}) is not a regular file")
    return os.fdopen(fd, "a", buffering=1)


class PtySimulator:
    """Serve a :class:`Stm32Sim` on a pty pair; ``path`` is what the bridge opens (the
    symlink when ``link`` is given). ``vanish(seconds)`` closes the pair and opens a new
    one afterwards, as an unplugged and replugged USB adapter does. ``frame_log`` (default
    $MORPHOARMS_SIM_FRAME_LOG): a file to append each received frame's time and command to."""

    def __init__(self, sim: Stm32Sim, link: str | None = None, clock=time.monotonic,
                 replace_link: bool = False, frame_log: str | None = None):
        self.sim = sim
        frame_log = frame_log if frame_log is not None else os.environ.get(FRAME_LOG_ENV, "")
        self._frame_log = _open_frame_log(frame_log) if frame_log else None
        self.link = link
        # Only a symlink found at ``link`` on start may be replaced, and only if asked;
        # afterwards only the symlink this simulator made (never someone else's path).
        self._replace_link = replace_link
        self._link_target: str | None = None
        self.clock = clock
        self.lock = threading.Lock()
        self.vanished = 0
        self._pty: _Pty | None = None
        self._back_at: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        from morphoarms_ros.thread_faults import ThreadFaults

        #: unexpected exceptions of the simulator's turns (it goes on answering)
        self.faults = ThreadFaults("stm32-sim", lambda text: print(text, file=sys.stderr,
                                                                   flush=True))
        self._open()

    @property
    def path(self) -> str:
        return self.link or (self._pty.path if self._pty else "")

    @property
    def device(self) -> str | None:
        return self._pty.path if self._pty else None

    def _open(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._pty = _Pty(master, slave, os.ttyname(slave))
        if self.link:
            try:
                self._place_link()
            except OSError:
                self._close()
                raise

    def _owns_link(self) -> bool:
        return (os.path.islink(self.link) and self._link_target is not None
                and os.readlink(self.link) == self._link_target)

    def _place_link(self) -> None:
        if os.path.lexists(self.link) and not self._owns_link():
            if not (self._replace_link and os.path.islink(self.link)):
                raise FileExistsError(f"{self.link} exists already and this simulator did not "
                                      "make it; choose another --link path")
        temporary = f"{self.link}.{os.getpid()}.tmp"
        os.symlink(self._pty.path, temporary)  # fails rather than reuse an existing name
        os.replace(temporary, self.link)
        self._link_target = self._pty.path
        self._replace_link = False

    def _close(self) -> None:
        if self._pty is None:
            return
        if self.link and self._owns_link():
            os.unlink(self.link)
        for fd in (self._pty.master, self._pty.slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._pty = None

    def vanish(self, seconds: float) -> None:
        """The device disappears now and comes back after ``seconds``."""
        with self.lock:
            self._close()
            self.vanished += 1
            self._back_at = self.clock() + seconds

    def poll(self, timeout: float = 0.002) -> None:
        """One turn of the loop: read the host's bytes, answer, bring the device back."""
        with self.lock:
            if self._pty is None:
                if self._back_at is not None and self.clock() >= self._back_at:
                    self._open()
                    self._back_at = None
                pty = None
            else:
                pty = self._pty
        if pty is None:
            time.sleep(timeout)
            return
        try:
            readable, _, _ = select.select([pty.master], [], [], timeout)
        except (OSError, ValueError):
            return
        with self.lock:
            if self._pty is not pty:
                return
            now = self.clock()
            if readable:
                try:
                    data = os.read(pty.master, 4096)
                except (BlockingIOError, OSError):
                    data = b""
                if data:
                    read_at = time.monotonic()  # before the twin's physics catches up
                    frames = self.sim.receive(data, now)
                    if self._frame_log is not None:
                        self._frame_log.write("".join(f"{read_at:.6f} {frame.cmd}\n"
                                                      for frame in frames))
            out = self.sim.output(now)
            if out:
                try:
                    os.write(pty.master, out)
                except OSError:
                    pass

    def start(self) -> "PtySimulator":
        self._thread = threading.Thread(target=self._run, name="stm32-sim", daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        """Every turn is guarded: bytes the simulator did not expect are counted
        (``self.faults``) and it goes on answering; a simulator that keeps failing ends its
        process with status 70 (morphoarms_ros.thread_faults)."""
        while not self._stop.is_set():
            before = self.faults.count
            self.faults.guard("stm32-sim", self.poll)
            if self.faults.count != before:
                self._stop.wait(0.001)   # a failing turn: do not spin while it is counted

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        with self.lock:
            self._close()
            if self._frame_log is not None:
                self._frame_log.close()
                self._frame_log = None

    def __enter__(self) -> "PtySimulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
