"""The twin behind the simulated STM32: what the wire carries moves the physics.

:class:`TwinServos` is the ``physics`` of a :class:`firmware_bridge.stm32_sim.Stm32Sim`:
the firmware's servo setpoints (whole degrees of the servo frame for ``morphogear``,
ticks for ``ticks``) become joint goals through the profile's own calibration (the
bridge's, from config/bridge.yaml), the twin steps to the firmware's time, and the
positions the twin's servos reach are what the firmware reports back.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from firmware_bridge.joints import JOINT_NAMES
from firmware_bridge.link import BridgeConfig
from morphoarms_ros.twin.physics import Twin


class ServoUnits:
    """Linear maps between a profile's servo units and joint angles, per servo index of
    the simulator (morphogear: 12 MX in slot order then 4 AX; ticks: servo id - 1)."""

    def __init__(self, profile: str, config: BridgeConfig):
        # Each map is linear: read its offset and scale off the profile's own decoder.
        if profile == "morphogear":
            cal = config.morphogear
            joints = list(cal.mx_joints + cal.ax_joints)

            def decode(value: int) -> list[float]:
                mx, ax = cal.angles_from_mx([value] * 12), cal.angles_from_ax([value] * 4)
                return [mx[n] for n in cal.mx_joints] + [ax[n] for n in cal.ax_joints]
        elif profile == "ticks":
            by_id = config.ticks.by_id
            joints = [by_id[i].joint for i in range(1, len(JOINT_NAMES) + 1)]

            def decode(value: int) -> list[float]:
                return [by_id[i].to_angle(value) for i in range(1, len(JOINT_NAMES) + 1)]
        else:
            raise ValueError(f"unknown profile {profile!r}")
        at0, at1 = np.array(decode(0)), np.array(decode(1))
        scales = at1 - at0  # radians per servo unit
        offsets = -at0 / scales
        self.joints = tuple(joints)
        self.offsets = np.array(offsets)
        self.scales = np.array(scales)
        #: For each servo index, where its joint sits in JOINT_NAMES.
        self.order = np.array([JOINT_NAMES.index(n) for n in joints])
        #: For each joint of JOINT_NAMES, its servo index.
        self._servo_of_joint = np.argsort(self.order)

    def to_angles(self, values: Sequence[float]) -> np.ndarray:
        """Joint angles in JOINT_NAMES order from servo values in servo-index order."""
        return ((np.array(values, dtype=float) - self.offsets) * self.scales)[self._servo_of_joint]

    def to_values(self, angles: np.ndarray) -> np.ndarray:
        """Servo values (unrounded) in servo-index order from angles in JOINT_NAMES order."""
        return self.offsets + angles[self.order] / self.scales


class TwinServos:
    """ServoPhysics for Stm32Sim: the twin's 16 servos. The firmware's clock may start
    anywhere (a monotonic clock on a pty): the twin's time 0 is the first ``drive``.

    Until the host first turns torque on, the servos hold the pose the twin stands in
    (the robot was switched on standing); afterwards torque off makes them limp."""

    def __init__(self, twin: Twin, units: ServoUnits):
        self.twin = twin
        self.units = units
        self._t0: float | None = None
        self._torque_seen = False
        self._setpoints: list[float] | None = None  # the setpoints the twin's goals hold
        self.on_advance = None  # optional callable(t_twin) after each drive

    def drive(self, t: float, setpoints: Sequence[float], torque_on: bool) -> None:
        if self._t0 is None:
            self._t0 = t - self.twin.time
        self._torque_seen = self._torque_seen or torque_on
        if self._torque_seen:
            self.twin.set_torque(torque_on)
            values = list(setpoints)
            if values != self._setpoints:  # a robot holding still changes no goal
                self._setpoints = values
                self.twin.set_target_vector(self.units.to_angles(values))
        self.twin.advance(t - self._t0)
        if self.on_advance is not None:
            self.on_advance(self.twin.time)

    def present(self) -> np.ndarray:
        return self.units.to_values(self.twin.joint_positions())
