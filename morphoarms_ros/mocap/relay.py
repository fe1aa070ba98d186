"""The relay core: tracker frames in, operator-frame hand poses out, every drop counted.

Pure and ROS-free; mocap_relay_node only does the inputs (sockets or a motioncapture
worker) and the messages.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Mapping

from firmware_bridge.params import ParamSpec, defaults
from morphoarms_ros.mocap.backends import MOTIONCAPTURE_BACKENDS, MOTIONCAPTURE_PARAMETERS
from morphoarms_ros.mocap.json_lines import parse_json_lines
from morphoarms_ros.mocap.operator_frame import OperatorFrame
from morphoarms_ros.mocap.samples import MalformedDatagram, Quat, TrackedObject, TrackerFrame, Vec3
from morphoarms_ros.mocap.vicon_udp import VICON_DEFAULT_PORT, parse_vicon_datagram


@dataclass(frozen=True)
class RelayConfig:
    """What mocap_relay_node's core needs; see config/mocap.yaml for each value."""
    objects: Mapping[str, str] = field(default_factory=lambda: {"left": "left_glove",
                                                                "right": "right_glove"})
    frame: OperatorFrame = field(default_factory=OperatorFrame)
    allowed_senders: tuple[str, ...] = ()
    max_datagram_bytes: int = 2048
    stamp_source: str = "receive"
    frame_rate: float = 100.0
    stale_timeout: float = 0.5
    #: Poses farther than this from the tracker origin (m) are rejected as implausible.
    workspace_radius: float = 10.0

    def __post_init__(self) -> None:
        if set(self.objects) != {"left", "right"}:
            raise ValueError(f"objects must name the left and right hand, not {dict(self.objects)}")
        names = list(self.objects.values())
        if any(not isinstance(n, str) or not n for n in names) or names[0] == names[1]:
            raise ValueError(f"object names must be two different non-empty strings, not {names}")
        if self.stamp_source not in ("receive", "frame"):
            raise ValueError(f"stamp_source must be receive or frame, not {self.stamp_source!r}")
        if not (self.frame_rate > 0 and math.isfinite(self.frame_rate)):
            raise ValueError(f"frame_rate must be positive, not {self.frame_rate!r}")
        if not (self.workspace_radius > 0 and math.isfinite(self.workspace_radius)):
            raise ValueError(f"workspace_radius must be positive, not {self.workspace_radius!r}")
        for address in self.allowed_senders:
            _check_ipv4(address)


def within_workspace(position, radius: float) -> bool:
    """Whether a finite position (m; tracker or operator frame, a rotation apart, so the
    distance is the same) lies within ``radius`` of the origin: the relay's plausibility
    bound, which the replay applies to a bag's poses too."""
    return math.hypot(*position) <= radius


@lru_cache(maxsize=1)
def configured_workspace_radius() -> float:
    """The relay's workspace_radius as config/mocap.yaml sets it (the declared default if
    the file does not): the bound a replay applies to the poses of a bag."""
    from morphoarms_ros.config import ConfigError, load_node_params

    try:
        value = load_node_params("mocap.yaml", "mocap_relay_node").get("workspace_radius")
    except ConfigError:
        value = None
    return float(value) if value is not None else RelayConfig.workspace_radius


def _check_ipv4(address: str) -> None:
    import ipaddress

    try:
        ipaddress.ip_address(address)
    except ValueError:
        raise ValueError(f"allowed_senders: {address!r} is not an IP address") from None


@dataclass(frozen=True)
class HandPose:
    """A valid hand sample in the operator frame (m) with its stamp (s)."""
    hand: str
    stamp: float
    position: Vec3
    orientation: Quat


@dataclass
class RelayCounters:
    datagrams: int = 0
    #: Frames from a motioncapture backend.
    frames: int = 0
    published: int = 0
    rejected_sender: int = 0
    oversized: int = 0
    truncated: int = 0
    malformed: int = 0
    unknown_object: int = 0
    occluded: int = 0
    non_finite: int = 0
    #: Finite poses farther than workspace_radius from the tracker origin.
    out_of_workspace: int = 0
    #: Frames whose number did not advance (duplicates, reordering); dropped.
    stale_frame: int = 0

    #: Vicon datagrams with non-zero bytes after the last item (parsed anyway: not a drop).
    trailing_bytes: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))

    def dropped(self) -> dict[str, int]:
        """The counters that count lost input, by cause."""
        return {k: v for k, v in vars(self).items() if k not in _NOT_DROPS}


_NOT_DROPS = ("datagrams", "frames", "published", "trailing_bytes")


class MocapRelay:
    """Datagrams in, operator-frame hand poses out; every drop is counted by its cause.

    ``handle(data, sender_ip, t_receive, json_format=False)`` (a datagram) and
    ``handle_frame(frame, t_receive)`` (a decoded motioncapture frame) return the poses to
    publish; ``stale_hands(t)`` the hands with no pose for ``stale_timeout`` (once each,
    until they update again), for a warning."""

    def __init__(self, config: RelayConfig) -> None:
        self.config = config
        self.counters = RelayCounters()
        self._by_name = {name: hand for hand, name in config.objects.items()}
        self._last_pose: dict[str, float | None] = {"left": None, "right": None}
        self._started: float | None = None
        self._warned: set[str] = set()
        self._anchor: tuple[int, float] | None = None
        self._last_frame: int | None = None

    def reconfigure(self, config: RelayConfig) -> None:
        """Apply a new config; counters and hand timing carry on."""
        self.config = config
        self._by_name = {name: hand for hand, name in config.objects.items()}
        self._anchor = None
        self._last_frame = None

    def handle(self, data: bytes, sender_ip: str, t_receive: float,
               json_format: bool = False) -> list[HandPose]:
        counters = self.counters
        counters.datagrams += 1
        if self._started is None:
            self._started = t_receive
        if self.config.allowed_senders and sender_ip not in self.config.allowed_senders:
            counters.rejected_sender += 1
            return []
        if len(data) > self.config.max_datagram_bytes:
            counters.oversized += 1
            return []
        try:
            frames = parse_json_lines(data) if json_format else [parse_vicon_datagram(data)]
        except MalformedDatagram as exc:
            setattr(counters, exc.kind, getattr(counters, exc.kind) + 1)
            return []
        poses = []
        for frame in frames:
            if frame.trailing_bytes:
                counters.trailing_bytes += 1
            poses += self._frame_poses(frame, t_receive)
        counters.published += len(poses)
        return poses

    def handle_frame(self, frame: TrackerFrame, t_receive: float) -> list[HandPose]:
        """A frame from a motioncapture backend. libmotioncapture leaves untracked bodies
        out of a frame, so a hand's object missing from the frame counts as occluded."""
        self.counters.frames += 1
        if self._started is None:
            self._started = t_receive
        present = {obj.name for obj in frame.objects}
        self.counters.occluded += sum(1 for name in self._by_name if name not in present)
        poses = self._frame_poses(frame, t_receive)
        self.counters.published += len(poses)
        return poses

    def _frame_poses(self, frame: TrackerFrame, t_receive: float) -> list[HandPose]:
        stamp = self._stamp(frame.frame_number, t_receive)
        if stamp is None:
            self.counters.stale_frame += 1
            return []
        poses = []
        for obj in frame.objects:
            pose = self._pose(obj, stamp, t_receive)
            if pose is not None:
                poses.append(pose)
        return poses

    def _stamp(self, frame_number: int | None, t_receive: float) -> float | None:
        if self.config.stamp_source == "receive" or frame_number is None:
            return t_receive
        last = self._last_frame
        if last is not None and frame_number <= last:
            if last - frame_number < 10 * self.config.frame_rate:
                return None
            self._anchor = None  # far back: the tracker restarted
        self._last_frame = frame_number
        if self._anchor is None:
            self._anchor = (frame_number, t_receive)
        first_frame, first_time = self._anchor
        return first_time + (frame_number - first_frame) / self.config.frame_rate

    def _pose(self, obj: TrackedObject, stamp: float, t_receive: float) -> HandPose | None:
        hand = self._by_name.get(obj.name)
        if hand is None:
            self.counters.unknown_object += 1
            return None
        if obj.occluded:
            self.counters.occluded += 1
            return None
        if not obj.finite:
            self.counters.non_finite += 1
            return None
        if not within_workspace(obj.translation, self.config.workspace_radius):
            self.counters.out_of_workspace += 1
            return None
        frame = self.config.frame
        orientation = frame.orientation(obj.orientation) if obj.orientation else frame.quaternion
        self._last_pose[hand] = t_receive
        self._warned.discard(hand)
        return HandPose(hand=hand, stamp=stamp, position=frame.position(obj.translation),
                        orientation=orientation)

    def last_pose_time(self, hand: str) -> float | None:
        """Receive time of ``hand``'s latest valid pose (None if never)."""
        return self._last_pose[hand]

    def stale_hands(self, t: float) -> list[str]:
        """Hands silent for over ``stale_timeout`` (since start if never seen), reported
        once per silence."""
        if self._started is None:
            self._started = t
        stale = []
        for hand, last in self._last_pose.items():
            since = self._started if last is None else last
            if t - since > self.config.stale_timeout and hand not in self._warned:
                self._warned.add(hand)
                stale.append(hand)
        return stale


#: mocap_relay_node's parameters (config/mocap.yaml holds the same defaults). Those that
#: need new sockets or publishers are read-only: fixed after start.
RELAY_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("source", "vicon_udp", "Tracker input: vicon_udp (Tracker's UDP Object Stream on "
              "port), json (JSON lines on port), or a motioncapture backend: "
              + ", ".join(MOTIONCAPTURE_BACKENDS) + ".", read_only=True,
              choices=("vicon_udp", "json") + tuple(MOTIONCAPTURE_BACKENDS)),
    ParamSpec("interface", "127.0.0.1", "Address to bind (127.0.0.1 by default; the "
              "Vicon-facing interface on the robot).", read_only=True),
    ParamSpec("port", VICON_DEFAULT_PORT, "UDP port of the vicon_udp or json source; 0 picks a "
              "free port.", (0, 65535), read_only=True),
    ParamSpec("json_port", -1, "A second input, JSON lines on UDP, beside any source; -1 "
              "disables, 0 picks a free port.", (-1, 65535), read_only=True),
    ParamSpec("left_object", "left_glove", "Tracker object name of the left glove."),
    ParamSpec("right_object", "right_glove", "Tracker object name of the right glove."),
    ParamSpec("allowed_senders", "", "Comma-separated sender IPs accepted on the UDP inputs; "
              "empty accepts any."),
    ParamSpec("axis_map", "x,y,z", "Operator axis i <- signed tracker axis i of this "
              "comma-separated list, e.g. \"y,x,-z\"."),
    ParamSpec("rotation_rpy_deg", [0.0, 0.0, 0.0],
              "Rotation applied after axis_map: roll, pitch, yaw (deg)."),
    ParamSpec("workspace_radius", 10.0, "Poses farther than this from the tracker origin (m) "
              "are rejected as implausible (counted out_of_workspace).", (0.1, 1000.0)),
    ParamSpec("max_datagram_bytes", 2048, "Larger datagrams are counted as oversized and "
              "dropped.", (16, 65535)),
    ParamSpec("stamp_source", "receive", "receive: arrival time; frame: first arrival + "
              "frame_number / frame_rate (UDP inputs that carry frame numbers).",
              choices=("receive", "frame")),
    ParamSpec("frame_rate", 100.0, "Tracker frame rate (Hz) for stamp_source frame.",
              (1.0, 10000.0)),
    ParamSpec("stale_timeout", 0.5, "Warn when a hand has had no valid pose for this long (s).",
              (0.01, 60.0)),
    ParamSpec("frame_id", "operator", "frame_id of the published poses.", read_only=True),
    ParamSpec("qos_reliability", "best_effort", "best_effort (sensor data, default) or "
              "reliable.", read_only=True, choices=("best_effort", "reliable")),
    ParamSpec("qos_depth", 5, "History depth of the pose publishers.", (1, 1000), read_only=True),
    ParamSpec("diagnostics_period", 1.0, "Period of /diagnostics and of the stale-hand check "
              "(s).", (0.05, 60.0), read_only=True),
) + MOTIONCAPTURE_PARAMETERS
RELAY_DEFAULTS: dict[str, object] = defaults(RELAY_PARAMETERS)


def relay_config_from_params(params: Mapping[str, object]) -> RelayConfig:
    """RelayConfig from mocap_relay_node's flat parameters (missing keys: defaults).
    Raises ValueError naming the bad value."""
    p = {**RELAY_DEFAULTS, **params}
    senders = tuple(s.strip() for s in str(p["allowed_senders"]).split(",") if s.strip())
    rotation = tuple(float(v) for v in p["rotation_rpy_deg"])  # type: ignore[union-attr]
    return RelayConfig(
        objects={"left": str(p["left_object"]), "right": str(p["right_object"])},
        frame=OperatorFrame(str(p["axis_map"]), rotation),  # type: ignore[arg-type]
        allowed_senders=senders, max_datagram_bytes=int(p["max_datagram_bytes"]),  # type: ignore[arg-type]
        stamp_source=str(p["stamp_source"]), frame_rate=float(p["frame_rate"]),  # type: ignore[arg-type]
        stale_timeout=float(p["stale_timeout"]),  # type: ignore[arg-type]
        workspace_radius=float(p["workspace_radius"]))  # type: ignore[arg-type]
