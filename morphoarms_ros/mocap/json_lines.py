"""JSON lines (for other trackers): each line of a datagram is one object::

    {"name": "right_glove", "translation": [x, y, z], "units": "mm" | "m" (default "m"),
     "frame": 123 (optional), "rotation": [rx, ry, rz] (Euler XYZ, rad, optional)
     | "quaternion": [x, y, z, w] (optional), "occluded": true (optional)}
"""
from __future__ import annotations

import json
import math
from typing import Mapping, Sequence

from morphoarms_ros.mocap.rotations import euler_xyz_to_quaternion
from morphoarms_ros.mocap.samples import MalformedDatagram, Quat, TrackedObject, TrackerFrame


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
        except (ValueError, TypeError, KeyError, OverflowError) as exc:
            raise MalformedDatagram("malformed", f"JSON line {number}: {exc}") from None
        except RecursionError:
            raise MalformedDatagram("malformed", f"JSON line {number}: nested too deeply") from None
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
    if frame is not None and (not isinstance(frame, int) or isinstance(frame, bool) or frame < 0
                              or frame >= 2 ** 63):
        raise ValueError("frame must be a non-negative integer below 2^63")
    orientation: Quat | None = None
    occluded = False
    if "quaternion" in record:
        x, y, z, w = _numbers(record["quaternion"], 4, "quaternion")
        norm = math.hypot(x, y, z, w)   # no overflow: 1e308 components still normalise
        if not math.isfinite(norm):
            raise ValueError("quaternion must be finite")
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
