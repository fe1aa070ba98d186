"""Gesture recognition: each hand is a virtual joystick around its neutral position.

Pure and ROS-free: time is passed in (seconds, any monotonic origin), positions are in
the operator frame in metres (+x away from the operator towards the robot, +y the
operator's left, +z up). gesture_node and the session replay both drive this one class,
so they produce the same commands from the same samples.

The rules, per hand:

- **Neutral** comes from config, from :meth:`GestureRecognizer.calibrate`, or is
  calibrated automatically as the mean of the first ``calibration_time`` seconds of valid
  samples (the window restarts if the hand wanders further than ``release`` from the
  window's first sample, so a moving hand is never taken as neutral).
- The **displacement** is position - neutral, with y negated when ``mirror`` is on (the
  operator sits opposite the robot).
- A **candidate** direction (``+x`` ... ``-z``) exists when one axis's displacement
  exceeds ``threshold`` and is at least ``dominance_ratio`` times each other axis's; the
  bindings of the current mode turn it into a command word (unbound: nothing).
- A command **fires** once the same candidate has been held for ``hold_time`` on
  consecutive valid samples while the hand is **armed**; firing disarms the hand, and it
  re-arms only once back within ``release = release_ratio * threshold`` (Euclidean) of
  neutral. So one command per excursion, whatever jitter happens around the threshold.
- **Arm commands** (arm_forward ... arm_down) repeat every ``arm_repeat_period`` while
  the hand stays out on the same candidate (0 disables); nothing else repeats.
- **Invalid samples** (None, NaN, inf) never fire and restart the hold timer. A hand with
  no valid sample for ``lost_timeout`` is **lost**: it disarms and its hold restarts.
- **Time**: a sample older than the hand's previous one by at most ``lost_timeout`` is
  rejected and counted; a larger step back is a clock reset (a replay looping, sim time
  restarting), treated as a loss. A forward jump longer than ``lost_timeout`` between
  valid samples is a loss too.
- **Modes**: bindings are per mode; TRANSITION has none by default, so nothing fires while
  the gait switches. A mode change restarts the hold timer (the candidate's command changes).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence


from firmware_bridge.params import ParamSpec, defaults
from morphoarms_ros.config import ConfigError, load_yaml
from morphoarms_ros.vocabulary import ARM_COMMANDS, Mode, check_command

HANDS: tuple[str, ...] = ("left", "right")
AXES: tuple[str, ...] = ("x", "y", "z")
#: The six joystick directions, ``+x`` ... ``-z`` (operator frame, after mirroring).
DIRECTIONS: tuple[str, ...] = tuple(sign + axis for axis in AXES for sign in "+-")

Vec3 = tuple[float, float, float]


def direction_vector(direction: str) -> Vec3:
    """``"-y"`` -> (0.0, -1.0, 0.0)."""
    if direction not in DIRECTIONS:
        raise ValueError(f"unknown direction {direction!r}; expected one of {' '.join(DIRECTIONS)}")
    vector = [0.0, 0.0, 0.0]
    vector[AXES.index(direction[1])] = 1.0 if direction[0] == "+" else -1.0
    return (vector[0], vector[1], vector[2])


def check_hand(hand: str) -> str:
    if hand not in HANDS:
        raise ValueError(f"unknown hand {hand!r}; expected left or right")
    return hand


# --------------------------------------------------------------------------- bindings

@dataclass(frozen=True)
class Bindings:
    """Which command each (mode, hand, direction) triggers. Unbound entries do nothing.

    ``table[(mode, hand)]`` maps a direction (``"+x"``) to a command word.
    """
    table: Mapping[tuple[Mode, str], Mapping[str, str]]

    @classmethod
    def from_mapping(cls, document: Mapping[str, Any], source: str = "bindings") -> "Bindings":
        """Build from ``{mode: {hand: {direction: command}}}`` (the bindings.yaml layout).

        Raises ConfigError naming the bad entry for an unknown mode, hand, direction or
        command, or for one command bound to two directions of the same hand and mode.
        """
        if not isinstance(document, Mapping):
            raise ConfigError(f"{source}: expected a mapping of modes")
        table: dict[tuple[Mode, str], dict[str, str]] = {}
        for mode_name, hands in document.items():
            try:
                mode = Mode.parse(str(mode_name))
            except ValueError as exc:
                raise ConfigError(f"{source}: {exc}") from None
            if hands is None:
                continue
            if not isinstance(hands, Mapping):
                raise ConfigError(f"{source}: {mode_name}: expected a mapping of hands")
            for hand, directions in hands.items():
                where = f"{source}: {mode_name}.{hand}"
                if hand not in HANDS:
                    raise ConfigError(f"{where}: unknown hand; expected left or right")
                if directions is None:
                    continue
                if not isinstance(directions, Mapping):
                    raise ConfigError(f"{where}: expected a mapping of direction: command")
                entry: dict[str, str] = {}
                for direction, command in directions.items():
                    if direction not in DIRECTIONS:
                        raise ConfigError(f"{where}: unknown direction {direction!r}; "
                                          f"expected one of {' '.join(DIRECTIONS)}")
                    try:
                        check_command(str(command))
                    except ValueError as exc:
                        raise ConfigError(f"{where}.{direction}: {exc}") from None
                    if command in entry.values():
                        raise ConfigError(f"{where}: {command} is bound to two directions")
                    entry[direction] = str(command)
                table[(mode, hand)] = entry
        return cls(table)

    @classmethod
    def load(cls, path: str | Path = "bindings.yaml") -> "Bindings":
        """Read a bindings file (name resolved in the config folder, as config_path does)."""
        resolved, document = load_yaml(path)
        return cls.from_mapping(document, str(resolved))

    def command(self, mode: Mode, hand: str, direction: str) -> str | None:
        if type(mode) is not Mode:
            mode = Mode(mode)
        return self.table.get((mode, hand), {}).get(direction)

    def direction_of(self, hand: str, command: str, mode: Mode | None = None) -> str | None:
        """The direction ``hand`` must reach to give ``command`` (in ``mode``, or in any)."""
        for (entry_mode, entry_hand), directions in self.table.items():
            if entry_hand != hand or (mode is not None and entry_mode != mode):
                continue
            for direction, bound in directions.items():
                if bound == command:
                    return direction
        return None


# ----------------------------------------------------------------------------- config

#: gesture_node's parameters with their defaults (GestureConfig's field defaults come
#: from here; gestures.yaml repeats them).
GESTURE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("threshold", 0.15, "Displacement from neutral along one axis that selects a "
              "direction (m); long on purpose, reduce for experienced operators.", (0.01, 1.0)),
    ParamSpec("release_ratio", 0.5, "The hand re-arms within release_ratio * threshold of "
              "neutral (Euclidean).", (0.05, 0.95)),
    ParamSpec("dominance_ratio", 2.0, "The selected axis must exceed each other axis by this "
              "factor; a less clear diagonal fires nothing.", (1.0, 10.0)),
    ParamSpec("hold_time", 0.15, "How long a direction must be held before it fires (s).",
              (0.0, 5.0)),
    ParamSpec("arm_repeat_period", 0.5, "Arm commands repeat at this period while held out (s); "
              "0 disables repeating.", (0.0, 10.0)),
    ParamSpec("mirror", True, "Negate y before binding (the operator sits opposite the robot)."),
    ParamSpec("calibration_time", 1.0, "Neutral is the mean of this many seconds of the first "
              "valid samples (s).", (0.05, 30.0)),
    ParamSpec("lost_timeout", 0.5, "A hand with no valid sample for this long is lost and "
              "disarms (s).", (0.01, 10.0)),
    ParamSpec("neutral.from_config", False, "Use neutral.left / neutral.right instead of "
              "calibrating from the first samples."),
    ParamSpec("neutral.left", [0.0, 0.0, 0.0], "Left hand neutral in the operator frame (m), "
              "used when neutral.from_config is true."),
    ParamSpec("neutral.right", [0.0, 0.0, 0.0], "Right hand neutral in the operator frame (m), "
              "used when neutral.from_config is true."),
    ParamSpec("bindings_file", "bindings.yaml", "Bindings YAML (mode -> hand -> direction -> "
              "command); a bare name is looked up in the config folder."),
)
#: gesture_node's state timer: /hand/*/state and the lost-hand tick (the core replay ticks the
#: stage on the same period).
STATE_PERIOD = ParamSpec("state_period", 0.05,
                         "Period of /hand/*/state and of the lost-hand check (s).", (0.005, 5.0),
                         read_only=True)
_D = defaults(GESTURE_PARAMETERS)


@dataclass(frozen=True)
class GestureConfig:
    """Every tunable of the recogniser. Invalid values raise ValueError on construction."""
    threshold: float = _D["threshold"]
    release_ratio: float = _D["release_ratio"]
    dominance_ratio: float = _D["dominance_ratio"]
    hold_time: float = _D["hold_time"]
    arm_repeat_period: float = _D["arm_repeat_period"]
    mirror: bool = _D["mirror"]
    calibration_time: float = _D["calibration_time"]
    lost_timeout: float = _D["lost_timeout"]
    #: Neutral per hand from config; None calibrates from the first samples (the default:
    #: neutral.from_config is false).
    neutral_left: Vec3 | None = None
    neutral_right: Vec3 | None = None
    bindings_file: str = _D["bindings_file"]
    bindings: Bindings = field(default=None, compare=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        for spec in GESTURE_PARAMETERS:
            if spec.range is None:
                continue
            value = getattr(self, spec.name)
            lo, hi = spec.range
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"gesture {spec.name} = {value!r} is outside [{lo}, {hi}]")
        if not isinstance(self.mirror, bool):
            raise ValueError(f"gesture mirror must be true or false, not {self.mirror!r}")
        for hand in HANDS:
            neutral = self.neutral(hand)
            if neutral is not None:
                object.__setattr__(self, f"neutral_{hand}", _as_vec3(neutral, f"neutral.{hand}"))
        if self.bindings is None:
            object.__setattr__(self, "bindings", Bindings.load(self.bindings_file))

    @property
    def release(self) -> float:
        return self.release_ratio * self.threshold

    def neutral(self, hand: str) -> Vec3 | None:
        return self.neutral_left if hand == "left" else self.neutral_right

    def to_params(self) -> dict[str, Any]:
        """The flat ROS parameter dict (gestures.yaml's keys) this config corresponds to."""
        params = {f.name: getattr(self, f.name) for f in fields(self)
                  if f.name not in ("neutral_left", "neutral_right", "bindings")}
        params["neutral.from_config"] = self.neutral_left is not None or self.neutral_right is not None
        for hand in HANDS:
            neutral = self.neutral(hand)
            params[f"neutral.{hand}"] = list(neutral) if neutral is not None else [0.0, 0.0, 0.0]
        return params

    @classmethod
    def from_params(cls, params: Mapping[str, Any], bindings: Bindings | None = None,
                    base: "GestureConfig | None" = None) -> "GestureConfig":
        """Build from a flat parameter dict, e.g. ``load_node_params('gestures.yaml',
        'gesture_node')`` or a node's parameters. Missing keys keep ``base``'s (or the
        defaults'); keys that are not gesture parameters (use_sim_time ...) are ignored.
        Bindings come from ``bindings`` if given, else from ``bindings_file``.
        """
        base_params = (base or _DEFAULTS).to_params()
        merged = {**base_params, **{k: v for k, v in params.items() if k in base_params}}
        from_config = bool(merged.pop("neutral.from_config"))
        neutral = {hand: merged.pop(f"neutral.{hand}") for hand in HANDS}
        kwargs: dict[str, Any] = {}
        for name, value in merged.items():
            default = getattr(_DEFAULTS, name)
            if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
                value = float(value)
            kwargs[name] = value
        if from_config:
            kwargs["neutral_left"] = neutral["left"]
            kwargs["neutral_right"] = neutral["right"]
        if bindings is None and base is not None and merged["bindings_file"] == base.bindings_file:
            bindings = base.bindings
        return cls(**kwargs, bindings=bindings)  # type: ignore[arg-type]


def _as_vec3(value: Any, what: str) -> Vec3:
    try:
        x, y, z = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be three numbers, not {value!r}") from None
    if not all(math.isfinite(v) for v in (x, y, z)):
        raise ValueError(f"{what} must be finite, not {value!r}")
    return (x, y, z)


_DEFAULTS = GestureConfig(bindings=Bindings({}))


def default_params() -> dict[str, Any]:
    """gesture_node's parameter defaults (flat, as in gestures.yaml)."""
    return _DEFAULTS.to_params()


# ------------------------------------------------------------------------- recogniser

@dataclass(frozen=True)
class Gesture:
    """A recognised command. ``displacement`` is from neutral, after mirroring (m)."""
    t: float
    hand: str
    command: str
    mode: Mode
    displacement: Vec3
    repeat: bool = False


@dataclass(frozen=True)
class HandStatus:
    """One hand's state for an operator display (HandState.msg's fields)."""
    hand: str
    calibrated: bool
    armed: bool
    firing: bool
    lost: bool
    displacement: Vec3
    candidate: str
    neutral: Vec3 | None


@dataclass
class HandCounters:
    valid_samples: int = 0
    invalid_samples: int = 0
    #: Samples rejected because their time was before the previous sample's.
    out_of_order: int = 0
    clock_resets: int = 0
    losses: int = 0
    fired: int = 0


@dataclass
class _Hand:
    neutral: Vec3 | None = None
    calibration: list[Vec3] = field(default_factory=list)
    calibration_start: float = 0.0
    last_t: float | None = None
    last_valid_t: float | None = None
    position: Vec3 | None = None
    displacement: Vec3 = (0.0, 0.0, 0.0)
    armed: bool = False
    lost_marked: bool = False
    candidate: str | None = None
    hold_since: float | None = None
    last_fire: float | None = None
    counters: HandCounters = field(default_factory=HandCounters)

    def clear_hold(self) -> None:
        self.candidate = None
        self.hold_since = None
        self.last_fire = None

    def lose(self) -> None:
        self.armed = False
        self.clear_hold()
        self.calibration.clear()
        self.counters.losses += 1


def _finite3(position: Sequence[float] | None) -> Vec3 | None:
    if position is None:
        return None
    if type(position) is tuple and len(position) == 3:  # what the nodes and the replay give
        x, y, z = position
        if type(x) is float and type(y) is float and type(z) is float:
            isfinite = math.isfinite
            return position if isfinite(x) and isfinite(y) and isfinite(z) else None
    try:
        x, y, z = position
        x, y, z = float(x), float(y), float(z)
    except (TypeError, ValueError):
        return None
    if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
        return (x, y, z)
    return None


class GestureRecognizer:
    """Turns each hand's samples into discrete commands (see the module docstring).

    Typical use, once per pose sample::

        for gesture in recognizer.update("right", t, (x, y, z), Mode.LOCOMOTION):
            publish(gesture)

    and ``recognizer.tick(t)`` periodically so a hand that stops sending goes lost.
    """

    def __init__(self, config: GestureConfig | None = None) -> None:
        self.config = config or GestureConfig()
        self._hands = {hand: _Hand(neutral=self.config.neutral(hand)) for hand in HANDS}

    # -- configuration --------------------------------------------------------------
    def reconfigure(self, config: GestureConfig) -> None:
        """Apply a new config at run time. Neutrals calibrated so far are kept unless the
        new config gives one; the hold timers restart and hands re-arm at neutral."""
        self.config = config
        for hand, state in self._hands.items():
            if config.neutral(hand) is not None:
                state.neutral = config.neutral(hand)
            state.armed = False
            state.clear_hold()

    def calibrate(self, hand: str, t: float, neutral: Sequence[float] | None = None) -> Vec3:
        """Set ``hand``'s neutral to ``neutral`` or, if None, to its latest valid sample.

        Returns the neutral in force. Raises ValueError if ``neutral`` is not three finite
        numbers, or if None and the hand has no valid sample within ``lost_timeout`` of t.
        """
        state = self._hands[check_hand(hand)]
        if neutral is not None:
            value = _as_vec3(neutral, f"{hand} neutral")
        else:
            value = self._recent_position(hand, t)
        state.neutral = value
        state.calibration.clear()
        state.armed = False
        state.clear_hold()
        return value

    def calibrate_hands(self, hands: Iterable[str], t: float,
                        neutral: Sequence[float] | None = None) -> dict[str, Vec3]:
        """:meth:`calibrate` several hands, all or none: nothing changes if one fails."""
        hands = [check_hand(h) for h in hands]
        if neutral is None:
            for hand in hands:
                self._recent_position(hand, t)
        else:
            _as_vec3(neutral, "neutral")
        return {hand: self.calibrate(hand, t, neutral) for hand in hands}

    # -- input ----------------------------------------------------------------------
    def update(self, hand: str, t: float, position: Sequence[float] | None,
               mode: Mode | int) -> list[Gesture]:
        """Feed one sample of ``hand`` at time ``t`` (s); ``position`` in the operator
        frame (m), None or non-finite for an invalid sample. Returns the commands that
        fire now (usually none, at most one). Raises ValueError for an unknown hand or mode
        (programming errors, not input noise)."""
        state = self._hands.get(hand)
        if state is None:
            state = self._hands[check_hand(hand)]
        if type(mode) is not Mode:
            mode = Mode(mode)
        config = self.config
        if not math.isfinite(t):
            state.counters.invalid_samples += 1
            return []
        if state.last_t is not None and t < state.last_t:
            if state.last_t - t <= config.lost_timeout:
                state.counters.out_of_order += 1
                return []
            state.counters.clock_resets += 1
            state.lose()
            state.last_valid_t = None
        state.last_t = t
        point = _finite3(position)
        if point is None:
            state.counters.invalid_samples += 1
            state.clear_hold()
            return []
        state.counters.valid_samples += 1
        if state.last_valid_t is not None and t - state.last_valid_t > config.lost_timeout \
                and not state.lost_marked:
            state.lose()
        state.lost_marked = False
        state.last_valid_t = t
        state.position = point
        if state.neutral is None:
            self._calibrating(state, t, point)
            return []
        nx, ny, nz = state.neutral
        dx, dy, dz = point[0] - nx, point[1] - ny, point[2] - nz
        if config.mirror:
            dy = -dy
        state.displacement = (dx, dy, dz)
        if not state.armed and dx * dx + dy * dy + dz * dz <= config.release * config.release:
            state.armed = True
        threshold = config.threshold
        if -threshold <= dx <= threshold and -threshold <= dy <= threshold \
                and -threshold <= dz <= threshold:
            command = None  # inside the threshold on every axis (most samples): no direction
        else:
            direction = _dominant_direction(dx, dy, dz, threshold, config.dominance_ratio)
            command = config.bindings.command(mode, hand, direction) if direction else None
        if command is None:
            state.clear_hold()
            return []
        if command != state.candidate:
            state.candidate = command
            state.hold_since = t
            state.last_fire = None
        if state.armed and t - state.hold_since >= config.hold_time:
            state.armed = False
            state.last_fire = t
            return [self._fire(state, hand, t, command, mode, repeat=False)]
        if (state.last_fire is not None and config.arm_repeat_period > 0
                and command in ARM_COMMANDS and t - state.last_fire >= config.arm_repeat_period):
            state.last_fire = t
            return [self._fire(state, hand, t, command, mode, repeat=True)]
        return []

    def tick(self, t: float) -> list[str]:
        """Advance time without samples: hands silent for over ``lost_timeout`` become
        lost (disarm, hold restarts). Returns the hands that became lost at this tick."""
        newly_lost = []
        for hand, state in self._hands.items():
            if state.last_valid_t is None or state.lost_marked:
                continue
            if t - state.last_valid_t > self.config.lost_timeout:
                state.lose()
                state.lost_marked = True
                newly_lost.append(hand)
        return newly_lost

    # -- output ---------------------------------------------------------------------
    def hand_state(self, hand: str, t: float) -> HandStatus:
        """The state of ``hand`` as of time ``t`` (lost if silent for ``lost_timeout``)."""
        state = self._hands[check_hand(hand)]
        lost = state.last_valid_t is None or t - state.last_valid_t > self.config.lost_timeout
        return HandStatus(
            hand=hand, calibrated=state.neutral is not None, armed=state.armed and not lost,
            firing=state.candidate is not None and not lost, lost=lost,
            displacement=state.displacement, candidate=(state.candidate or "") if not lost else "",
            neutral=state.neutral)

    def counters(self, hand: str) -> HandCounters:
        return self._hands[check_hand(hand)].counters

    # -- internals ------------------------------------------------------------------
    def _recent_position(self, hand: str, t: float) -> Vec3:
        state = self._hands[hand]
        if (state.position is None or state.last_valid_t is None
                or abs(t - state.last_valid_t) > self.config.lost_timeout):
            raise ValueError(f"{hand} hand has no recent valid sample to calibrate from")
        return state.position

    def _calibrating(self, state: _Hand, t: float, point: Vec3) -> None:
        window = state.calibration
        if window:
            first = window[0]
            if math.dist(first, point) > self.config.release:
                window.clear()
        if not window:
            state.calibration_start = t
        window.append(point)
        if t - state.calibration_start >= self.config.calibration_time:
            n = len(window)
            state.neutral = (sum(p[0] for p in window) / n, sum(p[1] for p in window) / n,
                             sum(p[2] for p in window) / n)
            window.clear()
            state.armed = math.dist(state.neutral, point) <= self.config.release

    def _fire(self, state: _Hand, hand: str, t: float, command: str, mode: Mode,
              repeat: bool) -> Gesture:
        state.counters.fired += 1
        return Gesture(t=t, hand=hand, command=command, mode=mode,
                       displacement=state.displacement, repeat=repeat)


def _dominant_direction(dx: float, dy: float, dz: float, threshold: float,
                        dominance: float) -> str | None:
    ax, ay, az = abs(dx), abs(dy), abs(dz)
    if ax >= ay and ax >= az:
        axis, value, big, others = "x", dx, ax, (ay, az)
    elif ay >= az:
        axis, value, big, others = "y", dy, ay, (ax, az)
    else:
        axis, value, big, others = "z", dz, az, (ax, ay)
    if big <= threshold or big < dominance * max(others):
        return None
    return ("+" if value > 0 else "-") + axis


def load_gesture_config(file_name: str = "gestures.yaml", node_name: str = "gesture_node",
                        bindings: Bindings | None = None) -> GestureConfig:
    """The config gesture_node gets from ``file_name`` (for the replay and the CLI)."""
    from morphoarms_ros.config import load_node_params

    return GestureConfig.from_params(load_node_params(file_name, node_name), bindings)


def replay(recognizer: GestureRecognizer,
           samples: Iterable[tuple[float, str, Sequence[float] | None, Mode]]) -> list[Gesture]:
    """Feed (t, hand, position, mode) samples in order, ticking before each; all gestures."""
    out: list[Gesture] = []
    for t, hand, position, mode in samples:
        recognizer.tick(t)
        out.extend(recognizer.update(hand, t, position, mode))
    return out


class GestureStage:
    """gesture_node's behaviour without ROS: the recogniser, the gait mode it looks the
    bindings up in, and "now" on the time base of the pose stamps. gesture_node calls
    :meth:`on_pose` per pose and :meth:`tick` on its state timer; the core replay calls
    the same methods at the same times.

    Samples are fed with their header stamps (an unstamped one takes its arrival time),
    so recognition depends on the poses only. The lost-hand tick needs "now" on that same
    base: the arrival clock shifted by (stamp - arrival) of the latest pose, so stamps from
    another clock (a bag replayed without use_sim_time) do not make the hands look lost."""

    def __init__(self, config: GestureConfig | None = None, mode: Mode = Mode.LOCOMOTION):
        self.recognizer = GestureRecognizer(config)
        self.mode = Mode(mode)
        self._stamp_offset = 0.0

    def now(self, arrival: float) -> float:
        return arrival + self._stamp_offset

    def on_pose(self, hand: str, arrival: float, stamp: float,
                position: Sequence[float] | None) -> list[Gesture]:
        t = arrival if stamp == 0.0 else stamp
        self._stamp_offset = t - arrival
        return self.recognizer.update(hand, t, position, self.mode)

    def tick(self, arrival: float) -> list[str]:
        """The lost-hand check at arrival-clock time ``arrival``; the hands that went lost."""
        return self.recognizer.tick(self.now(arrival))
