"""Servo models (data in ``servo_models.yaml``) and joint <-> servo-tick conversions.

A joint angle (radians, the authors' convention) becomes a goal in ticks through the
joint's calibration: ``tick = zero_tick + direction * angle / rad_per_tick``, rounded to
the nearest tick (half away from zero). The inverse is exact, so a round trip is within
half a tick. Goals are checked against the joint limits *before* conversion and the
resulting tick against the servo's range: nothing is ever clamped.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path
from typing import Mapping

import yaml

from firmware_bridge.joints import JOINT_NAMES, JointLimits, LimitError, split_joint_name

MODELS_FILE = Path(__file__).with_name("servo_models.yaml")

#: The model driving each joint kind on MorphoGear.
KIND_MODELS: Mapping[str, str] = {
    "shoulder": "MX-28", "upper_arm": "MX-106", "forearm": "MX-64", "gripper": "AX-12A",
}


def round_half_away(value: float) -> int:
    """Round to the nearest integer, halves away from zero (2.5 -> 3, -2.5 -> -3)."""
    return int(math.copysign(math.floor(abs(value) + 0.5), value))


@dataclass(frozen=True)
class ServoModel:
    name: str
    ticks: int
    span_deg: float
    centre: int
    min_tick: int
    max_tick: int
    speed_unit_rpm: float

    @cached_property
    def rad_per_tick(self) -> float:
        return math.radians(self.span_deg) / self.ticks

    def ticks_from_rad(self, servo_angle: float) -> int:
        """Tick for an angle from the servo's centre (radians); no range check."""
        return self.centre + round_half_away(servo_angle / self.rad_per_tick)

    def rad_from_ticks(self, tick: int) -> float:
        return (tick - self.centre) * self.rad_per_tick

    def in_range(self, tick: int) -> bool:
        return self.min_tick <= tick <= self.max_tick


@lru_cache(maxsize=4)
def load_models(path: str = str(MODELS_FILE)) -> dict[str, ServoModel]:
    """Every model in the YAML file, by name; ValueError for a malformed entry."""
    document = yaml.safe_load(Path(path).read_text()) or {}
    models = {}
    for name, fields in document.items():
        try:
            model = ServoModel(name=name, ticks=int(fields["ticks"]),
                               span_deg=float(fields["span_deg"]), centre=int(fields["centre"]),
                               min_tick=int(fields["min_tick"]), max_tick=int(fields["max_tick"]),
                               speed_unit_rpm=float(fields["speed_unit_rpm"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: servo model {name!r} is malformed: {exc}") from exc
        if not (model.ticks > 0 and model.min_tick <= model.centre <= model.max_tick):
            raise ValueError(f"{path}: servo model {name!r} has an inconsistent range")
        models[name] = model
    return models


@dataclass(frozen=True)
class JointCalibration:
    """How one joint maps onto its servo for the ``ticks`` profile."""

    joint: str
    servo_id: int
    model: ServoModel
    zero_tick: int
    direction: int = 1

    def to_ticks(self, angle: float) -> int:
        tick = self.model.ticks_from_rad(self.direction * angle) - self.model.centre + self.zero_tick
        if not self.model.in_range(tick):
            raise LimitError(self.joint, f"goal {angle:.6f} rad is tick {tick}, outside "
                                         f"{self.model.name}'s [{self.model.min_tick}, {self.model.max_tick}]")
        return tick

    def to_angle(self, tick: int) -> float:
        return self.direction * self.model.rad_from_ticks(tick - self.zero_tick + self.model.centre)


class TicksCalibration:
    """Calibration of all 16 joints; servo ids 1..16 (bit ``id - 1`` of a goal mask)."""

    def __init__(self, joints: Mapping[str, JointCalibration], limits: JointLimits):
        missing = [n for n in JOINT_NAMES if n not in joints]
        if missing:
            raise ValueError(f"no calibration for {', '.join(missing)}")
        ids = [c.servo_id for c in joints.values()]
        if sorted(ids) != list(range(1, len(JOINT_NAMES) + 1)):
            raise ValueError(f"servo ids must be 1..16, each once; got {sorted(ids)}")
        for calibration in joints.values():
            if calibration.direction not in (1, -1):
                raise ValueError(f"{calibration.joint}: direction must be 1 or -1")
            if not calibration.model.in_range(calibration.zero_tick):
                raise ValueError(f"{calibration.joint}: zero tick {calibration.zero_tick} "
                                 f"outside {calibration.model.name}'s range")
        self.joints = dict(joints)
        self.limits = limits
        self.by_id = {c.servo_id: c for c in joints.values()}

    @classmethod
    def from_params(cls, params: Mapping[str, object], limits: JointLimits) -> "TicksCalibration":
        """From flat ``ticks.<joint>.{servo_id,model,zero_tick,direction}`` parameters;
        a joint without values gets id = its index + 1, its kind's model, the centre, +1."""
        models = load_models()
        joints = {}
        for index, name in enumerate(JOINT_NAMES):
            model_name = str(params.get(f"ticks.{name}.model", KIND_MODELS[split_joint_name(name)[1]]))
            if model_name not in models:
                raise ValueError(f"{name}: unknown servo model {model_name!r} "
                                 f"(known: {', '.join(models)})")
            model = models[model_name]
            joints[name] = JointCalibration(
                joint=name, servo_id=int(params.get(f"ticks.{name}.servo_id", index + 1)),
                model=model, zero_tick=int(params.get(f"ticks.{name}.zero_tick", model.centre)),
                direction=int(params.get(f"ticks.{name}.direction", 1)))
        return cls(joints, limits)

    def goal_ticks(self, goals: Mapping[str, float]) -> dict[int, int]:
        """{servo_id: tick} for validated goals; LimitError before anything is converted."""
        self.limits.check_all(goals)
        return {self.joints[n].servo_id: self.joints[n].to_ticks(a) for n, a in goals.items()}
