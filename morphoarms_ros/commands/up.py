"""``morphoarms up``: the whole robot side from one command (the plan in bringup/table.py)."""
from __future__ import annotations

import argparse
import signal
import sys
import threading


def register(subparsers) -> None:
    from morphoarms_ros.bringup.supervisor import Policy
    from morphoarms_ros.bringup.table import PROFILES

    policy = Policy()
    parser = subparsers.add_parser(
        "up", help="start relay, gesture, gait and bridge nodes (and the simulator, the station)",
        description="Start the robot side: mocap_relay_node, gesture_node, gait_node and "
                    "serial_bridge_node with their params files from config/, each log line "
                    "prefixed by its node. A node that dies is restarted after "
                    f"{policy.backoff_min:g} s, doubling up to {policy.backoff_max:g} s, at most "
                    f"{policy.max_restarts} times. Ctrl-C or SIGTERM stops them in reverse order, "
                    "the bridge last. The same nodes as launch/morphoarms.launch.py.")
    parser.add_argument("--sim", action="store_true",
                        help="also run the simulated STM32 on a pty and connect the bridge to it")
    parser.add_argument("--physics", action="store_true",
                        help="with --sim: the simulated STM32 drives the physics twin (twin_node, "
                             "which also publishes /twin/*)")
    parser.add_argument("--profile", choices=PROFILES, default=None, metavar="P",
                        help=f"wire profile, {' or '.join(PROFILES)} (default: the one in config/bridge.yaml)")
    parser.add_argument("--port", default=None, metavar="DEV",
                        help="serial device or pyserial URL of the STM32 (default: config/bridge.yaml)")
    parser.add_argument("--station", action="store_true",
                        help="also serve the operator station (config/station.yaml; 127.0.0.1:8080)")
    parser.set_defaults(func=run)


def check_port(port: str) -> None:
    """A device that exists and may be opened, or a pyserial URL of a known scheme
    (firmware_bridge.ports.port_problem); a regular file, a folder, bogus://x or an
    empty name is refused before anything starts."""
    from firmware_bridge.ports import port_problem

    problem = port_problem(port)
    if problem:
        raise ValueError(f"serial_bridge_node cannot start: {problem}")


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
    import shutil
    import tempfile
    from pathlib import Path

    from morphoarms_ros.bringup.table import Options, plan
    from morphoarms_ros.config import ConfigError

    if args.physics and not physics_available():
        print("up: --physics needs the physics twin (twin_node and mujoco), which this install "
              "does not have", file=sys.stderr)
        return 2
    run_dir = Path(tempfile.mkdtemp(prefix="morphoarms-up-")) if args.sim else None
    try:
        options = Options(sim=args.sim, physics=args.physics, profile=args.profile,
                          port=args.port, station=args.station,
                          sim_link=str(run_dir / "ttyMORPHO") if run_dir else None)
        try:
            if args.port is not None:     # an empty --port is an error, not the default
                check_port(args.port)
            launches = plan(options)
            for launch in launches:
                for path in launch.params_files:
                    if not path.is_file():
                        raise ValueError(f"{launch.name} cannot start: its params file {path} "
                                         f"does not exist")
        except (ValueError, ConfigError) as exc:
            print(f"up: {exc}", file=sys.stderr)
            return 2
        return _supervise(launches, options)
    finally:
        if run_dir is not None:
            shutil.rmtree(run_dir, ignore_errors=True)


def _supervise(launches, options) -> int:
    import os
    from pathlib import Path

    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    from morphoarms_ros.bringup.supervisor import Supervisor
    from morphoarms_ros.bringup.table import SIM_NAME, TWIN_NAME

    stop = threading.Event()

    def request_stop(signum, frame):
        stop.set()

    signal.signal(signal.SIGINT, request_stop)
    signal.signal(signal.SIGTERM, request_stop)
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
