"""``morphoarms description``: the robot's URDF or MJCF, generated from the config."""
from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    from morphoarms_ros.description.mjcf import SCENES

    parser = subparsers.add_parser(
        "description", help="print the robot description (URDF or MJCF)",
        description="Generate the robot description from config/gait.yaml (link lengths, body "
                    "radius) and config/robot.yaml (joint limits) with the servos' manufacturer "
                    "data, and print it. --scene adds the paper's task (floor, tennis ball, open "
                    "box, the robot at its start pose) to the MJCF.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--format", choices=("urdf", "mjcf"), default="urdf",
                        help="urdf (ROS tools, RViz) or mjcf (MuJoCo)")
    parser.add_argument("--scene", choices=sorted(SCENES), default=None,
                        help="the task scene (MJCF only)")
    parser.add_argument("--output", "-o", metavar="FILE", default=None, type=_nonempty,
                        help="write to FILE (must not exist) instead of stdout")
    parser.set_defaults(func=run)


def _nonempty(text: str) -> str:
    from morphoarms_ros.commands._arguments import nonempty

    return nonempty()(text)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from morphoarms_ros.config import ConfigError
    from morphoarms_ros.description import SCENES, DescriptionError, model_from_config, to_mjcf, to_urdf

    if args.scene and args.format != "mjcf":
        print("error: --scene needs --format mjcf (a URDF describes the robot only)", file=sys.stderr)
        return 2
    try:
        model = model_from_config()
    except (ConfigError, DescriptionError, ValueError) as exc:
        print(f"error: cannot build the robot description: {exc}", file=sys.stderr)
        return 2
    text = to_urdf(model) if args.format == "urdf" else to_mjcf(model, SCENES.get(args.scene))
    if args.output is not None:
        import os

        from morphoarms_ros.outputs import OutputError, check_file, write_output

        path = Path(args.output)
        if os.path.lexists(path):
            print(f"error: {path} exists; choose another name or remove it first", file=sys.stderr)
            return 1
        try:
            check_file(path, "--output")     # an empty path, a missing folder: one sentence
            write_output(path, text, "--output")   # whole or not at all (a full disk)
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        return 0
    sys.stdout.write(text)
    return 0
