"""/joint_states in REP 103 units from what the bridge core read (pure, no ROS).

Position in rad and velocity in rad/s come from the core as they are; a load (signed
fraction of the servo's maximum torque) becomes effort in N m through the servo's stall
torque (``servos.yaml``, the e-manual's). That is an approximation: the Dynamixel load
register is the motor's drive (current or PWM duty) as a share of its maximum, not a
torque measurement, and the real torque at a given share falls with speed and supply
voltage; at stall it is exact by definition. Unknown values follow sensor_msgs/JointState's
convention: an array is empty when no joint has a value, NaN for a joint that has none.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from firmware_bridge.joints import JOINT_NAMES, split_joint_name
from morphoarms_ros.description.model import servo_of


@dataclass(frozen=True)
class JointStateValues:
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


@lru_cache(maxsize=1)
def stall_torques() -> dict[str, float]:
    """{joint: stall torque of its servo (N m)} for the 16 joints."""
    return {name: servo_of(split_joint_name(name)[1]).stall_torque_nm for name in JOINT_NAMES}


def joint_state_values(reading) -> JointStateValues:
    """A ``firmware_bridge.link.JointReading`` in REP 103 units."""
    torques = stall_torques()
    effort = tuple(load * torques[name] for name, load in zip(reading.names, reading.load))
    return JointStateValues(tuple(reading.names), tuple(reading.position),
                            tuple(reading.velocity), effort)
