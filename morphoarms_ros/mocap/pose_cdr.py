"""geometry_msgs/PoseStamped read straight from its little-endian CDR bytes (what rclpy
publishes and rosbag2 records): the stamp, the frame and the position, without building
the six message objects a deserialisation makes. A replay reads every recorded pose this
way, and gesture_node every pose it receives."""
from __future__ import annotations

import struct

_STAMP_AND_LENGTH = struct.Struct("<iII")
_POSITION = struct.Struct("<3d")
#: The encapsulation header, the stamp and the frame's length.
_HEAD = 4 + 12
#: Position and orientation: seven doubles.
_POSE_BYTES = 56


def _position_offset(raw: bytes, length: int) -> int:
    offset = _HEAD + length
    return offset + (-(offset - 4)) % 8  # CDR aligns doubles to 8 from the payload's start


def decode_pose_fast(raw: bytes) -> tuple[int, tuple[float, float, float]] | None:
    """(stamp nanoseconds, position) from little-endian CDR PoseStamped; None if it is not
    that layout (the caller then deserialises it the ordinary way)."""
    if len(raw) < _HEAD or raw[1] != 0x01:
        return None
    sec, nanosec, length = _STAMP_AND_LENGTH.unpack_from(raw, 4)
    offset = _position_offset(raw, length)
    if offset + _POSE_BYTES > len(raw):
        return None
    return sec * 1_000_000_000 + nanosec, _POSITION.unpack_from(raw, offset)


def decode_pose_stamped(raw: bytes) -> tuple[int, int, str, tuple[float, float, float]] | None:
    """(stamp sec, stamp nanosec, frame_id, position) from little-endian CDR PoseStamped;
    None if it is not that layout or its frame is not a NUL-terminated UTF-8 string."""
    if len(raw) < _HEAD or raw[1] != 0x01:
        return None
    sec, nanosec, length = _STAMP_AND_LENGTH.unpack_from(raw, 4)
    offset = _position_offset(raw, length)
    if length < 1 or offset + _POSE_BYTES > len(raw) or raw[_HEAD + length - 1] != 0:
        return None
    try:
        frame_id = raw[_HEAD:_HEAD + length - 1].decode()
    except UnicodeDecodeError:
        return None
    return sec, nanosec, frame_id, _POSITION.unpack_from(raw, offset)
