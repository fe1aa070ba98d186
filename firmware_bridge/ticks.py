"""Profile ``ticks``: our protocol for a new STM32 firmware (specified in docs/protocol.md).

Frame: ``A5 5A CMD SEQ LEN PAYLOAD[LEN] CRC_L CRC_H``. CRC-16/CCITT-FALSE (polynomial
0x1021, initial 0xFFFF, not reflected, no final xor) over CMD through the payload, low
byte first. SEQ is a wrapping uint8 the host increments per
frame; a reply carries the SEQ of the frame it answers. Integers are little-endian.

Host -> STM32: GOAL (mask u16, then one u16 tick per set bit, servo id = bit + 1),
HEARTBEAT, TORQUE (u8 0/1), REBOOT, SPEEDS (mask u16 + u16 Moving Speed per set bit),
WATCHDOG (hold_ms u16, torque_off_ms u16). STM32 -> host: STATUS (flags u8, rx_errors
u8, 16 x u16 present position, 16 x u8 Dynamixel error byte) in answer to every frame.
"""
from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from typing import Mapping, Sequence

from firmware_bridge.codec import DecoderCounts, Frame

SYNC = b"\xa5\x5a"
SERVOS = 16

GOAL = 0x10
HEARTBEAT = 0x11
TORQUE = 0x12
REBOOT = 0x13
SPEEDS = 0x14
WATCHDOG = 0x15
STATUS = 0x80
COMMAND_NAMES = {GOAL: "goal", HEARTBEAT: "heartbeat", TORQUE: "torque", REBOOT: "reboot",
                 SPEEDS: "speeds", WATCHDOG: "watchdog", STATUS: "status"}

#: STATUS flags.
FLAG_TORQUE_ON = 0x01
FLAG_WATCHDOG_HOLD = 0x02
FLAG_WATCHDOG_TORQUE_OFF = 0x04
FLAG_REJECTED = 0x08  # the answered frame was refused (bad payload, unknown command)

STATUS_LENGTH = 2 + 2 * SERVOS + SERVOS
OVERHEAD = 7
MAX_FRAME = OVERHEAD + 2 + 2 * SERVOS + SERVOS


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, not reflected, no final xor;
    crc16(b"123456789") == 0x29B1. (binascii's C implementation of the same CRC.)"""
    return binascii.crc_hqx(data, crc)


def _masked_length(payload: bytes | bytearray, per_servo: int) -> int | None:
    if len(payload) < 2:
        return None
    mask = payload[0] | payload[1] << 8
    return 2 + per_servo * bin(mask).count("1")


_FIXED_LENGTHS = {HEARTBEAT: 0, REBOOT: 0, TORQUE: 1, WATCHDOG: 4, STATUS: STATUS_LENGTH}


def payload_is_valid(cmd: int, payload: bytes | bytearray) -> bool:
    n = len(payload)
    if cmd in (GOAL, SPEEDS):
        return n >= 2 and _masked_length(payload, 2) == n
    if cmd in (HEARTBEAT, REBOOT):
        return n == 0
    if cmd == TORQUE:
        return n == 1 and payload[0] in (0, 1)
    if cmd == WATCHDOG:
        return n == 4
    if cmd == STATUS:
        return n == STATUS_LENGTH
    return False


def encode_frame(cmd: int, seq: int, payload: bytes = b"") -> bytes:
    if not 0 <= len(payload) <= 255:
        raise ValueError("a ticks payload holds at most 255 bytes")
    body = bytes((cmd, seq & 0xFF, len(payload))) + payload
    crc = crc16(body)
    return SYNC + body + bytes((crc & 0xFF, crc >> 8))


def _masked(values: Mapping[int, int]) -> bytes:
    mask = 0
    for servo_id, value in values.items():
        if not 1 <= servo_id <= SERVOS:
            raise ValueError(f"servo id {servo_id} is not in 1..{SERVOS}")
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"servo {servo_id}: {value} does not fit a uint16")
        mask |= 1 << (servo_id - 1)
    ordered = [values[i] for i in range(1, SERVOS + 1) if i in values]
    return struct.pack(f"<H{len(ordered)}H", mask, *ordered)


def _unmasked(payload: bytes) -> dict[int, int]:
    mask = payload[0] | payload[1] << 8
    ids = [i + 1 for i in range(SERVOS) if mask >> i & 1]
    values = struct.unpack_from(f"<{len(ids)}H", payload, 2)
    return dict(zip(ids, values))


def encode_goal(ticks: Mapping[int, int], seq: int) -> bytes:
    """GOAL for {servo_id: tick}; 16 servos make a 41-byte frame."""
    return encode_frame(GOAL, seq, _masked(ticks))


def encode_speeds(speeds: Mapping[int, int], seq: int) -> bytes:
    return encode_frame(SPEEDS, seq, _masked(speeds))


def encode_heartbeat(seq: int) -> bytes:
    return encode_frame(HEARTBEAT, seq)


def encode_torque(enable: bool, seq: int) -> bytes:
    return encode_frame(TORQUE, seq, bytes((1 if enable else 0,)))


def encode_reboot(seq: int) -> bytes:
    return encode_frame(REBOOT, seq)


def encode_watchdog(hold_s: float, torque_off_s: float, seq: int) -> bytes:
    hold_ms, off_ms = round(hold_s * 1000), round(torque_off_s * 1000)
    if not (0 <= hold_ms <= off_ms <= 0xFFFF):
        raise ValueError("watchdog needs 0 <= hold <= torque_off <= 65.535 s")
    return encode_frame(WATCHDOG, seq, struct.pack("<HH", hold_ms, off_ms))


@dataclass(frozen=True)
class Status:
    """A decoded STATUS reply."""

    ack_seq: int
    flags: int
    rx_errors: int
    present: tuple[int, ...]   # ticks, servo id 1..16 at index 0..15
    errors: tuple[int, ...]    # Dynamixel error byte per servo


def encode_status(ack_seq: int, flags: int, rx_errors: int, present: Sequence[int],
                  errors: Sequence[int]) -> bytes:
    if len(present) != SERVOS or len(errors) != SERVOS:
        raise ValueError(f"a status carries {SERVOS} positions and {SERVOS} error bytes")
    payload = struct.pack(f"<BB{SERVOS}H{SERVOS}B", flags & 0xFF, rx_errors & 0xFF,
                          *present, *errors)
    return encode_frame(STATUS, ack_seq, payload)


def parse_status(frame: Frame) -> Status:
    fields = struct.unpack(f"<BB{SERVOS}H{SERVOS}B", frame.data)
    return Status(ack_seq=frame.seq or 0, flags=fields[0], rx_errors=fields[1],
                  present=tuple(fields[2:2 + SERVOS]), errors=tuple(fields[2 + SERVOS:]))


def goal_ticks(frame: Frame) -> dict[int, int]:
    return _unmasked(frame.data)


def speeds_of(frame: Frame) -> dict[int, int]:
    return _unmasked(frame.data)


#: Every (CMD, LEN) pair a frame can have: a masked command's mask and two bytes per servo
#: (at most all of them), the others their fixed length.
_PLAUSIBLE = frozenset([(cmd, length) for cmd in (GOAL, SPEEDS)
                        for length in range(2, 2 + 2 * SERVOS + 1, 2)]
                       + list(_FIXED_LENGTHS.items()))


class Decoder:
    """Incremental decoder: ``feed(bytes)`` returns the complete valid frames found so far.

    Never raises. A candidate needs the sync, a known command whose LEN fits it (a mask's
    bit count fixes a GOAL's length) and a matching CRC; otherwise one byte is dropped and
    the search restarts there, so a good frame after garbage is never lost.
    """

    def __init__(self):
        self.buffer = bytearray()
        self.counts = DecoderCounts()

    def feed(self, data: bytes) -> list[Frame]:
        buffer = self.buffer
        buffer += data
        frames = []
        counts = self.counts
        while True:
            start = buffer.find(SYNC)
            if start < 0:
                keep = 1 if buffer[-1:] == SYNC[:1] else 0
                counts.bytes_discarded += len(buffer) - keep
                del buffer[:len(buffer) - keep]
                break
            if start:
                counts.bytes_discarded += start
                del buffer[:start]
            if len(buffer) < 5:
                break
            cmd, seq, length = buffer[2], buffer[3], buffer[4]
            if (cmd, length) not in _PLAUSIBLE or (
                    len(buffer) >= 7 and cmd in (GOAL, SPEEDS)
                    and _masked_length(buffer[5:7], 2) != length):
                counts.bytes_discarded += 1
                del buffer[:1]
                continue
            end = 5 + length + 2
            if len(buffer) < end:
                break
            payload = bytes(buffer[5:5 + length])
            crc = buffer[end - 2] | buffer[end - 1] << 8
            # binascii.crc_hqx is crc16(). Of payload_is_valid only a TORQUE's value is
            # left to check: _PLAUSIBLE fixed the other lengths, the mask a GOAL's.
            if crc != binascii.crc_hqx(buffer[2:5 + length], 0xFFFF) or (
                    cmd == TORQUE and payload[0] > 1):
                counts.checksum_errors += 1
                counts.bytes_discarded += 1
                del buffer[:1]
                continue
            frames.append(Frame(cmd, payload, seq))
            counts.frames += 1
            del buffer[:end]
        return frames


def describe(frame: Frame) -> str:
    name = COMMAND_NAMES.get(frame.cmd, f"0x{frame.cmd:02x}")
    head = f"{name} seq {frame.seq}"
    if frame.cmd in (GOAL, SPEEDS):
        return f"{head}: " + ", ".join(f"id {i}={v}" for i, v in _unmasked(frame.data).items())
    if frame.cmd == TORQUE:
        return f"{head}: {'on' if frame.data[0] else 'off'}"
    if frame.cmd == WATCHDOG:
        hold, off = struct.unpack("<HH", frame.data)
        return f"{head}: hold after {hold} ms, torque off after {off} ms"
    if frame.cmd == STATUS:
        status = parse_status(frame)
        return (f"status acks seq {status.ack_seq}: flags 0x{status.flags:02x}, rx_errors "
                f"{status.rx_errors}, present {list(status.present)}, errors {list(status.errors)}")
    return head
