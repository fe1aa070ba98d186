"""The one table of what runs on the robot, and the plan built from it (pure, no rclpy).

``morphoarms up`` (``commands/up.py``) and ``launch/morphoarms.launch.py`` both call
:func:`plan`, so the console scripts, node names, params files and overrides cannot drift
apart between the dev machine and the Pi. Order matters: processes start in table order
and stop in reverse, so the bridge stops after everything that feeds it (its close()
runs the torque handling) and the STM32 simulator after the bridge.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

from morphoarms_ros import config

PROFILES = ("morphogear", "ticks")
#: Who puts the robot on /tf: ``auto`` is robot_state_publisher where it is installed (a
#: ROS install), else ``builtin`` (tf_publisher_node, as with the PyPI wheels).
TF_PUBLISHERS = ("auto", "builtin", "robot_state_publisher")
RSP_NAME = "robot_state_publisher"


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
    # The robot on /tf: the URDF's joints (unless robot_state_publisher does them), the
    # body in odom and the world, the scene's markers.
    NodeEntry("tf_publisher_node", "tf_publisher_node", ("tf_publisher.yaml",),
              "robot_description, /tf, /tf_static, scene markers"),
    NodeEntry("operator_station", "operator_station", ("station.yaml",), "the browser station",
              flag="station"),
)

#: Without physics the STM32 simulator is a ``morphoarms`` subcommand, not a node; it
#: starts first.
SIM_NAME = "stm32_sim"
TWIN_NAME = "twin_node"
#: ``morphoarms foxglove`` (the graph to Foxglove, where foxglove_bridge is not
#: installed), by the name of its node; it starts last, so it stops first.
FOXGLOVE_NAME = "morphoarms_foxglove"


@dataclass(frozen=True)
class Options:
    sim: bool = False
    physics: bool = False
    profile: str | None = None
    port: str | None = None
    station: bool = False
    #: Where the simulator's pty symlink goes (``up`` makes a folder of its own for it).
    sim_link: str | None = None
    tf_publisher: str = "auto"
    #: With robot_state_publisher: the params file holding robot_description (``up`` writes
    #: it, :func:`robot_description_params`, into its run folder).
    description_file: str | None = None
    #: Serve the graph to Foxglove on this port (None: not).
    foxglove_port: int | None = None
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
        if self.foxglove_port is not None and not 0 <= self.foxglove_port <= 65535:
            raise ValueError(f"--foxglove port must be 0 to 65535, not {self.foxglove_port}")
        if self.tf_publisher not in TF_PUBLISHERS:
            raise ValueError(f"unknown TF publisher {self.tf_publisher!r}; expected one of "
                             f"{', '.join(TF_PUBLISHERS)}")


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


def find_robot_state_publisher() -> Path | None:
    """robot_state_publisher's executable in an ament prefix (AMENT_PREFIX_PATH, which a
    sourced ROS install sets), or None."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidate = Path(prefix) / "lib" / RSP_NAME / RSP_NAME
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


def robot_state_publisher_path(choice: str,
                               find: Callable[[], Path | None] = find_robot_state_publisher) -> Path | None:
    """The robot_state_publisher to run for ``choice`` (None: the built-in publisher);
    ValueError when it is asked for and not installed."""
    if choice == "builtin":
        return None
    found = find()
    if found is None and choice == RSP_NAME:
        raise ValueError("robot_state_publisher is not installed (on a ROS install: apt install "
                         "ros-jazzy-robot-state-publisher and source it); the built-in publisher "
                         "does the same: --tf-publisher builtin")
    return found


def robot_description_params(urdf: str) -> str:
    """A ROS params file giving robot_state_publisher the URDF."""
    import yaml

    return yaml.safe_dump({RSP_NAME: {"ros__parameters": {"robot_description": urdf}}},
                          default_style=None, width=1 << 20)


def plan(options: Options, config_dir: Path | None = None,
         find_rsp: Callable[[], Path | None] = find_robot_state_publisher) -> list[Launch]:
    """What to start, in start order, for these options."""
    options.check()
    rsp = robot_state_publisher_path(options.tf_publisher, find_rsp)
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
    tf_overrides: dict[str, object] = {}
    relay_overrides = {} if options.relay_port is None else {"port": options.relay_port}
    station_overrides = {key: value for key, value in (
        ("interface", options.station_interface), ("port", options.station_port),
        ("token_file", options.station_token_file),
        ("allow_remote", True if options.station_allow_remote else None)) if value is not None}
    for entry in selected_nodes(options):
        if entry.name == "tf_publisher_node" and rsp is not None:
            if not options.description_file:
                raise ValueError("robot_state_publisher needs a params file for robot_description")
            launches.append(Launch(RSP_NAME, "node", str(rsp), (Path(options.description_file),)))
            tf_overrides = {"robot_state": False}  # only the body frames and the markers
        files = tuple(folder / name for name in entry.params_files)
        overrides = {"serial_bridge_node": bridge_overrides, TWIN_NAME: sim_overrides,
                     "tf_publisher_node": tf_overrides,
                     "mocap_relay_node": relay_overrides,
                     "operator_station": station_overrides}.get(entry.name, {})
        launches.append(Launch(entry.name, "node", entry.executable, files, dict(overrides)))
    if options.foxglove_port is not None:
        launches.append(Launch(FOXGLOVE_NAME, "morphoarms", "morphoarms",
                               arguments=("foxglove", "--port", str(options.foxglove_port))))
    return launches


def _configured_profile(folder: Path) -> str:
    """The profile bridge.yaml sets, so the simulator speaks what the bridge expects."""
    params = config.load_node_params(folder / "bridge.yaml", "serial_bridge_node")
    return str(params.get("profile", "morphogear"))
