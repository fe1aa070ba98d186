"""Profile morphogear: byte vectors computed by hand from the frame rule, the angle mapping."""
from __future__ import annotations

import math
import re
import struct
from pathlib import Path

import pytest

from firmware_bridge import morphogear as mg
from firmware_bridge.joints import JointLimits, LimitError, stance_pose

LIMITS = JointLimits()
CAL = mg.MorphogearCalibration()


def test_empty_command_frames_match_the_checksum_rule():
    # CHK = ~(LEN + CMD) & 0xFF with LEN = 2: 0x05 -> ~7 = 0xF8, 0x06 -> 0xF7, 0x04 -> 0xF9.
    assert mg.encode_frame(mg.TORQUE_ENABLE) == bytes.fromhex("ffff0205f8")
    assert mg.encode_frame(mg.REBOOT) == bytes.fromhex("ffff0206f7")
    assert mg.encode_frame(mg.READ_TORQUES) == bytes.fromhex("ffff0204f9")


def test_stance_mx_frame_by_hand():
    # Slot 0 (front) (246, 181, 180): shoulder 246 - 0, upper arm 181 + (-30), forearm
    # 180 - (-60); the other slots likewise. Low bytes sum to 2469, + LEN 26 + CMD 1 = 2496
    # = 0x9C0 -> ~0xC0 = 0x3F.
    values = [246, 151, 240, 228, 150, 206, 228, 147, 240, 238, 148, 247]
    expected = b"\xff\xff\x1a\x01" + struct.pack("<12H", *values) + b"\x3f"
    frames = mg.encode_goals(stance_pose(), CAL, LIMITS)
    assert frames[0] == expected
    # Grippers at 0 -> 150 each: 600 + 10 + 2 = 612 = 0x264 -> ~0x64 = 0x9B.
    assert frames[1] == bytes.fromhex("ffff0a0296009600960096009b")


def test_ax_frame_only_when_grippers_are_given():
    goals = {k: v for k, v in stance_pose().items() if not k.endswith("gripper")}
    assert len(mg.encode_goals(goals, CAL, LIMITS)) == 1


def test_whole_degrees_round_half_away_from_zero():
    assert mg.degrees(math.radians(0.5)) == 1
    assert mg.degrees(math.radians(-0.5)) == -1
    assert mg.degrees(math.radians(2.4999)) == 2
    assert mg.degrees(math.radians(-2.5)) == -3
    goals = stance_pose()
    goals["front_shoulder"] = math.radians(10.5)     # 246 - 11
    goals["front_upper_arm"] = math.radians(-20.5)   # 181 - 21
    goals["front_forearm"] = math.radians(-44.5)     # 180 + 45
    values = CAL.mx_values(goals, LIMITS)
    assert values[:3] == [235, 160, 225]


def test_slot_mapping_is_configurable():
    swapped = mg.MorphogearCalibration(slots={"front": 1, "right": 0, "back": 2, "left": 3})
    goals = stance_pose()
    goals["front_shoulder"] = math.radians(5)
    values = swapped.mx_values(goals, LIMITS)
    # front now sits in slot 1 and takes slot 1's constant 228.
    assert values[3] == 228 - 5
    assert values[0] == 246
    assert swapped.mx_joints[:3] == ("right_shoulder", "right_upper_arm", "right_forearm")


def test_missing_and_out_of_limit_joints_are_refused_by_name():
    goals = stance_pose()
    del goals["back_forearm"]
    with pytest.raises(LimitError) as missing:
        mg.encode_goals(goals, CAL, LIMITS)
    assert missing.value.joint == "back_forearm"
    goals = stance_pose()
    goals["left_shoulder"] = math.pi / 6 + 1e-3
    with pytest.raises(LimitError) as outside:
        mg.encode_goals(goals, CAL, LIMITS)
    assert outside.value.joint == "left_shoulder"


def test_limits_are_inclusive():
    goals = stance_pose()
    goals["front_shoulder"] = math.pi / 6
    goals["front_upper_arm"] = -math.pi / 2
    assert CAL.mx_values(goals, LIMITS)[:2] == [246 - 30, 181 - 90]


def test_servo_value_outside_the_servo_range_is_refused():
    odd = mg.MorphogearCalibration(mx_constants=((10, 181, 180),) + mg.DEFAULT_MX_CONSTANTS[1:])
    goals = stance_pose()
    goals["front_shoulder"] = math.radians(20)  # 10 - 20 < 0
    with pytest.raises(LimitError, match="front_shoulder"):
        odd.mx_values(goals, LIMITS)


def test_startup_sequence_is_reboot_speeds_torque():
    steps = mg.startup_frames(CAL)
    assert [delay for delay, _ in steps] == [0.0, 0.5, 0.5]
    assert steps[0][1] == bytes.fromhex("ffff0206f7")
    speeds = struct.unpack("<16H", steps[1][1][4:-1])
    assert speeds == (120,) * 12 + (0,) * 4
    assert steps[1][1][:4] == bytes.fromhex("ffff2203")
    assert steps[2][1] == bytes.fromhex("ffff0205f8")


def test_decoder_accepts_acks_and_torque_reply():
    loads = list(range(-8, 8))
    reply = mg.torque_reply(loads)
    assert len(reply) == 37
    decoder = mg.Decoder()
    frames = decoder.feed(mg.reply_ack(1) + reply)
    assert [(f.cmd, len(f.data)) for f in frames] == [(1, 0), (4, 32)]
    assert mg.upper_arm_loads(frames[1], CAL) == {
        "front_upper_arm": -7, "right_upper_arm": -4, "back_upper_arm": -1, "left_upper_arm": 2}


def test_decoder_rejects_bad_checksum_and_wrong_length():
    decoder = mg.Decoder()
    assert decoder.feed(bytes.fromhex("ffff0205f9")) == []
    assert decoder.counts.checksum_errors == 1
    # LEN 5 is no length a 0x01 frame can have: the header is skipped at once.
    assert decoder.feed(bytes.fromhex("ffff05010000000000") + mg.reply_ack(5)) == [mg.Frame(5, b"")]


def test_angles_from_mx_inverts_the_mapping():
    goals = stance_pose()
    values = CAL.mx_values(goals, LIMITS)
    back = CAL.angles_from_mx(values)
    for name, angle in back.items():
        assert angle == pytest.approx(goals[name], abs=math.radians(0.5))


DOC_VECTORS = {
    "reboot": (mg.encode_frame(mg.REBOOT), "ffff0206f7"),
    "torque enable": (mg.encode_frame(mg.TORQUE_ENABLE), "ffff0205f8"),
    "read torques": (mg.encode_frame(mg.READ_TORQUES), "ffff0204f9"),
    "speeds": (mg.encode_speeds([120] * 12 + [0] * 4),
               "ffff2203" + "7800" * 12 + "0000" * 4 + "3a"),
    "stance": (mg.encode_goals(stance_pose(), CAL, LIMITS)[0],
               "ffff1a01f6009700f000e4009600ce00e4009300f000ee009400f7003f"),
    "grippers": (mg.encode_goals(stance_pose(), CAL, LIMITS)[1], "ffff0a0296009600960096009b"),
    "ack": (mg.reply_ack(mg.SET_MX), "ffff0201fc"),
    "torque reply": (mg.torque_reply([0, 100, 0, 0, -5] + [0] * 11),
                     "ffff2204" + "0000" + "6400" + "0000" * 2 + "fbff" + "0000" * 11 + "7b"),
}


@pytest.mark.parametrize("name", list(DOC_VECTORS))
def test_doc_vector(name):
    frame, expected = DOC_VECTORS[name]
    assert frame.hex() == expected
    text = re.sub(r"\s+", "", (Path(__file__).resolve().parent.parent / "docs" / "protocol.md").read_text())
    assert expected in text
