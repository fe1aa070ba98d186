"""``morphoarms station``: the operator station alone (the operator_station node)."""
from __future__ import annotations

import argparse

from morphoarms_ros.commands._arguments import integer, nonempty


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "station", help="serve the operator station page (default http://127.0.0.1:8080)",
        description="Run the operator_station node with config/station.yaml: a page showing the "
                    "robot in 3D, both hands as joysticks, mode, busy and the last command with its "
                    "reason, the binding sheet, the link, and buttons. Works offline. Another "
                    "interface than loopback needs --allow-remote, and then the token printed at "
                    "start (or --token-file, mode 0600) for every button.")
    parser.add_argument("--interface", default=None, type=nonempty("address"), help="address to serve on (default 127.0.0.1)")
    parser.add_argument("--port", type=integer(), default=None, help="TCP port (default 8080; 0 picks one)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="allow a non-loopback --interface (buttons then need the token)")
    parser.add_argument("--token-file", default=None, type=nonempty(),
                        help="file holding the token (mode 0600, at least 128 bits, e.g. "
                             "secrets.token_urlsafe(32))")
    parser.add_argument("--require-token", action="store_true", help="ask for the token on loopback too")
    parser.set_defaults(func=run)


def node_arguments(args: argparse.Namespace) -> list[str]:
    """The node's command line for these options (params file first, options override it)."""
    from morphoarms_ros.config import config_path

    if args.port is not None and not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be 0 to 65535, not {args.port}")
    argv = ["operator_station", "--ros-args", "--params-file", str(config_path("station.yaml"))]
    overrides = {"interface": args.interface, "port": args.port, "token_file": args.token_file,
                 "allow_remote": True if args.allow_remote else None,
                 "require_token": True if args.require_token else None}
    for key, value in overrides.items():
        if value is not None:
            text = str(value).lower() if isinstance(value, bool) else str(value)
            argv += ["-p", f"operator_station:{key}:={text}"]
    return argv


def run(args: argparse.Namespace) -> int:
    import sys

    try:
        argv = node_arguments(args)
    except ValueError as exc:
        print(f"station: {exc}", file=sys.stderr)
        return 2
    from morphoarms_ros.node_runtime import run_node
    from morphoarms_ros.nodes.operator_station import OperatorStation

    return run_node(lambda: OperatorStation(), argv)
