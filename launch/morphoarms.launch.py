"""ROS 2 launch file for the robot (apt ROS 2 Jazzy on the Pi, after colcon build):

    ros2 launch morphoarms_ros morphoarms.launch.py [sim:=true] [physics:=true]
        [profile:=ticks] [port:=/dev/morphogear] [station:=true]
        [tf_publisher:=auto|builtin|robot_state_publisher] [relay_port:=51001]
        [station_interface:=127.0.0.1] [station_port:=8080] [station_token_file:=FILE]
        [station_allow_remote:=false] [respawn:=true] [respawn_delay:=0.5]

It starts what ``morphoarms up`` starts, with the same params files and overrides: both
build their processes from ``morphoarms_ros.bringup.table.plan``, the one table of nodes.
The URDF goes to the real robot_state_publisher where it is installed (``auto``) as its
``robot_description`` parameter, else to tf_publisher_node (``builtin``), which runs
either way for odom -> base_link, the twin's frame and the scene markers. A node that
dies is started again after ``respawn_delay`` seconds (``up``'s first restart delay;
launch has no growing backoff). With ``sim`` the simulator's pty goes into a folder of
its own per launch (``sim_link`` names another place). launch stops every process on the
same Ctrl-C (no order); ``morphoarms up`` stops them in order, the bridge last. launch is
not on PyPI, so on a dev machine the tests check :func:`processes` (what this file would
start) against ``up``'s plan and :func:`node_parameters` for the arguments.
"""
from __future__ import annotations

ARGUMENTS = {
    "sim": ("false", "run the simulated STM32 on a pty and connect the bridge to it"),
    "physics": ("false", "with sim: twin_node, the simulator driving the physics twin (needs MuJoCo)"),
    "profile": ("", "wire profile (empty: config/bridge.yaml's)"),
    "port": ("", "serial port of the STM32 (empty: config/bridge.yaml's)"),
    "station": ("false", "serve the operator station"),
    "sim_link": ("", "with sim: where the simulator's pty link goes (empty: a new folder per launch)"),
    "tf_publisher": ("auto", "who publishes the URDF and its joints on /tf: robot_state_publisher, "
                             "builtin (tf_publisher_node), or auto (the first where installed)"),
    "relay_port": ("", "UDP port the mocap relay listens on (empty: config/mocap.yaml's)"),
    "station_interface": ("", "interface the station serves on (empty: config/station.yaml's, loopback)"),
    "station_port": ("", "HTTP port of the station (empty: config/station.yaml's)"),
    "station_token_file": ("", "file holding the station's token, mode 0600 (empty: config's)"),
    "station_allow_remote": ("", "true: the station may serve a non-loopback interface (empty: config's)"),
    "respawn": ("true", "start a node that died again"),
    "respawn_delay": ("0.5", "seconds before a node that died is started again (up's first delay)"),
}

#: Where the launch file's plan says robot_state_publisher's URDF comes from: the launch
#: passes it as a parameter, not a file (``up`` writes a file).
DESCRIPTION_AS_PARAMETER = "(robot_description parameter)"


def processes(sim: bool = False, physics: bool = False, profile: str = "", port: str = "",
              station: bool = False, sim_link: str = "", tf_publisher: str = "auto",
              config_dir=None, find_rsp=None):
    """The plan this launch file starts (a list of bringup.table.Launch)."""
    from morphoarms_ros.bringup.table import Options, find_robot_state_publisher, plan

    return plan(Options(sim=sim, physics=physics, profile=profile or None, port=port or None,
                        station=station, sim_link=sim_link if sim else None,
                        tf_publisher=tf_publisher, description_file=DESCRIPTION_AS_PARAMETER),
                config_dir, find_rsp or find_robot_state_publisher)


def _flag(text: str) -> bool:
    return text.strip().lower() in ("1", "true", "yes", "on")


def node_parameters(values: dict) -> dict[str, dict]:
    """The overrides the launch arguments give each node, beyond ``up``'s plan:
    {node: {parameter: value}}; ValueError names a wrong value."""
    out: dict[str, dict] = {}

    def number(name: str, node: str, parameter: str) -> None:
        text = values.get(name, "")
        if text == "":
            return
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"{name}:={text} is not a port number") from None
        if not 0 <= value <= 65535:
            raise ValueError(f"{name}:={text} is outside [0, 65535]")
        out.setdefault(node, {})[parameter] = value

    number("relay_port", "mocap_relay_node", "port")
    number("station_port", "operator_station", "port")
    for name, parameter in (("station_interface", "interface"), ("station_token_file", "token_file")):
        if values.get(name, ""):
            out.setdefault("operator_station", {})[parameter] = values[name]
    if values.get("station_allow_remote", ""):
        out.setdefault("operator_station", {})["allow_remote"] = _flag(values["station_allow_remote"])
    return out


def respawn_delay(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"respawn_delay:={text} is not a number of seconds") from None
    if not 0.0 <= value <= 60.0:
        raise ValueError(f"respawn_delay:={text} is outside [0, 60] s")
    return value


def check_physics(physics: bool) -> None:
    """RuntimeError (one sentence) when physics:=true cannot run here."""
    import importlib.util

    if physics and importlib.util.find_spec("mujoco") is None:
        raise RuntimeError("physics:=true needs MuJoCo for the physics twin, which this install "
                           "does not have: pip install mujoco, or launch without physics:=true")


def _actions(context):
    import tempfile
    from pathlib import Path

    from launch.actions import ExecuteProcess
    from launch_ros.actions import Node
    from launch_ros.substitutions import ExecutableInPackage

    from morphoarms_ros.bringup.table import RSP_NAME
    from morphoarms_ros.description.tf_tree import default_urdf

    def value(name):
        return context.launch_configurations.get(name, ARGUMENTS[name][0])

    values = {name: value(name) for name in ARGUMENTS}
    check_physics(_flag(values["physics"]))
    sim_link = values["sim_link"]
    if _flag(values["sim"]) and not sim_link:
        sim_link = str(Path(tempfile.mkdtemp(prefix="morphoarms-launch-")) / "ttyMORPHO")
    extra = node_parameters(values)
    respawn = _flag(values["respawn"])
    delay = respawn_delay(values["respawn_delay"])
    actions = []
    for launch in processes(_flag(values["sim"]), _flag(values["physics"]), values["profile"],
                            values["port"], _flag(values["station"]), sim_link,
                            values["tf_publisher"]):
        if launch.kind == "morphoarms":
            actions.append(ExecuteProcess(
                cmd=[ExecutableInPackage("morphoarms", "morphoarms_ros"), *launch.arguments],
                name=launch.name, output="screen", respawn=respawn, respawn_delay=delay))
        elif launch.name == RSP_NAME:
            actions.append(Node(package=RSP_NAME, executable=RSP_NAME, name=RSP_NAME,
                                parameters=[{"robot_description": default_urdf()}],
                                output="screen", respawn=respawn, respawn_delay=delay))
        else:
            parameters = [str(path) for path in launch.params_files]
            overrides = dict(launch.overrides)
            overrides.update(extra.get(launch.name, {}))
            if overrides:
                parameters.append(overrides)
            actions.append(Node(package="morphoarms_ros", executable=launch.executable,
                                name=launch.name, parameters=parameters, output="screen",
                                respawn=respawn, respawn_delay=delay))
    return actions


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, (default, description) in ARGUMENTS.items()]
        + [OpaqueFunction(function=_actions)])
