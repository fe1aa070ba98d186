"""``morphoarms up``: the whole robot side from one command (the plan in bringup/table.py)."""
from __future__ import annotations

import argparse
import signal
import sys
import threading

from morphoarms_ros.commands._arguments import integer, nonempty
from morphoarms_ros.node_runtime import EXECUTORS


def register(subparsers) -> None:
    from morphoarms_ros.bringup.supervisor import Policy
    from morphoarms_ros.bringup.table import PROFILES, TF_PUBLISHERS

    policy = Policy()
    parser = subparsers.add_parser(
        "up", help="start relay, gesture, gait and bridge nodes (and the simulator, the station)",
        description="Start the robot side: mocap_relay_node, gesture_node, gait_node and "
                    "serial_bridge_node with their params files from config/, each log line "
                    "prefixed by its node. A node that dies is restarted after "
                    f"{policy.backoff_min:g} s, doubling up to {policy.backoff_max:g} s, at most "
                    f"{policy.max_restarts} times within {policy.restart_window:g} s. Ctrl-C, "
                    "SIGTERM or a hang-up (SIGHUP) stops them in reverse order, the bridge last. "
                    "The serial port and the relay's and the station's ports are checked before "
                    "anything starts. The same nodes as launch/morphoarms.launch.py.")
    parser.add_argument("--sim", action="store_true",
                        help="also run the simulated STM32 on a pty and connect the bridge to it")
    parser.add_argument("--physics", action="store_true",
                        help="with --sim: the simulated STM32 drives the physics twin (twin_node, "
                             "which also publishes /twin/*)")
    parser.add_argument("--profile", choices=PROFILES, default=None, metavar="P",
                        help=f"wire profile, {' or '.join(PROFILES)} (default: the one in config/bridge.yaml)")
    parser.add_argument("--executor", choices=EXECUTORS, default=None,
                        help="the nodes' executor: rclpy's EventsExecutor (events, the default: "
                             "about half the CPU; docs/benchmarks.md) or its "
                             "SingleThreadedExecutor (single: the EventsExecutor is "
                             "experimental in Jazzy); sets $MORPHOARMS_EXECUTOR for them")
    parser.add_argument("--port", default=None, metavar="DEV",
                        help="serial device or pyserial URL of the STM32 (default: config/bridge.yaml)")
    parser.add_argument("--station", action="store_true",
                        help="also serve the operator station (config/station.yaml; 127.0.0.1:8080)")
    parser.add_argument("--tf-publisher", choices=TF_PUBLISHERS, default="auto", metavar="T",
                        help="who puts the URDF on /robot_description and the joints on /tf: "
                             "robot_state_publisher (a ROS install), builtin (tf_publisher_node), "
                             "or auto, the first if installed; tf_publisher_node runs either way "
                             "for odom -> base_link and the scene markers")
    parser.add_argument("--foxglove", nargs="?", const=8765, default=None, metavar="PORT",
                        type=integer(), help="also serve the graph to Foxglove (morphoarms foxglove) on "
                                       "ws://127.0.0.1:PORT (default 8765)")
    parser.add_argument("--relay-port", type=integer(), default=None, metavar="UDP",
                        help="UDP port the relay listens on for the tracker (default: config/mocap.yaml)")
    parser.add_argument("--station-interface", default=None, metavar="ADDR", type=nonempty("address"),
                        help="address the station serves on (default: config/station.yaml, 127.0.0.1)")
    parser.add_argument("--station-port", type=integer(), default=None, metavar="TCP",
                        help="TCP port of the station (default: config/station.yaml, 8080; 0 picks one)")
    parser.add_argument("--station-token-file", default=None, metavar="FILE", type=nonempty(),
                        help="the station's token file (mode 0600, at least 128 bits)")
    parser.add_argument("--station-allow-remote", action="store_true",
                        help="let the station serve a non-loopback --station-interface (buttons "
                             "then need the token)")
    parser.set_defaults(func=run)


def check_port(port: str) -> None:
    """A device that exists and may be opened, or a pyserial URL of a known scheme
    (firmware_bridge.ports.port_problem); a regular file, a folder, bogus://x or an
    empty name is refused before anything starts."""
    from firmware_bridge.ports import port_problem

    problem = port_problem(port)
    if problem:
        raise ValueError(f"serial_bridge_node cannot start: {problem}")


def check_network_ports(options, folder=None) -> None:
    """Bind (and let go of) the relay's UDP port and, with the station, its TCP port, so a
    taken port is found before anything starts; ValueError with one sentence."""
    import socket

    from morphoarms_ros import config

    def taken(kind: int, interface: str, port: int) -> str | None:
        if port == 0:
            return None
        family = socket.AF_INET6 if ":" in interface else socket.AF_INET
        with socket.socket(family, kind) as sock:
            if kind == socket.SOCK_STREAM:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server does
            try:
                sock.bind((interface, port))
            except OSError as exc:
                return exc.strerror or str(exc)
        return None

    folder = folder or config.config_dir()
    relay = config.load_node_params(folder / "mocap.yaml", "mocap_relay_node")
    port = options.relay_port if options.relay_port is not None else int(relay.get("port", 51001))
    interface = str(relay.get("interface", "127.0.0.1"))
    source = str(relay.get("source", "vicon_udp"))
    if source in ("vicon_udp", "json"):
        why = taken(socket.SOCK_DGRAM, interface, port)
        if why:
            raise ValueError(f"mocap_relay_node cannot start: UDP port {port} on {interface} is "
                             f"taken ({why}); stop what holds it or pass --relay-port")
    if options.station:
        station = config.load_node_params(folder / "station.yaml", "operator_station")
        port = options.station_port if options.station_port is not None else int(station.get("port", 8080))
        interface = options.station_interface or str(station.get("interface", "127.0.0.1"))
        why = taken(socket.SOCK_STREAM, interface, port)
        if why:
            raise ValueError(f"operator_station cannot start: TCP port {port} on {interface} is "
                             f"taken ({why}); stop what holds it or pass --station-port")


def configured_serial_port(folder=None) -> str:
    """The port bridge.yaml gives the bridge (what runs without --port)."""
    from morphoarms_ros import config

    params = config.load_node_params((folder or config.config_dir()) / "bridge.yaml", "serial_bridge_node")
    return str(params.get("port", ""))


def physics_available() -> bool:
    """Whether the physics twin (twin_node and MuJoCo) is installed."""
    import importlib.util

    return all(importlib.util.find_spec(name) is not None
               for name in ("mujoco", "morphoarms_ros.nodes.twin_node"))


def executables_dir():
    """Where the nodes' console scripts are: beside this ``morphoarms`` script (a venv's
    bin/, or a colcon install's lib/morphoarms_ros/), else beside the interpreter."""
    from pathlib import Path

    for candidate in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        if (candidate / "gait_node").exists():
            return candidate
    return None  # then the console scripts are looked up on PATH


def run(args: argparse.Namespace) -> int:
    import os
    import shutil
    import tempfile
    from pathlib import Path

    from morphoarms_ros.bringup.table import Options, plan
    from morphoarms_ros.config import ConfigError

    if args.physics and not physics_available():
        print("up: --physics needs the physics twin (twin_node and mujoco), which this install "
              "does not have", file=sys.stderr)
        return 2
    from morphoarms_ros.node_runtime import EXECUTOR_ENV, executor_refusal

    if args.executor is not None:
        os.environ[EXECUTOR_ENV] = args.executor  # the nodes inherit it
    refusal = executor_refusal()
    if refusal:
        print(f"up: {refusal}", file=sys.stderr)
        return 2
    run_dir = Path(tempfile.mkdtemp(prefix="morphoarms-up-"))
    try:
        options = Options(sim=args.sim, physics=args.physics, profile=args.profile,
                          port=args.port, station=args.station,
                          sim_link=str(run_dir / "ttyMORPHO") if args.sim else None,
                          tf_publisher=args.tf_publisher,
                          description_file=str(run_dir / "robot_description.yaml"),
                          foxglove_port=args.foxglove,
                          relay_port=args.relay_port, station_interface=args.station_interface,
                          station_port=args.station_port, station_token_file=args.station_token_file,
                          station_allow_remote=args.station_allow_remote)
        try:
            for name, port in (("--relay-port", args.relay_port), ("--station-port", args.station_port)):
                if port is not None and not 0 <= port <= 65535:
                    raise ValueError(f"{name} must be 0 to 65535, not {port}")
            if args.port is not None:     # an empty --port is an error, not the default
                check_port(args.port)
            launches = plan(options)
            write_description(launches, options)
            for launch in launches:
                for path in launch.params_files:
                    if not path.is_file():
                        raise ValueError(f"{launch.name} cannot start: its params file {path} "
                                         f"does not exist")
            if not args.sim and args.port is None:  # the configured port, checked like --port
                check_port(configured_serial_port())
            check_network_ports(options)
        except (ValueError, ConfigError) as exc:
            print(f"up: {exc}", file=sys.stderr)
            return 2
        return _supervise(launches, options)
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def write_description(launches, options) -> None:
    """robot_state_publisher's params file: the URDF of ``morphoarms description``."""
    from pathlib import Path

    from morphoarms_ros.bringup.table import RSP_NAME, robot_description_params
    from morphoarms_ros.description.tf_tree import default_urdf

    if any(launch.name == RSP_NAME for launch in launches):
        Path(options.description_file).write_text(robot_description_params(default_urdf()))


def _supervise(launches, options) -> int:
    import os

    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    from morphoarms_ros.bringup.supervisor import Supervisor
    from morphoarms_ros.bringup.table import SIM_NAME, TWIN_NAME

    stop = threading.Event()

    def request_stop(signum, frame):
        stop.set()

    # A closed terminal or SSH session (SIGHUP) stops in order too.
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, request_stop)
    context = rclpy.Context()
    rclpy.init(context=context, args=[])
    observer = rclpy.create_node("morphoarms_up", context=context,
                                 start_parameter_services=False, enable_rosout=False)

    executor = SingleThreadedExecutor(context=context)
    executor.add_node(observer)
    clients = {}

    def is_ready(launch) -> bool:
        """The simulator: its pty link exists. A node: it answers a parameter request, so it
        has been built and spins (a node shows in the graph before its parameters are
        checked, and one with a bad parameter dies after that)."""
        if launch.name == SIM_NAME:
            return os.path.exists(options.sim_link)
        if launch.name not in observer.get_node_names():
            return False
        client = clients.get(launch.name)
        if client is None:
            client = clients[launch.name] = observer.create_client(
                GetParameters, f"/{launch.name}/get_parameters")
        if not client.service_is_ready():
            return False
        future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
        executor.spin_until_future_complete(future, timeout_sec=1.0)
        if not future.done():
            client.remove_pending_request(future)
            return False
        return True

    def before_start(launch) -> None:
        # A simulator killed hard leaves its pty link behind in our own run folder.
        if launch.name in (SIM_NAME, TWIN_NAME) and os.path.islink(options.sim_link):
            os.unlink(options.sim_link)

    supervisor = Supervisor(launches, is_ready, bin_dir=executables_dir(),
                            before_start=before_start)

    def ready() -> None:
        names = ", ".join(launch.name for launch in launches)
        supervisor.say(f"running: {names}; Ctrl-C stops them (bridge last)")

    try:
        return supervisor.run(stop, on_ready=ready)
    finally:
        executor.shutdown()
        observer.destroy_node()
        context.try_shutdown()
