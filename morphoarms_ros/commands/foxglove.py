"""``morphoarms foxglove``: the ROS graph to Foxglove over its WebSocket protocol, where
foxglove_bridge is not installed (nodes/foxglove_relay.py)."""
from __future__ import annotations

import argparse
import ipaddress
import sys

DEFAULT_PORT = 8765  # foxglove_bridge's


def register(subparsers) -> None:
    from morphoarms_ros.commands._arguments import bounded

    parser = subparsers.add_parser(
        "foxglove", help=f"serve the robot's topics to Foxglove (ws://127.0.0.1:{DEFAULT_PORT})",
        description="Relay the robot's and the session's topics (/robot_description, /tf, "
                    "/tf_static, /scene_markers, /joint_states, the gait and gesture topics, "
                    "the twin's) to Foxglove as foxglove_bridge does: open a Foxglove "
                    f"WebSocket connection to ws://127.0.0.1:{DEFAULT_PORT} and import "
                    "config/foxglove/morphoarms.json. Loopback only unless --allow-remote "
                    "(the protocol has no authentication). Ctrl-C stops it.")
    parser.add_argument("--port", type=bounded(0, 65535, integer=True), default=DEFAULT_PORT,
                        help="TCP port (0 picks one)")
    parser.add_argument("--interface", default="127.0.0.1", help="address to serve on")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow a non-loopback --interface (anyone who reaches it sees the robot)")
    parser.set_defaults(func=run)


def check_interface(interface: str, allow_remote: bool) -> None:
    """ValueError (one sentence) for an interface that is not an address, or not loopback
    without ``allow_remote``."""
    try:
        address = ipaddress.ip_address(interface)
    except ValueError:
        raise ValueError(f"--interface {interface!r} is not an IP address") from None
    if not address.is_loopback and not allow_remote:
        raise ValueError(f"--interface {interface} is not loopback: add --allow-remote "
                         "(the Foxglove protocol has no authentication)")


def run(args: argparse.Namespace) -> int:
    try:
        check_interface(args.interface, args.allow_remote)
    except ValueError as exc:
        print(f"foxglove: {exc}", file=sys.stderr)
        return 2
    import importlib.util

    if importlib.util.find_spec("foxglove") is None:
        print("foxglove: the foxglove-sdk package is not installed (pip install foxglove-sdk; "
              "on a ROS install foxglove_bridge does the same)", file=sys.stderr)
        return 2
    from morphoarms_ros.node_runtime import run_node
    from morphoarms_ros.nodes.foxglove_relay import FoxgloveRelay

    return run_node(lambda: FoxgloveRelay(args.interface, args.port), ["morphoarms_foxglove"])
