"""The STM32 simulator with the twin behind it, on a pty (``stm32-sim --physics``,
twin_node). Pure: no ROS."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from firmware_bridge.link import BridgeConfig
from firmware_bridge.params import ParamSpec, defaults
from firmware_bridge.stm32_sim import PtySimulator, SimConfig, SimFaults, Stm32Sim
from morphoarms_ros.description.mjcf import DEFAULT_TIMESTEP, SCENES
from morphoarms_ros.twin.physics import Twin, TwinError
from morphoarms_ros.twin.servos import ServoUnits, TwinServos

#: twin_node's parameters (also the options of ``morphoarms stm32-sim --physics``).
TWIN_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("profile", "morphogear", "Wire profile the simulated STM32 speaks",
              choices=("morphogear", "ticks"), read_only=True),
    ParamSpec("link", "", "Stable symlink to the pty (empty: print the pty's own path)",
              read_only=True),
    ParamSpec("scene", "paper_task", "Task scene around the robot ('none': a bare floor)",
              choices=tuple(sorted(SCENES)) + ("none",), read_only=True),
    ParamSpec("timestep", DEFAULT_TIMESTEP, "Physics time step (s)", (1e-4, 0.005), read_only=True),
    ParamSpec("publish_rate", 30.0, "Rate of /twin/body_pose, /twin/ball_pose, /twin/joint_torques (Hz)",
              (0.1, 500.0), read_only=True),
    ParamSpec("frame_id", "world", "Frame of the twin's poses (x east, y north, z up)", read_only=True),
)
TWIN_DEFAULTS: Mapping[str, Any] = defaults(TWIN_PARAMETERS)


@dataclass
class PhysicsSim:
    twin: Twin
    sim: Stm32Sim
    runner: PtySimulator


def check_twin_params(params: Mapping[str, Any]) -> dict[str, Any]:
    """The parameters with defaults filled in; TwinError names a bad one."""
    values = dict(TWIN_DEFAULTS)
    values.update(params)
    for spec in TWIN_PARAMETERS:
        value = values[spec.name]
        if spec.choices and value not in spec.choices:
            raise TwinError(f"{spec.name} must be one of {', '.join(spec.choices)}, got {value!r}")
        if spec.range and not (isinstance(value, (int, float)) and spec.range[0] <= value <= spec.range[1]):
            raise TwinError(f"{spec.name} = {value!r} is outside [{spec.range[0]}, {spec.range[1]}]")
    return values


def physics_sim(params: Mapping[str, Any], bridge_params: Mapping[str, Any] | None = None,
                faults: SimFaults | None = None, speed_scale: float = 1.0, seed: int = 0) -> PhysicsSim:
    """The twin, the STM32 simulator driving it and the pty runner (not started). The
    servo calibration is the bridge's (config/bridge.yaml), as if the robot were
    calibrated correctly. TwinError / OSError for what cannot be built."""
    values = check_twin_params(params)
    if bridge_params is None:
        from morphoarms_ros.config import load_node_params

        bridge_params = load_node_params("robot.yaml", "serial_bridge_node")
        bridge_params.update(load_node_params("bridge.yaml", "serial_bridge_node"))
    try:
        bridge_config = BridgeConfig.from_params(bridge_params)
    except ValueError as exc:
        raise TwinError(f"the bridge configuration is not usable: {exc}") from None
    scene = None if values["scene"] == "none" else values["scene"]
    twin = Twin(scene=scene, timestep=values["timestep"])
    servos = TwinServos(twin, ServoUnits(values["profile"], bridge_config))
    sim = Stm32Sim(values["profile"], SimConfig(speed_scale=speed_scale), faults, seed=seed,
                   physics=servos)
    runner = PtySimulator(sim, link=values["link"] or None)
    return PhysicsSim(twin, sim, runner)
