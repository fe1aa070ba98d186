"""Servo models as data; joint <-> tick conversions; limits refused before encoding."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_bridge.joints import JOINT_NAMES, JointLimits, LimitError
from firmware_bridge.servo import TicksCalibration, load_models, round_half_away

MODELS = load_models()
LIMITS = JointLimits()
CAL = TicksCalibration.from_params({}, LIMITS)


def test_models_come_from_the_data_file():
    assert set(MODELS) == {"MX-28", "MX-64", "MX-106", "AX-12A"}
    assert MODELS["MX-106"].ticks == 4096 and MODELS["MX-106"].centre == 2048
    assert MODELS["AX-12A"].ticks == 1024 and MODELS["AX-12A"].centre == 512
    assert math.degrees(MODELS["MX-28"].rad_per_tick) == pytest.approx(0.08789, abs=1e-5)
    assert math.degrees(MODELS["AX-12A"].rad_per_tick) == pytest.approx(0.29297, abs=1e-5)


def test_known_ticks():
    assert CAL.joints["front_shoulder"].to_ticks(math.pi / 2) == 2048 + 1024
    assert CAL.joints["front_gripper"].to_ticks(math.radians(-150)) == 0
    assert CAL.joints["front_gripper"].to_ticks(0.5) == 512 + 98  # 0.5 / 0.005113 = 97.8
    with pytest.raises(LimitError):  # +150 deg would be tick 1024: one past the AX-12A's end
        CAL.joints["front_gripper"].to_ticks(math.radians(150))


def test_round_half_away():
    assert [round_half_away(x) for x in (0.5, 1.5, -0.5, -1.5, 0.49)] == [1, 2, -1, -2, 0]


@settings(max_examples=200, deadline=None)
@given(joint=st.sampled_from(JOINT_NAMES), fraction=st.floats(0.0, 1.0))
def test_round_trip_within_half_a_tick(joint, fraction):
    lo, hi = LIMITS[joint]
    angle = lo + (hi - lo) * fraction
    calibration = CAL.joints[joint]
    back = calibration.to_angle(calibration.to_ticks(angle))
    assert abs(back - angle) <= calibration.model.rad_per_tick / 2 + 1e-12


def test_direction_and_zero_tick():
    params = {"ticks.front_forearm.direction": -1, "ticks.front_forearm.zero_tick": 2100}
    calibration = TicksCalibration.from_params(params, LIMITS).joints["front_forearm"]
    assert calibration.to_ticks(0.0) == 2100
    assert calibration.to_ticks(math.radians(90)) == 2100 - 1024
    assert calibration.to_angle(2100 - 1024) == pytest.approx(math.radians(90))


def test_out_of_limit_goal_is_refused_before_encoding():
    with pytest.raises(LimitError, match="front_upper_arm"):
        CAL.goal_ticks({"front_shoulder": 0.0, "front_upper_arm": math.pi / 4 + 1e-6})
    with pytest.raises(LimitError):
        CAL.goal_ticks({"front_forearm": math.nan})
    with pytest.raises(LimitError):
        CAL.goal_ticks({"middle_finger": 0.0})


def test_tick_outside_servo_range_is_refused_not_clamped():
    wide = JointLimits.from_kinds({"gripper": (-3.0, 3.0)})
    calibration = TicksCalibration.from_params({}, wide)
    with pytest.raises(LimitError, match="outside AX-12A"):
        calibration.goal_ticks({"back_gripper": 2.7})


def test_bad_calibration_is_an_error():
    with pytest.raises(ValueError, match="servo ids"):
        TicksCalibration.from_params({"ticks.front_shoulder.servo_id": 2}, LIMITS)
    with pytest.raises(ValueError, match="unknown servo model"):
        TicksCalibration.from_params({"ticks.front_shoulder.model": "XM-430"}, LIMITS)
    with pytest.raises(ValueError, match="direction"):
        TicksCalibration.from_params({"ticks.front_shoulder.direction": 0}, LIMITS)
