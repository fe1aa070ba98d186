"""Everything the station page shows, as one snapshot (pure, no rclpy).

The node converts each message to plain values and calls an ``on_*`` method with the time
it arrived (seconds, monotonic); :meth:`StationState.snapshot` is what the page receives.
Hold progress is not in HandState, so it is measured here: the time since ``firing``
became true, over ``hold_time``.
"""
from __future__ import annotations

import collections
import math
import threading
from dataclasses import dataclass, field
from typing import Sequence

from morphoarms_ros.gestures import HANDS, Bindings, GestureConfig
from morphoarms_ros.vocabulary import Mode

#: A source that has been silent this long gives way to the fallback (joint_commands for
#: joint_states, the kinematic /body_pose for the twin's).
FRESH_FOR = 1.0
#: A panel whose source has been silent this long is shown stale (grey, with its age):
#: /bridge_status and /gait_status come at 1 Hz and on change, /hand/*/state at 20 Hz.
STALE_AFTER = {"link": 3.0, "gait": 3.0, "hands": 1.0}
#: Profiles whose firmware can turn torque off (morphogear's has no such command).
TORQUE_OFF_PROFILES = ("ticks",)
LINK_STATES = ("disconnected", "connecting", "connected", "stale")
UPPER_ARMS = tuple(f"{limb}_upper_arm" for limb in ("front", "right", "back", "left"))


def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def json_safe(value):
    """``value`` with every non-finite float replaced by None: JSON has no NaN or inf, and a
    page that cannot parse one event would freeze (a NaN effort, a bad round trip)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def binding_sheet(bindings: Bindings, mirror: bool) -> dict[str, dict[str, list]]:
    """Per mode and hand, the bound commands placed as the operator sees them: ``screen`` is
    (right, towards the robot, up) on the operator's side of the table, so with ``mirror``
    a ``+y`` binding (reached by moving the hand to the operator's right) is drawn on the right."""
    sheet: dict[str, dict[str, list]] = {}
    for mode in (Mode.LOCOMOTION, Mode.MANIPULATION):
        sheet[mode.label] = {}
        for hand in HANDS:
            entries = []
            for direction, command in bindings.table.get((mode, hand), {}).items():
                sign = 1.0 if direction[0] == "+" else -1.0
                axis = direction[1]
                # Operator frame: +y is the operator's left; screen x is the operator's right.
                right = {"x": 0.0, "y": -sign, "z": 0.0}[axis] * (-1.0 if mirror else 1.0)
                forward = sign if axis == "x" else 0.0
                up = sign if axis == "z" else 0.0
                entries.append({"direction": direction, "command": command,
                                "screen": [right, forward, up]})
            sheet[mode.label][hand] = entries
    return sheet


@dataclass
class HandView:
    calibrated: bool = False
    armed: bool = False
    firing: bool = False
    lost: bool = True
    displacement: tuple[float, float, float] = (0.0, 0.0, 0.0)
    candidate: str = ""
    firing_since: float | None = None
    received: float | None = None


@dataclass
class StationState:
    """The latest of every input; thread-safe (ROS callbacks write, HTTP threads read)."""
    gestures: GestureConfig
    history_length: int = 12
    version: int = 0
    #: Bumped when what /api/model serves changes (the gesture node's live parameters), so
    #: the page fetches it again.
    model_version: int = 0
    _lock: threading.Condition = field(default_factory=threading.Condition, repr=False)

    def __post_init__(self) -> None:
        self.joints: dict[str, float] = {}
        self.joints_stamp = 0.0
        self.joints_source = ""
        self._joints_received: dict[str, float] = {}
        self.loads: dict[str, float] = {}
        self.body: dict[str, dict] = {}
        self.ball: dict | None = None
        self.hands = {hand: HandView() for hand in HANDS}
        self.gait: dict | None = None
        self.decisions: collections.deque = collections.deque(maxlen=self.history_length)
        self.recognised: collections.deque = collections.deque(maxlen=self.history_length)
        self.link: dict | None = None
        self._link_counts: tuple[float, int] | None = None
        self.frames_per_s = 0.0
        self.recognised_count = 0
        #: Joint messages not drawn because they were malformed or not finite.
        self.joints_refused = 0
        #: Bumped by what the operator waits for (a recognised command, a gait decision): the
        #: stream sends those at once instead of coalescing them with the 50 Hz joints.
        self.urgent = 0
        self.link_changes = 0
        self.gait_received: float | None = None
        #: Gestures made while the gait switches modes (nothing fires then), by hand.
        self.ignored: collections.deque = collections.deque(maxlen=self.history_length)
        self.ignored_count = 0
        self._beyond = {hand: False for hand in HANDS}
        #: The servos' torque as far as the station knows: the bridge's start-up sequence
        #: turns it on at every (re)connect; the station's own requests change it.
        self.torque: dict = {"state": "unknown", "why": "no link yet"}
        self._torque_connects = None
        #: gait_node's gait-type parameter: {"parameter", "choices", "value"} once known.
        self.gait_types: dict = {}

    # -- writers ------------------------------------------------------------------
    def _changed(self) -> None:
        self.version += 1
        self._lock.notify_all()

    def set_gestures(self, config: GestureConfig) -> bool:
        """The gesture node's parameters changed at run time; returns whether they differ."""
        with self._lock:
            if config == self.gestures and config.bindings == self.gestures.bindings:
                return False
            self.gestures = config
            self.model_version += 1
            self._changed()
            return True

    def on_joints(self, source: str, names: Sequence[str], positions: Sequence[float],
                  efforts: Sequence[float], stamp: float, now: float) -> bool:
        """``source`` is ``joint_states`` or ``joint_commands``; commands are shown only
        while no joint states arrive (no bridge). Returns whether the view changed."""
        with self._lock:
            self._joints_received[source] = now
            if source == "joint_commands" and now - self._joints_received.get(
                    "joint_states", -math.inf) < FRESH_FOR:
                return False
            if len(positions) != len(names) or not all(map(math.isfinite, positions)):
                self.joints_refused += 1
                return False
            self.joints = dict(zip(names, positions))
            self.joints_stamp = stamp
            self.joints_source = source
            if source == "joint_states" and len(efforts) == len(names):
                self.loads = {n: e for n, e in zip(names, efforts) if n in UPPER_ARMS}
            self._changed()
            return True

    def on_body_pose(self, source: str, position: Sequence[float], yaw: float, now: float) -> bool:
        """A pose that is not finite is not drawn; returns whether it was taken."""
        if not all(map(math.isfinite, (*position, yaw))):
            return False
        with self._lock:
            self.body[source] = {"position": list(position), "yaw": yaw, "received": now}
            self._changed()
            return True

    def on_ball(self, position: Sequence[float], now: float) -> bool:
        if not all(map(math.isfinite, position)):
            return False
        with self._lock:
            self.ball = {"position": list(position), "received": now}
            self._changed()
            return True

    def on_hand(self, hand: str, calibrated: bool, armed: bool, firing: bool, lost: bool,
                displacement: Sequence[float], candidate: str, now: float) -> None:
        with self._lock:
            view = self.hands[hand]
            if firing and not view.firing:
                view.firing_since = now
            elif not firing:
                view.firing_since = None
            view.calibrated, view.armed, view.firing, view.lost = calibrated, armed, firing, lost
            view.displacement = (float(displacement[0]), float(displacement[1]), float(displacement[2]))
            view.candidate = candidate
            view.received = now
            self._note_ignored(hand, view.displacement)
            self._changed()

    def _note_ignored(self, hand: str, displacement: tuple[float, float, float]) -> None:
        """A hand pushed past its threshold while the gait switches modes: nothing fires
        (TRANSITION has no bindings), so the page says so, once per excursion."""
        config = self.gestures
        reach = max(abs(d) for d in displacement)
        beyond = reach > config.threshold
        was_beyond = self._beyond[hand]
        if reach < config.release:
            self._beyond[hand] = False
        elif beyond:
            self._beyond[hand] = True
        if beyond and not was_beyond and self.gait is not None and self.gait["mode"] == "transition":
            axis = max(range(3), key=lambda i: abs(displacement[i]))
            self.ignored_count += 1
            self.ignored.appendleft({"hand": hand, "direction": ("+" if displacement[axis] > 0 else "-") + "xyz"[axis],
                                     "reason": "switching mode", "number": self.ignored_count})
            self.urgent += 1

    def on_gait_status(self, mode: int, busy: bool, primitive: str, progress: float,
                       last_command: str, last_accepted: bool, last_reason: str,
                       accepted: int, rejected: int, now: float) -> None:
        with self._lock:
            previous = self.gait
            try:
                mode_label = Mode(mode).label
            except ValueError:
                mode_label = f"unknown ({mode})"
            self.gait = {"mode": mode_label, "busy": busy, "primitive": primitive,
                         "progress": max(0.0, min(1.0, float(progress))),
                         "last_command": last_command, "last_accepted": last_accepted,
                         "last_reason": last_reason, "accepted": accepted, "rejected": rejected}
            self.gait_received = now
            # A decision is a change of the counters (one per command the gait received).
            if last_command and (previous is None or (previous["accepted"], previous["rejected"])
                                 != (accepted, rejected)):
                self.decisions.appendleft({"command": last_command, "accepted": last_accepted,
                                           "reason": last_reason, "number": accepted + rejected})
                self.urgent += 1
            self._changed()

    def on_gesture_command(self, hand: str, command: str, mode: int, stamp: float,
                           now: float) -> None:
        with self._lock:
            self.recognised_count += 1
            try:
                mode_label = Mode(mode).label
            except ValueError:
                mode_label = str(mode)
            self.recognised.appendleft({"hand": hand, "command": command, "mode": mode_label,
                                        "stamp": stamp, "number": self.recognised_count})
            self.urgent += 1
            self._changed()

    def on_bridge_status(self, link_state: int, port: str, profile: str, frames_sent: int,
                         acknowledged: int, missing: int, checksum_errors: int,
                         discarded: int, reconnects: int, goals_rejected: int,
                         round_trip: float, now: float) -> None:
        with self._lock:
            if self._link_counts is not None and now > self._link_counts[0] and \
                    frames_sent >= self._link_counts[1]:
                self.frames_per_s = (frames_sent - self._link_counts[1]) / (now - self._link_counts[0])
            self._link_counts = (now, frames_sent)
            state = LINK_STATES[link_state] if 0 <= link_state < len(LINK_STATES) else f"unknown ({link_state})"
            if self.link is not None and self.link["state"] != state:
                self.link_changes += 1
            if state == "connected" and (self._torque_connects is None or reconnects != self._torque_connects):
                self._torque_connects = reconnects
                self.torque = {"state": "on", "why": "the bridge's start-up sequence"}
            self.link = {"state": state, "port": port, "profile": profile,
                         "frames_sent": frames_sent, "frames_acknowledged": acknowledged,
                         "errors": missing + checksum_errors, "replies_missing": missing,
                         "checksum_errors": checksum_errors, "bytes_discarded": discarded,
                         "reconnects": reconnects, "goals_rejected": goals_rejected,
                         "round_trip_ms": round_trip * 1000.0 if round_trip >= 0 else None,
                         "received": now}
            self._changed()

    def set_gait_types(self, gait_types: dict) -> None:
        with self._lock:
            self.gait_types = dict(gait_types)
            self._changed()

    def on_torque_request(self, on: bool, accepted: bool) -> None:
        """The station asked the bridge for torque on or off; ``accepted``: it was queued."""
        with self._lock:
            if accepted:
                self.torque = {"state": "on" if on else "off", "why": "asked from the station"}
                self._changed()

    # -- readers ------------------------------------------------------------------
    def wait_for_change(self, seen: int, timeout: float) -> int:
        """Block until the version differs from ``seen`` (or ``timeout``); the version."""
        with self._lock:
            self._lock.wait_for(lambda: self.version != seen, timeout)
            return self.version

    def snapshot(self, now: float) -> dict:
        with self._lock:
            config = self.gestures
            hands = {}
            for hand, view in self.hands.items():
                hold = 0.0
                if view.firing_since is not None:
                    hold = 1.0 if config.hold_time <= 0 else min(1.0, (now - view.firing_since) / config.hold_time)
                hands[hand] = {"calibrated": view.calibrated, "armed": view.armed,
                               "firing": view.firing, "lost": view.lost,
                               "displacement": list(view.displacement),
                               "candidate": view.candidate, "hold": hold,
                               "age": None if view.received is None else now - view.received}
                hands[hand]["stale"] = view.received is None or now - view.received > STALE_AFTER["hands"]
            body = self._fresh_body(now)
            link = None
            if self.link is not None:
                link = dict(self.link, frames_per_s=self.frames_per_s,
                            age=now - self.link["received"], upper_arm_loads=dict(self.loads),
                            changes=self.link_changes,
                            stale=now - self.link["received"] > STALE_AFTER["link"],
                            torque=dict(self.torque),
                            torque_off=self.link["profile"] in TORQUE_OFF_PROFILES)
                link.pop("received")
            gait = None
            if self.gait is not None:
                age = now - self.gait_received
                gait = dict(self.gait, age=age, stale=age > STALE_AFTER["gait"])
            joints_age = None
            received = self._joints_received.get(self.joints_source)
            if received is not None:
                joints_age = now - received
            return {
                "version": self.version,
                "model_version": self.model_version,
                "waiting": self.gait is None and self.link is None and not self.joints,
                "stale_after": dict(STALE_AFTER),
                "joints": {"positions": dict(self.joints), "stamp": self.joints_stamp,
                           "source": self.joints_source, "age": joints_age},
                "body": body,
                "ball": None if self.ball is None else {"position": self.ball["position"]},
                "hands": hands,
                "gait": gait,
                "decisions": list(self.decisions),
                "recognised": list(self.recognised),
                "ignored": list(self.ignored),
                "gait_types": dict(self.gait_types),
                "link": link,
            }

    def wake_all(self) -> None:
        """Wake every :meth:`wait_for_change` (the server is closing)."""
        with self._lock:
            self._lock.notify_all()

    def _fresh_body(self, now: float) -> dict | None:
        """The twin's pose while it is fresh, else the kinematic one, else whichever exists."""
        twin, kinematic = self.body.get("twin"), self.body.get("kinematic")
        if twin is not None and (now - twin["received"] < FRESH_FOR or kinematic is None):
            source, pose = "twin", twin
        elif kinematic is not None:
            source, pose = "kinematic", kinematic
        else:
            return None
        return {"position": pose["position"], "yaw": pose["yaw"], "source": source,
                "age": now - pose["received"]}


def gesture_view_config(config: GestureConfig) -> dict:
    """The joystick geometry and the binding sheet the page draws (sent once per page)."""
    return {"threshold": config.threshold, "release": config.release,
            "release_ratio": config.release_ratio, "dominance_ratio": config.dominance_ratio,
            "hold_time": config.hold_time, "mirror": config.mirror,
            "bindings": binding_sheet(config.bindings, config.mirror)}

