"""The one table of what runs on the robot, and the plan built from it (pure, no rclpy).

``morphoarms up`` (``commands/up.py``) and ``launch/morphoarms.launch.py`` both call
:func:`plan`, so the console scripts, node names, params files and overrides cannot drift
apart between the dev machine and the Pi. Order matters: processes start in table order
and stop in reverse, so the bridge stops after everything that feeds it (its close()
runs the torque handling) and the STM32 simulator after the bridge.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from morphoarms_ros import config

PROFILES = ("morphogear", "ticks")


@dataclass(frozen=True)
class NodeEntry:
    """One row: a ROS node started by its console script with params files from config/."""
    name: str
    executable: str
    params_files: tuple[str, ...]
    purpose: str
    #: Which ``up`` flag adds it (None: always runs).
    flag: str | None = None


#: Start order; the reverse is the stop order (bridge after the nodes that feed it, the
#: simulated STM32 after the bridge).
NODES: tuple[NodeEntry, ...] = (
    # With --sim --physics: the simulated STM32 with the MuJoCo twin behind its servos,
    # publishing the twin's ground truth (/twin/*), in place of `morphoarms stm32-sim`.
    NodeEntry("twin_node", "twin_node", (), "the STM32 simulator driving the physics twin",
              flag="physics"),
    NodeEntry("serial_bridge_node", "serial_bridge_node", ("robot.yaml", "bridge.yaml"),
              "the serial link to the STM32"),
    NodeEntry("gait_node", "gait_node", ("robot.yaml", "gait.yaml"), "gait and manipulator"),
    NodeEntry("gesture_node", "gesture_node", ("gestures.yaml",), "virtual joysticks"),
    NodeEntry("mocap_relay_node", "mocap_relay_node", ("mocap.yaml",), "tracker UDP -> hand poses"),
    NodeEntry("operator_station", "operator_station", ("station.yaml",), "the browser station",
              flag="station"),
)

#: Without physics the STM32 simulator is a ``morphoarms`` subcommand, not a node; it
#: starts first.
SIM_NAME = "stm32_sim"
TWIN_NAME = "twin_node"


@dataclass(frozen=True)
class Options:
    sim: bool = False
    physics: bool = False
    profile: str | None = None
    port: str | None = None
    station: bool = False
    #: Where the simulator's pty symlink goes (``up`` makes a folder of its own for it).
    sim_link: str | None = None
    #: The relay's UDP port and the station's interface, port and token file (None: the
    #: params file's).
    relay_port: int | None = None
    station_interface: str | None = None
    station_port: int | None = None
    station_token_file: str | None = None
    station_allow_remote: bool = False

    def check(self) -> None:
        """Raise ValueError with one sentence for a combination that cannot run."""
        if self.profile is not None and self.profile not in PROFILES:
            raise ValueError(f"unknown profile {self.profile!r}; expected one of {', '.join(PROFILES)}")
        if self.physics and not self.sim:
            raise ValueError("--physics needs --sim (the physics runs inside the STM32 simulator)")
        if self.sim and self.port:
            raise ValueError("--port and --sim exclude each other (--sim makes its own port)")
        if self.sim and not self.sim_link:
            raise ValueError("--sim needs a place for the simulator's pty link")


@dataclass(frozen=True)
class Launch:
    """One process of the plan. ``kind`` is ``node`` (a console script taking --ros-args) or
    ``morphoarms`` (a subcommand of the morphoarms command with plain arguments)."""
    name: str
    kind: str
    executable: str
    params_files: tuple[Path, ...] = ()
    overrides: Mapping[str, object] = field(default_factory=dict)
    arguments: tuple[str, ...] = ()

    def argv(self, bin_dir: Path | None = None) -> list[str]:
        """The command line that starts it (console scripts looked up in ``bin_dir``)."""
        exe = str(bin_dir / self.executable) if bin_dir else self.executable
        if self.kind == "morphoarms":
            return [exe, *self.arguments]
        args = [exe, "--ros-args"]
        for path in self.params_files:
            args += ["--params-file", str(path)]
        for key, value in self.overrides.items():
            # Named for the node: a file's node section wins over a bare /** value.
            args += ["-p", f"{self.name}:{key}:={_ros_value(value)}"]
        return args


def _ros_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def selected_nodes(options: Options) -> list[NodeEntry]:
    return [n for n in NODES if n.flag is None or getattr(options, n.flag)]


def plan(options: Options, config_dir: Path | None = None) -> list[Launch]:
    """What to start, in start order, for these options."""
    options.check()
    folder = Path(config_dir) if config_dir else config.config_dir()
    launches: list[Launch] = []
    bridge_overrides: dict[str, object] = {}
    if options.profile:
        bridge_overrides["profile"] = options.profile
    if options.port:
        bridge_overrides["port"] = options.port
    sim_overrides: dict[str, object] = {}
    if options.sim:
        profile = options.profile or _configured_profile(folder)
        if not options.physics:
            launches.append(Launch(SIM_NAME, "morphoarms", "morphoarms", arguments=(
                "stm32-sim", "--profile", profile, "--link", str(options.sim_link))))
        sim_overrides = {"profile": profile, "link": str(options.sim_link)}
        bridge_overrides["port"] = str(options.sim_link)
    relay_overrides = {} if options.relay_port is None else {"port": options.relay_port}
    station_overrides = {key: value for key, value in (
        ("interface", options.station_interface), ("port", options.station_port),
        ("token_file", options.station_token_file),
        ("allow_remote", True if options.station_allow_remote else None)) if value is not None}
    for entry in selected_nodes(options):
        files = tuple(folder / name for name in entry.params_files)
        overrides = {"serial_bridge_node": bridge_overrides, TWIN_NAME: sim_overrides,
                     "mocap_relay_node": relay_overrides,
                     "operator_station": station_overrides}.get(entry.name, {})
        launches.append(Launch(entry.name, "node", entry.executable, files, dict(overrides)))
    return launches


def _configured_profile(folder: Path) -> str:
    """The profile bridge.yaml sets, so the simulator speaks what the bridge expects."""
    params = config.load_node_params(folder / "bridge.yaml", "serial_bridge_node")
    return str(params.get("profile", "morphogear"))
