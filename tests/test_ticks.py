"""Profile ticks: the CRC, every hex test vector of docs/protocol.md, the decoder."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from firmware_bridge import ticks
from firmware_bridge.joints import stance_pose
from firmware_bridge.link import BridgeConfig

DOC = Path(__file__).resolve().parent.parent / "docs" / "protocol.md"


def bitwise_crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE computed bit by bit, as a firmware without a table would."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_is_crc16_ccitt_false():
    assert ticks.crc16(b"123456789") == 0x29B1  # the catalogued check value
    assert bitwise_crc16(b"123456789") == 0x29B1
    assert ticks.crc16(b"") == 0xFFFF
    for data in (b"\x00", b"\x10\x03\x22\xff\xff", bytes(range(256))):
        assert ticks.crc16(data) == bitwise_crc16(data)


STANCE_TICKS = BridgeConfig.from_params({}).ticks.goal_ticks(stance_pose())

#: name -> (frame bytes from the encoder, expected hex). The same table is in docs/protocol.md.
VECTORS = {
    "heartbeat seq 0": (ticks.encode_heartbeat(0), "a55a110000cfb8"),
    "torque on seq 1": (ticks.encode_torque(True, 1), "a55a120101012f66"),
    "torque off seq 42": (ticks.encode_torque(False, 42), "a55a122a01003900"),
    "watchdog 300/2000 ms seq 2": (ticks.encode_watchdog(0.3, 2.0, 2), "a55a1502042c01d007d897"),
    "goal stance seq 3": (ticks.encode_goal(STANCE_TICKS, 3),
                          "a55a100322ffff0008ab06550500020008ab06550500020008ab0655050002"
                          "0008ab0655050002aea9"),
    "goal id 5 = 2048 seq 4": (ticks.encode_goal({5: 2048}, 4), "a55a10040410000008bdd3"),
    "reboot seq 7": (ticks.encode_reboot(7), "a55a130700384f"),
    "speeds seq 5": (ticks.encode_speeds({i: 0 if i % 4 == 0 else 120 for i in range(1, 17)}, 5),
                     "a55a140522ffff78007800780000007800780078000000780078007800000078007800"
                     "78000000e74b"),
    "status ack 3": (ticks.encode_status(3, 0x01, 0, [2048] * 12 + [512] * 4, [0] * 16),
                     "a55a8003320100" + "0008" * 12 + "0002" * 4 + "00" * 16 + "9b05"),
    "status ack 255 errors": (ticks.encode_status(0xFF, 0x07, 2, [2048] * 16, [0, 2] + [0] * 14),
                              "a55a80ff320702" + "0008" * 16 + "0002" + "00" * 14 + "b75d"),
}


@pytest.mark.parametrize("name", list(VECTORS))
def test_vector(name):
    frame, expected = VECTORS[name]
    assert frame.hex() == expected
    assert bitwise_crc16(frame[2:-2]) == int.from_bytes(frame[-2:], "little")
    decoded = ticks.Decoder().feed(frame)
    assert len(decoded) == 1 and decoded[0].cmd == frame[2] and decoded[0].seq == frame[3]


def test_every_vector_is_in_the_protocol_doc():
    text = re.sub(r"\s+", "", DOC.read_text().lower())
    for name, (_, expected) in VECTORS.items():
        assert expected in text, f"vector {name!r} missing from docs/protocol.md"


def test_stance_goal_values():
    # upper arm -30 deg = 2048 - 341.33 -> 1707; forearm -60 deg -> 1365; AX gripper 0 -> 512.
    assert [STANCE_TICKS[i] for i in (1, 2, 3, 4)] == [2048, 1707, 1365, 512]
    assert len(ticks.encode_goal(STANCE_TICKS, 0)) == 41


def test_status_round_trip():
    frame = ticks.encode_status(9, ticks.FLAG_WATCHDOG_HOLD, 3, list(range(100, 116)),
                                [0] * 15 + [0x20])
    status = ticks.parse_status(ticks.Decoder().feed(frame)[0])
    assert status.ack_seq == 9 and status.flags == ticks.FLAG_WATCHDOG_HOLD
    assert status.rx_errors == 3 and status.present == tuple(range(100, 116))
    assert status.errors[-1] == 0x20


def test_decoder_refuses_a_goal_whose_mask_disagrees_with_its_length():
    body = bytes((ticks.GOAL, 0, 4)) + b"\x03\x00\x00\x08"  # mask says 2 servos, 1 given
    crc = ticks.crc16(body)
    frame = ticks.SYNC + body + bytes((crc & 0xFF, crc >> 8))
    decoder = ticks.Decoder()
    assert decoder.feed(frame + ticks.encode_heartbeat(1)) == [ticks.Frame(ticks.HEARTBEAT, b"", 1)]
    assert decoder.counts.bytes_discarded == len(frame)


def test_the_decoder_knows_every_length_a_frame_can_have_and_no_other():
    masked = {length for cmd, length in ticks._PLAUSIBLE if cmd == ticks.GOAL}
    assert masked == set(range(2, 2 + 2 * ticks.SERVOS + 1, 2))
    assert {length for cmd, length in ticks._PLAUSIBLE if cmd == ticks.SPEEDS} == masked
    for cmd, length in ((ticks.HEARTBEAT, 0), (ticks.REBOOT, 0), (ticks.TORQUE, 1),
                        (ticks.WATCHDOG, 4), (ticks.STATUS, ticks.STATUS_LENGTH)):
        assert {n for c, n in ticks._PLAUSIBLE if c == cmd} == {length}
    known = {ticks.GOAL, ticks.SPEEDS, ticks.HEARTBEAT, ticks.REBOOT, ticks.TORQUE,
             ticks.WATCHDOG, ticks.STATUS}
    assert {cmd for cmd, _ in ticks._PLAUSIBLE} == known
    every_servo = ticks.encode_goal({servo: 512 for servo in range(1, ticks.SERVOS + 1)}, 3)
    assert ticks.Decoder().feed(every_servo)[0].cmd == ticks.GOAL


def test_encoder_refuses_bad_values():
    with pytest.raises(ValueError):
        ticks.encode_goal({17: 0}, 0)
    with pytest.raises(ValueError):
        ticks.encode_goal({1: 70000}, 0)
    with pytest.raises(ValueError):
        ticks.encode_watchdog(3.0, 2.0, 0)
