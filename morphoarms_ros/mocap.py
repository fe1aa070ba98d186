"""Motion capture input: Vicon Tracker's UDP Object Stream, JSON lines, and the operator frame.

Pure and ROS-free; mocap_relay_node only does the sockets and the messages.

Vicon UDP Object Stream (little-endian, default port 51001), one datagram per frame::

    uint32 frame_number, uint8 items_in_block, then per item:
    uint8 item_id (0 = object), uint16 item_data_size (72 for an object),
    char[24] object name (NUL padded), float64[3] translation (mm),
    float64[3] rotation (Euler XYZ, rad)

Items with another id are skipped by their size. An occluded object is reported as a zero
translation with a zero rotation; such samples, and any with NaN or inf, are dropped.

JSON lines (for other trackers): each line of a datagram is one object::

    {"name": "right_glove", "translation": [x, y, z], "units": "mm" | "m" (default "m"),
     "frame": 123 (optional), "rotation": [rx, ry, rz] (Euler XYZ, rad, optional)
     | "quaternion": [x, y, z, w] (optional)}

The operator frame: +x away from the operator towards the robot, +y the operator's left,
+z up, metres. :class:`OperatorFrame` maps tracker axes onto it (``axis_map``, e.g. the
MorphoArms authors' ``("y", "x", "-z")``), then rotates by ``rotation_rpy_deg``.
"""
from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

from firmware_bridge.params import ParamSpec, defaults

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # x, y, z, w
Matrix = tuple[Vec3, Vec3, Vec3]

VICON_DEFAULT_PORT = 51001
VICON_OBJECT_ITEM = 0
VICON_NAME_BYTES = 24
_HEADER = struct.Struct("<IB")
_ITEM_HEADER = struct.Struct("<BH")
_OBJECT = struct.Struct(f"<{VICON_NAME_BYTES}s6d")
VICON_OBJECT_DATA_SIZE = _OBJECT.size  # 72


class MalformedDatagram(ValueError):
    """A datagram that does not follow its format; ``kind`` says how, for counting."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class TrackedObject:
    """One object of one tracker frame, in tracker units and axes.

    ``translation`` in metres; ``orientation`` a unit quaternion (x, y, z, w), or None if
    the tracker gave none; ``occluded`` when the tracker reported the object as not seen.
    """
    name: str
    translation: Vec3
    orientation: Quat | None
    occluded: bool = False

    @property
    def finite(self) -> bool:
        values = self.translation + (self.orientation or ())
        return all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class TrackerFrame:
    frame_number: int | None
    objects: tuple[TrackedObject, ...]


# ------------------------------------------------------------------------------ Vicon

def parse_vicon_datagram(data: bytes) -> TrackerFrame:
    """Decode one UDP Object Stream datagram; raises MalformedDatagram (kind ``truncated``
    or ``malformed``) for anything that does not follow the format."""
    if len(data) < _HEADER.size:
        raise MalformedDatagram("truncated", f"datagram of {len(data)} bytes has no header")
    frame_number, count = _HEADER.unpack_from(data, 0)
    offset = _HEADER.size
    objects = []
    for index in range(count):
        if offset + _ITEM_HEADER.size > len(data):
            raise MalformedDatagram("truncated", f"item {index} of {count} missing")
        item_id, size = _ITEM_HEADER.unpack_from(data, offset)
        offset += _ITEM_HEADER.size
        if offset + size > len(data):
            raise MalformedDatagram("truncated", f"item {index} claims {size} bytes, "
                                    f"{len(data) - offset} left")
        if item_id == VICON_OBJECT_ITEM:
            if size != VICON_OBJECT_DATA_SIZE:
                raise MalformedDatagram("malformed", f"object item {index} has size {size}, "
                                        f"expected {VICON_OBJECT_DATA_SIZE}")
            raw_name, tx, ty, tz, rx, ry, rz = _OBJECT.unpack_from(data, offset)
            try:
                name = raw_name.split(b"\0", 1)[0].decode("utf-8")
            except UnicodeDecodeError:
                raise MalformedDatagram("malformed", f"object item {index} name is not text") from None
            occluded = tx == ty == tz == rx == ry == rz == 0.0
            objects.append(TrackedObject(
                name=name, translation=(tx / 1000.0, ty / 1000.0, tz / 1000.0),
                orientation=None if occluded else euler_xyz_to_quaternion(rx, ry, rz),
                occluded=occluded))
        offset += size
    if offset != len(data):
        raise MalformedDatagram("malformed", f"{len(data) - offset} trailing bytes after {count} items")
    return TrackerFrame(frame_number=frame_number, objects=tuple(objects))


def build_vicon_datagram(frame_number: int,
                         objects: Iterable[tuple[str, Sequence[float] | None, Sequence[float]]]) -> bytes:
    """Encode (name, translation in mm or None for occluded, Euler XYZ rotation in rad).

    An occluded object is written as Vicon does: zero translation and zero rotation."""
    items = []
    for name, translation_mm, rotation in objects:
        encoded = name.encode("utf-8")
        if len(encoded) >= VICON_NAME_BYTES:
            raise ValueError(f"object name {name!r} is longer than {VICON_NAME_BYTES - 1} bytes")
        if translation_mm is None:
            translation_mm, rotation = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        items.append(_ITEM_HEADER.pack(VICON_OBJECT_ITEM, VICON_OBJECT_DATA_SIZE)
                     + _OBJECT.pack(encoded, *map(float, translation_mm), *map(float, rotation)))
    if len(items) > 255:
        raise ValueError("a Vicon datagram holds at most 255 items")
    return _HEADER.pack(frame_number & 0xFFFFFFFF, len(items)) + b"".join(items)


# ------------------------------------------------------------------------- JSON lines

def parse_json_lines(data: bytes) -> list[TrackerFrame]:
    """Decode a datagram of JSON lines (one object per line, see the module docstring).

    Raises MalformedDatagram (kind ``malformed``) on the first bad line, naming it."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise MalformedDatagram("malformed", "JSON datagram is not UTF-8") from None
    frames = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
            frames.append(_json_record(record))
        except (ValueError, TypeError, KeyError) as exc:
            raise MalformedDatagram("malformed", f"JSON line {number}: {exc}") from None
    return frames


def _json_record(record: Mapping) -> TrackerFrame:
    if not isinstance(record, dict):
        raise ValueError("expected an object")
    name = record["name"]
    if not isinstance(name, str):
        raise ValueError("name must be a string")
    units = record.get("units", "m")
    scale = {"m": 1.0, "mm": 0.001}.get(units)
    if scale is None:
        raise ValueError(f"units must be m or mm, not {units!r}")
    translation = _numbers(record["translation"], 3, "translation")
    frame = record.get("frame")
    if frame is not None and (not isinstance(frame, int) or isinstance(frame, bool) or frame < 0):
        raise ValueError("frame must be a non-negative integer")
    orientation: Quat | None = None
    occluded = False
    if "quaternion" in record:
        x, y, z, w = _numbers(record["quaternion"], 4, "quaternion")
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        if norm == 0.0:
            occluded = True
        else:
            orientation = (x / norm, y / norm, z / norm, w / norm)
    elif "rotation" in record:
        rotation = _numbers(record["rotation"], 3, "rotation")
        occluded = all(v == 0.0 for v in translation + rotation)
        orientation = None if occluded else euler_xyz_to_quaternion(*rotation)
    if record.get("occluded") is True:
        occluded = True
    obj = TrackedObject(name=name, translation=tuple(v * scale for v in translation),  # type: ignore[arg-type]
                        orientation=orientation, occluded=occluded)
    return TrackerFrame(frame_number=frame, objects=(obj,))


def _numbers(value, count: int, what: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != count or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{what} must be a list of {count} numbers")
    return tuple(float(v) for v in value)


def json_line(name: str, translation_m: Sequence[float] | None, frame: int | None = None) -> bytes:
    """One JSON-lines record (metres); None translation writes an occluded sample."""
    record: dict = {"name": name}
    if translation_m is None:
        record.update(translation=[0.0, 0.0, 0.0], occluded=True)
    else:
        record["translation"] = [float(v) for v in translation_m]
    if frame is not None:
        record["frame"] = frame
    return (json.dumps(record) + "\n").encode()


# ---------------------------------------------------------------------- rotations

def euler_xyz_to_quaternion(rx: float, ry: float, rz: float) -> Quat:
    """Intrinsic X-Y'-Z'' Euler angles (R = Rx Ry Rz, as Vicon's EulerXYZ) -> (x, y, z, w).

    Non-finite angles give a NaN quaternion (so the sample counts as non-finite)."""
    if not (math.isfinite(rx) and math.isfinite(ry) and math.isfinite(rz)):
        return (math.nan, math.nan, math.nan, math.nan)
    cx, sx = math.cos(rx / 2), math.sin(rx / 2)
    cy, sy = math.cos(ry / 2), math.sin(ry / 2)
    cz, sz = math.cos(rz / 2), math.sin(rz / 2)
    # q = qx * qy * qz
    return (sx * cy * cz + cx * sy * sz,
            cx * sy * cz - sx * cy * sz,
            cx * cy * sz + sx * sy * cz,
            cx * cy * cz - sx * sy * sz)


def _quaternion_from_matrix(m: Matrix) -> Quat:
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    trace = m00 + m11 + m22
    if trace > 0:
        s = math.sqrt(trace + 1.0) * 2
        return ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    if m00 > m11 and m00 > m22:
        s = math.sqrt(1.0 + m00 - m11 - m22) * 2
        return (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    if m11 > m22:
        s = math.sqrt(1.0 + m11 - m00 - m22) * 2
        return ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    s = math.sqrt(1.0 + m22 - m00 - m11) * 2
    return ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)


def _quaternion_multiply(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def _matmul(a: Matrix, b: Matrix) -> Matrix:
    return tuple(tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3))
                 for i in range(3))  # type: ignore[return-value]


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> Matrix:
    """R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return ((cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
            (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
            (-sp, cp * sr, cp * cr))


@dataclass(frozen=True)
class OperatorFrame:
    """Tracker axes -> operator frame: ``axis_map[i]`` names the tracker axis (with an
    optional sign) that becomes operator axis i; then a rotation by roll, pitch, yaw
    (degrees, R = Rz Ry Rx). Raises ValueError for a map that is not a proper rotation."""
    axis_map: tuple[str, str, str] = ("x", "y", "z")
    rotation_rpy_deg: Vec3 = (0.0, 0.0, 0.0)
    matrix: Matrix = field(init=False, repr=False, compare=False)
    quaternion: Quat = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if len(self.axis_map) != 3:
            raise ValueError(f"axis_map needs three entries, not {list(self.axis_map)}")
        rows = []
        used = set()
        for entry in self.axis_map:
            text = str(entry).strip().lower()
            sign = -1.0 if text.startswith("-") else 1.0
            axis = text.lstrip("+-")
            if axis not in ("x", "y", "z") or axis in used:
                raise ValueError(f"axis_map {list(self.axis_map)}: each of x, y, z once, "
                                 f"optionally signed (e.g. [y, x, -z])")
            used.add(axis)
            row = [0.0, 0.0, 0.0]
            row[("x", "y", "z").index(axis)] = sign
            rows.append(tuple(row))
        mapping: Matrix = (rows[0], rows[1], rows[2])  # type: ignore[assignment]
        if _determinant(mapping) < 0:
            raise ValueError(f"axis_map {list(self.axis_map)} mirrors the space (a left-handed "
                             f"frame); flip the sign of one axis")
        if len(self.rotation_rpy_deg) != 3 or not all(math.isfinite(v) for v in self.rotation_rpy_deg):
            raise ValueError(f"rotation_rpy_deg must be three finite numbers, not "
                             f"{list(self.rotation_rpy_deg)}")
        roll, pitch, yaw = (math.radians(v) for v in self.rotation_rpy_deg)
        matrix = _matmul(_rpy_matrix(roll, pitch, yaw), mapping)
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "quaternion", _quaternion_from_matrix(matrix))

    def position(self, tracker: Sequence[float]) -> Vec3:
        m = self.matrix
        x, y, z = tracker
        return (m[0][0] * x + m[0][1] * y + m[0][2] * z,
                m[1][0] * x + m[1][1] * y + m[1][2] * z,
                m[2][0] * x + m[2][1] * y + m[2][2] * z)

    def to_tracker(self, operator: Sequence[float]) -> Vec3:
        """The inverse of :meth:`position` (for simulators that write tracker data)."""
        m = self.matrix
        x, y, z = operator
        return (m[0][0] * x + m[1][0] * y + m[2][0] * z,
                m[0][1] * x + m[1][1] * y + m[2][1] * z,
                m[0][2] * x + m[1][2] * y + m[2][2] * z)

    def orientation(self, tracker: Quat) -> Quat:
        return _quaternion_multiply(self.quaternion, tracker)


def _determinant(m: Matrix) -> float:
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


# ---------------------------------------------------------------------------- relay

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
        for address in self.allowed_senders:
            _check_ipv4(address)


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
    published: int = 0
    rejected_sender: int = 0
    oversized: int = 0
    truncated: int = 0
    malformed: int = 0
    unknown_object: int = 0
    occluded: int = 0
    non_finite: int = 0
    #: Frames whose number did not advance (duplicates, reordering); dropped.
    stale_frame: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


class MocapRelay:
    """Datagrams in, operator-frame hand poses out; every drop is counted by its cause.

    ``handle(data, sender_ip, t_receive, json_format=False)`` returns the poses to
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
            stamp = self._stamp(frame.frame_number, t_receive)
            if stamp is None:
                counters.stale_frame += 1
                continue
            for obj in frame.objects:
                pose = self._pose(obj, stamp, t_receive)
                if pose is not None:
                    poses.append(pose)
        counters.published += len(poses)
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
    ParamSpec("interface", "127.0.0.1", "Address to bind (127.0.0.1 by default; the "
              "Vicon-facing interface on the robot).", read_only=True),
    ParamSpec("port", VICON_DEFAULT_PORT, "Vicon UDP Object Stream port; 0 picks a free port.",
              (0, 65535), read_only=True),
    ParamSpec("json_port", -1, "JSON-lines UDP port for other trackers; -1 disables, 0 picks "
              "a free port.", (-1, 65535), read_only=True),
    ParamSpec("left_object", "left_glove", "Tracker object name of the left glove."),
    ParamSpec("right_object", "right_glove", "Tracker object name of the right glove."),
    ParamSpec("allowed_senders", "", "Comma-separated sender IPs accepted; empty accepts any."),
    ParamSpec("axis_map", ["x", "y", "z"],
              "Operator axis i <- signed tracker axis axis_map[i], e.g. [y, x, -z]."),
    ParamSpec("rotation_rpy_deg", [0.0, 0.0, 0.0],
              "Rotation applied after axis_map: roll, pitch, yaw (deg)."),
    ParamSpec("max_datagram_bytes", 2048, "Larger datagrams are counted as oversized and "
              "dropped.", (16, 65535)),
    ParamSpec("stamp_source", "receive", "receive: arrival time; frame: first arrival + "
              "frame_number / frame_rate."),
    ParamSpec("frame_rate", 100.0, "Tracker frame rate (Hz) for stamp_source frame.",
              (1.0, 10000.0)),
    ParamSpec("stale_timeout", 0.5, "Warn when a hand has had no valid pose for this long (s).",
              (0.01, 60.0)),
    ParamSpec("frame_id", "operator", "frame_id of the published poses.", read_only=True),
    ParamSpec("qos_reliability", "best_effort", "best_effort (sensor data, default) or "
              "reliable.", read_only=True),
    ParamSpec("qos_depth", 5, "History depth of the pose publishers.", (1, 1000), read_only=True),
    ParamSpec("diagnostics_period", 1.0, "Period of /diagnostics and of the stale-hand check "
              "(s).", (0.05, 60.0), read_only=True),
)
RELAY_DEFAULTS: dict[str, object] = defaults(RELAY_PARAMETERS)


def relay_config_from_params(params: Mapping[str, object]) -> RelayConfig:
    """RelayConfig from mocap_relay_node's flat parameters (missing keys: defaults).
    Raises ValueError naming the bad value."""
    p = {**RELAY_DEFAULTS, **params}
    senders = tuple(s.strip() for s in str(p["allowed_senders"]).split(",") if s.strip())
    axis_map = tuple(str(a) for a in p["axis_map"])  # type: ignore[union-attr]
    rotation = tuple(float(v) for v in p["rotation_rpy_deg"])  # type: ignore[union-attr]
    return RelayConfig(
        objects={"left": str(p["left_object"]), "right": str(p["right_object"])},
        frame=OperatorFrame(axis_map, rotation),  # type: ignore[arg-type]
        allowed_senders=senders, max_datagram_bytes=int(p["max_datagram_bytes"]),  # type: ignore[arg-type]
        stamp_source=str(p["stamp_source"]), frame_rate=float(p["frame_rate"]),  # type: ignore[arg-type]
        stale_timeout=float(p["stale_timeout"]))  # type: ignore[arg-type]
