"""Profile ``morphogear``: byte-compatible with the MorphoGear STM32 firmware of today.

Frame (both directions): ``FF FF LEN CMD DATA... CHK``, LEN = len(DATA) + 2,
CHK = ~(LEN + CMD + sum(DATA)) & 0xFF; integers in DATA are uint16 little-endian
(the torque reply's are int16). Link: 921600 baud, 8N1. Firmware slots 0..3 are the
authors' limbs rf, lf, lh, rh; which of our limbs sits in which slot is configuration.

Joint angle ``a`` (radians) becomes whole degrees rounded half away from zero, then the
servo value ``c - a`` (shoulder), ``c + a`` (upper arm), ``c - a`` (forearm) or
``c_ax + a`` (gripper) with ``c`` the per-slot calibration constant.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from functools import cached_property
from typing import Mapping, Sequence

from firmware_bridge.codec import DecoderCounts, Frame
from firmware_bridge.joints import (LIMB_KINDS, LIMBS, JointLimits, LimitError, joint_name,
                                   split_joint_name)
from firmware_bridge.servo import round_half_away

HEADER = b"\xff\xff"
BAUD = 921600

SET_MX = 0x01
SET_AX = 0x02
SET_SPEEDS = 0x03
READ_TORQUES = 0x04
TORQUE_ENABLE = 0x05
REBOOT = 0x06
COMMAND_NAMES = {SET_MX: "set_mx", SET_AX: "set_ax", SET_SPEEDS: "set_speeds",
                 READ_TORQUES: "read_torques", TORQUE_ENABLE: "torque_enable", REBOOT: "reboot"}

#: DATA lengths a frame of each command may have: requests, and the torque reply (32).
#: A bare acknowledgement (LEN 2) is valid for any command byte, as the host accepts it.
DATA_LENGTHS: Mapping[int, frozenset[int]] = {
    SET_MX: frozenset({24}), SET_AX: frozenset({8}), SET_SPEEDS: frozenset({32}),
    READ_TORQUES: frozenset({0, 32}), TORQUE_ENABLE: frozenset({0}), REBOOT: frozenset({0}),
}
MAX_FRAME = 2 + 1 + 1 + 32 + 1

#: The authors' calibration constants per firmware slot (rf, lf, lh, rh):
#: (shoulder, upper arm, forearm), whole degrees.
DEFAULT_MX_CONSTANTS: tuple[tuple[int, int, int], ...] = (
    (246, 181, 180), (228, 180, 146), (228, 177, 180), (238, 178, 187))
#: Gripper (AX-12A) constant: its centre of 0..300 deg (the reference gives no value).
DEFAULT_AX_CONSTANT = 150
DEFAULT_SLOTS: Mapping[str, int] = {limb: index for index, limb in enumerate(LIMBS)}
MX_SPEED_STARTUP = 120
AX_SPEED_STARTUP = 0
#: DATA offsets of each slot's upper-arm (MX-106) load in the 0x04 reply.
UPPER_ARM_LOAD_OFFSETS = (2, 8, 14, 20)
#: Whole-degree ranges a servo accepts (MX 0..360, AX-12A 0..300).
MX_DEGREE_RANGE = (0, 360)
AX_DEGREE_RANGE = (0, 300)
_MX_SIGNS = {"shoulder": -1, "upper_arm": 1, "forearm": -1}


def checksum(length: int, cmd: int, data: bytes) -> int:
    return ~(length + cmd + sum(data)) & 0xFF


def encode_frame(cmd: int, data: bytes = b"") -> bytes:
    length = len(data) + 2
    if length > 255:
        raise ValueError(f"DATA of {len(data)} bytes does not fit a morphogear frame")
    return HEADER + bytes((length, cmd)) + data + bytes((checksum(length, cmd, data),))


def _uint16s(values: Sequence[int]) -> bytes:
    for value in values:
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"{value} does not fit a uint16")
    return struct.pack(f"<{len(values)}H", *values)


def reply_ack(cmd: int) -> bytes:
    """The firmware's 5-byte acknowledgement ``FF FF 02 CMD CHK``."""
    return encode_frame(cmd)


def torque_reply(loads: Sequence[int]) -> bytes:
    if len(loads) != 16:
        raise ValueError("a torque reply carries 16 loads")
    return encode_frame(READ_TORQUES, struct.pack("<16h", *loads))


def degrees(angle: float) -> int:
    """Radians -> whole degrees, halves away from zero."""
    return round_half_away(math.degrees(angle))


@dataclass(frozen=True)
class MorphogearCalibration:
    """Slot mapping and calibration constants; see the module docstring."""

    slots: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_SLOTS))
    mx_constants: tuple[tuple[int, int, int], ...] = DEFAULT_MX_CONSTANTS
    ax_constants: tuple[int, ...] = (DEFAULT_AX_CONSTANT,) * 4
    #: The 16 joints in the order of the 0x03 speeds frame (12 MX, then 4 AX).
    speed_order: tuple[str, ...] = ()

    def __post_init__(self):
        if sorted(self.slots.values()) != [0, 1, 2, 3] or set(self.slots) != set(LIMBS):
            raise ValueError(f"slots must map each of {LIMBS} to one of 0..3, got {dict(self.slots)}")
        if len(self.mx_constants) != 4 or any(len(c) != 3 for c in self.mx_constants):
            raise ValueError("mx_constants needs 3 constants for each of 4 slots")
        if len(self.ax_constants) != 4:
            raise ValueError("ax_constants needs one constant for each of 4 slots")
        if not self.speed_order:
            object.__setattr__(self, "speed_order", self.default_speed_order())
        elif sorted(self.speed_order) != sorted(self.default_speed_order()):
            raise ValueError("speed_order must list each of the 16 joints once")

    @cached_property
    def limb_of_slot(self) -> tuple[str, ...]:
        inverse = {slot: limb for limb, slot in self.slots.items()}
        return tuple(inverse[slot] for slot in range(4))

    def default_speed_order(self) -> tuple[str, ...]:
        limbs = self.limb_of_slot
        return tuple(joint_name(l, k) for l in limbs for k in LIMB_KINDS) + tuple(
            joint_name(l, "gripper") for l in limbs)

    @cached_property
    def mx_joints(self) -> tuple[str, ...]:
        """The 12 joints of a 0x01 frame, in wire order."""
        return tuple(joint_name(l, k) for l in self.limb_of_slot for k in LIMB_KINDS)

    @cached_property
    def ax_joints(self) -> tuple[str, ...]:
        return tuple(joint_name(l, "gripper") for l in self.limb_of_slot)

    @cached_property
    def _conversions(self) -> dict[str, tuple[int, int, tuple[int, int]]]:
        """Per joint: (constant c, sign of the angle, the servo's degree range)."""
        table = {}
        for limb, slot in self.slots.items():
            for index, kind in enumerate(LIMB_KINDS):
                table[joint_name(limb, kind)] = (self.mx_constants[slot][index], _MX_SIGNS[kind],
                                                 MX_DEGREE_RANGE)
            table[joint_name(limb, "gripper")] = (self.ax_constants[slot], 1, AX_DEGREE_RANGE)
        return table

    def servo_value(self, joint: str, angle: float, limits: JointLimits) -> int:
        """The whole-degree servo value for one joint; LimitError if the goal is outside
        the joint's limits or the value outside the servo's range."""
        limits.check(joint, angle)
        return self.servo_value_within_limits(joint, angle)

    def servo_value_within_limits(self, joint: str, angle: float) -> int:
        """:meth:`servo_value` for a goal already checked against the joint limits (the
        bridge checks a whole message first); LimitError if outside the servo's range."""
        return self.servo_values_within_limits({joint: angle})[joint]

    def servo_values_within_limits(self, goals: Mapping[str, float]) -> dict[str, int]:
        """:meth:`servo_value_within_limits` of each goal, in order (the first bad one
        raises)."""
        conversions = self._conversions
        values = {}
        for joint, angle in goals.items():
            conversion = conversions.get(joint)
            if conversion is None:
                split_joint_name(joint)  # ValueError: unknown joint
                raise ValueError(f"unknown joint {joint!r}")
            constant, sign, bounds = conversion
            value = constant + sign * degrees(angle)
            if not bounds[0] <= value <= bounds[1]:
                _check_range(joint, value, bounds)
            values[joint] = value
        return values

    def _values(self, joints: Sequence[str], goals: Mapping[str, float], limits: JointLimits,
                frame: str) -> list[int]:
        for name in joints:
            if name not in goals:
                raise LimitError(name, f"missing (a {frame} frame carries {len(joints)} joints)")
        return [self.servo_value(name, goals[name], limits) for name in joints]

    def mx_values(self, goals: Mapping[str, float], limits: JointLimits) -> list[int]:
        """The 12 servo values of a 0x01 frame; LimitError names a missing or bad joint."""
        return self._values(self.mx_joints, goals, limits, "0x01")

    def ax_values(self, goals: Mapping[str, float], limits: JointLimits) -> list[int]:
        """The 4 servo values of a 0x02 frame; LimitError names a missing or bad gripper."""
        return self._values(self.ax_joints, goals, limits, "0x02")

    def angles_from_mx(self, values: Sequence[int]) -> dict[str, float]:
        """Joint angles (radians) a 0x01 frame's values stand for (inverse of mx_values)."""
        angles = {}
        for slot, limb in enumerate(self.limb_of_slot):
            for index, kind in enumerate(LIMB_KINDS):
                a = (values[slot * 3 + index] - self.mx_constants[slot][index]) * _MX_SIGNS[kind]
                angles[joint_name(limb, kind)] = math.radians(a)
        return angles

    def angles_from_ax(self, values: Sequence[int]) -> dict[str, float]:
        return {name: math.radians(values[slot] - self.ax_constants[slot])
                for slot, name in enumerate(self.ax_joints)}


def _check_range(joint: str, value: int, bounds: tuple[int, int]) -> None:
    if not bounds[0] <= value <= bounds[1]:
        raise LimitError(joint, f"servo value {value} deg is outside {bounds[0]}..{bounds[1]} "
                                f"(check the calibration constant)")


def encode_mx(values: Sequence[int]) -> bytes:
    if len(values) != 12:
        raise ValueError("a 0x01 frame carries 12 MX values")
    return encode_frame(SET_MX, _uint16s(values))


def encode_ax(values: Sequence[int]) -> bytes:
    if len(values) != 4:
        raise ValueError("a 0x02 frame carries 4 AX values")
    return encode_frame(SET_AX, _uint16s(values))


def encode_speeds(values: Sequence[int]) -> bytes:
    if len(values) != 16:
        raise ValueError("a 0x03 frame carries 16 speeds")
    return encode_frame(SET_SPEEDS, _uint16s(values))


def encode_goals(goals: Mapping[str, float], calibration: MorphogearCalibration,
                 limits: JointLimits) -> list[bytes]:
    """The frames for ``goals`` in transmission order: 0x01 (all 12 limb joints, required),
    then 0x02 when any gripper is given (then all 4 are required). LimitError first."""
    limits.check_all(goals)
    frames = [encode_mx(calibration.mx_values(goals, limits))]
    if any(name in goals for name in calibration.ax_joints):
        frames.append(encode_ax(calibration.ax_values(goals, limits)))
    return frames


def startup_frames(calibration: MorphogearCalibration, mx_speed: int = MX_SPEED_STARTUP,
                   ax_speed: int = AX_SPEED_STARTUP) -> list[tuple[float, bytes]]:
    """(delay after the previous frame in seconds, frame): reboot, 0.5 s, speeds, 0.5 s,
    torque enable, as the authors' host does."""
    ax = set(calibration.ax_joints)
    speeds = [ax_speed if name in ax else mx_speed for name in calibration.speed_order]
    return [(0.0, encode_frame(REBOOT)), (0.5, encode_speeds(speeds)),
            (0.5, encode_frame(TORQUE_ENABLE))]


def upper_arm_sign() -> int:
    """+1: an upper arm's servo value grows with its angle (value = c + angle)."""
    return _MX_SIGNS["upper_arm"]


def upper_arm_loads(frame: Frame, calibration: MorphogearCalibration) -> dict[str, int]:
    """Signed upper-arm loads from a 32-byte 0x04 reply, by joint name."""
    return {joint_name(limb, "upper_arm"): struct.unpack_from("<h", frame.data, offset)[0]
            for limb, offset in zip(calibration.limb_of_slot, UPPER_ARM_LOAD_OFFSETS)}


#: The LEN values a frame of each command may have (DATA_LENGTHS + 2; 2 for any command).
_ACK_LEN = frozenset({2})
_LENS = {cmd: frozenset(n + 2 for n in lengths) | _ACK_LEN for cmd, lengths in DATA_LENGTHS.items()}


class Decoder:
    """Incremental decoder: ``feed(bytes)`` returns the complete valid frames found so far.

    Never raises. A candidate needs the header, a LEN allowed for its CMD (see
    DATA_LENGTHS; LEN 2 always) and a matching checksum; otherwise one byte is dropped
    and the search restarts there, so a good frame after garbage is never lost.
    """

    def __init__(self):
        self.buffer = bytearray()
        self.counts = DecoderCounts()

    def feed(self, data: bytes) -> list[Frame]:
        buffer = self.buffer
        buffer += data
        frames = []
        counts = self.counts
        while buffer:  # (an empty buffer has nothing to find or discard)
            start = buffer.find(HEADER)
            if start < 0:
                # Keep a trailing FF: it may be the first byte of the next header.
                keep = 1 if buffer[-1:] == b"\xff" else 0
                counts.bytes_discarded += len(buffer) - keep
                del buffer[:len(buffer) - keep]
                break
            if start:
                counts.bytes_discarded += start
                del buffer[:start]
            if len(buffer) < 4:
                break
            length, cmd = buffer[2], buffer[3]
            if length not in _LENS.get(cmd, _ACK_LEN):
                counts.bytes_discarded += 1
                del buffer[:1]
                continue
            end = length + 3
            if len(buffer) < end:
                break
            data_bytes = bytes(buffer[4:end - 1]) if length > 2 else b""
            if buffer[end - 1] != checksum(length, cmd, data_bytes):
                counts.checksum_errors += 1
                counts.bytes_discarded += 1
                del buffer[:1]
                continue
            frames.append(Frame(cmd, data_bytes))
            counts.frames += 1
            del buffer[:end]
        return frames


def describe(frame: Frame, calibration: MorphogearCalibration | None = None) -> str:
    """One human line for a frame (``morphoarms frames decode``)."""
    name = COMMAND_NAMES.get(frame.cmd, f"0x{frame.cmd:02x}")
    n = len(frame.data)
    if n == 0:
        return f"{name} (empty: a request, or the firmware's acknowledgement)"
    if frame.cmd == READ_TORQUES:
        return f"{name} reply: loads {list(struct.unpack('<16h', frame.data))}"
    values = list(struct.unpack(f"<{n // 2}H", frame.data))
    text = f"{name}: values {values}"
    if calibration is not None and frame.cmd == SET_MX:
        angles = calibration.angles_from_mx(values)
        text += " = " + ", ".join(f"{k} {math.degrees(v):+.0f} deg" for k, v in angles.items())
    elif calibration is not None and frame.cmd == SET_AX:
        angles = calibration.angles_from_ax(values)
        text += " = " + ", ".join(f"{k} {math.degrees(v):+.0f} deg" for k, v in angles.items())
    return text
