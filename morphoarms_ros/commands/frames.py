"""``morphoarms frames``: encode joint goals into wire frames, or explain bytes from a link."""
from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "frames", help="encode joint goals as serial frames, or decode frames",
        description="Debug the STM32 link: print the frames a goal becomes (hex, one per line, "
                    "in transmission order) or what captured bytes mean.")
    sub = parser.add_subparsers(dest="frames_command", metavar="ACTION", required=True)
    encode = sub.add_parser("encode", help="joint goals (JSON {joint: radians}) -> frames")
    encode.add_argument("--profile", choices=("morphogear", "ticks"), required=True)
    encode.add_argument("--joints", required=True,
                        help='JSON object {joint: radians}; the 12 limb joints are required, '
                             'grippers optional (morphogear: all 4 or none)')
    encode.add_argument("--seq", type=int, default=0, help="ticks: sequence number (default 0)")
    encode.add_argument("--partial", action="store_true",
                        help="ticks: allow a subset of joints (the goal mask says which)")
    encode.add_argument("--config", default="bridge.yaml",
                        help="bridge parameters file (default config/bridge.yaml)")
    encode.set_defaults(func=run_encode)
    decode = sub.add_parser("decode", help="hex bytes -> what each frame means")
    decode.add_argument("--profile", choices=("morphogear", "ticks"), required=True)
    decode.add_argument("hex", nargs="+", help="bytes as hex (spaces allowed; several frames fine)")
    decode.add_argument("--config", default="bridge.yaml")
    decode.set_defaults(func=run_decode)


def _config(path: str):
    from firmware_bridge.link import BridgeConfig
    from morphoarms_ros.config import load_node_params

    params = load_node_params("robot.yaml", "serial_bridge_node")
    params.update(load_node_params(path, "serial_bridge_node"))
    return BridgeConfig.from_params(params)


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def run_encode(args: argparse.Namespace) -> int:
    from firmware_bridge import morphogear, ticks
    from firmware_bridge.joints import JOINT_NAMES, LimitError

    try:
        goals = json.loads(args.joints)
    except json.JSONDecodeError as exc:
        return _fail(f"--joints is not JSON: {exc}")
    if not isinstance(goals, dict):
        return _fail("--joints must be a JSON object {joint: radians}")
    for name, value in goals.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return _fail(f"{name}: {value!r} is not a number of radians")
    try:
        config = _config(args.config)
        limits = config.limits
        if args.profile == "morphogear":
            frames = morphogear.encode_goals(goals, config.morphogear, limits)
        else:
            limits.check_all(goals)
            if not args.partial:
                missing = [n for n in JOINT_NAMES if n not in goals and not n.endswith("_gripper")]
                if missing:
                    raise LimitError(missing[0], "missing (use --partial to send a subset)")
            if not 0 <= args.seq <= 255:
                return _fail("--seq must be 0..255")
            frames = [ticks.encode_goal(config.ticks.goal_ticks(goals), args.seq)]
    except LimitError as exc:
        return _fail(str(exc))
    except ValueError as exc:
        return _fail(str(exc))
    for frame in frames:
        print(frame.hex())
    return 0


def run_decode(args: argparse.Namespace) -> int:
    from firmware_bridge import morphogear, ticks

    text = "".join(args.hex).replace(" ", "").replace(":", "")
    try:
        data = bytes.fromhex(text)
    except ValueError as exc:
        return _fail(f"not hex: {exc}")
    if args.profile == "morphogear":
        decoder = morphogear.Decoder()
        calibration = _config(args.config).morphogear
        describe = lambda f: morphogear.describe(f, calibration)  # noqa: E731
    else:
        decoder = ticks.Decoder()
        describe = ticks.describe
    frames = decoder.feed(data)
    for frame in frames:
        print(describe(frame))
    counts = decoder.counts
    leftover = len(decoder.buffer)
    if counts.bytes_discarded or counts.checksum_errors or leftover:
        print(f"({counts.bytes_discarded} bytes discarded, {counts.checksum_errors} checksum "
              f"errors, {leftover} bytes of an incomplete frame)")
    return 0 if frames else 1
