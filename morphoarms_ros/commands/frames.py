"""``morphoarms frames``: encode joint goals into wire frames, or explain bytes from a link."""
from __future__ import annotations

import argparse
import json
import math
import string
import sys


ENCODE_EXAMPLE = """example (stance, the 12 limb joints in radians; grippers optional):
  morphoarms frames encode --profile morphogear --joints '{
    "front_shoulder": 0, "front_upper_arm": -0.5236, "front_forearm": -1.0472,
    "right_shoulder": 0, "right_upper_arm": -0.5236, "right_forearm": -1.0472,
    "back_shoulder": 0,  "back_upper_arm": -0.5236,  "back_forearm": -1.0472,
    "left_shoulder": 0,  "left_upper_arm": -0.5236,  "left_forearm": -1.0472}'
  morphoarms frames encode --profile ticks --partial --joints '{"front_shoulder": 0.2}'"""

DECODE_EXAMPLE = """example:
  morphoarms frames decode --profile morphogear ffff0a0296009600960096009b
  morphoarms frames decode --profile ticks 'a5 5a 11 00 00 cf b8'"""


def register(subparsers) -> None:
    from morphoarms_ros.commands._arguments import ExamplesFormatter, bounded, nonempty

    parser = subparsers.add_parser(
        "frames", help="encode joint goals as serial frames, or decode frames",
        description="Debug the STM32 link: print the frames a goal becomes (hex, one per line, "
                    "in transmission order) or what captured bytes mean.")
    sub = parser.add_subparsers(dest="frames_command", metavar="ACTION", required=True)
    encode = sub.add_parser("encode", help="joint goals (JSON {joint: radians}) -> frames",
                            description="Print the frames the bridge would send for the goals "
                                        "(hex, one frame per line).",
                            epilog=ENCODE_EXAMPLE, formatter_class=ExamplesFormatter)
    encode.add_argument("--profile", choices=("morphogear", "ticks"), required=True,
                        help="wire profile (docs/protocol.md)")
    encode.add_argument("--joints", required=True,
                        help='JSON object {joint: radians}; the 12 limb joints are required, '
                             'grippers optional (morphogear: all 4 or none); see the example below')
    encode.add_argument("--seq", type=bounded(0, 255, integer=True), default=0,
                        help="ticks: sequence number, 0 to 255")
    encode.add_argument("--partial", action="store_true",
                        help="ticks: allow a subset of joints (the goal mask says which)")
    encode.add_argument("--config", default="bridge.yaml", type=nonempty(),
                        help="bridge parameters file (a name in config/, or a path)")
    encode.set_defaults(func=run_encode)
    decode = sub.add_parser("decode", help="hex bytes -> what each frame means",
                            description="Explain captured bytes frame by frame, and count what "
                                        "is not a valid frame.",
                            epilog=DECODE_EXAMPLE, formatter_class=ExamplesFormatter)
    decode.add_argument("--profile", choices=("morphogear", "ticks"), required=True,
                        help="wire profile (docs/protocol.md)")
    decode.add_argument("hex", nargs="+", metavar="HEX",
                        help="bytes as hex, two digits each (spaces and colons allowed; several frames fine)")
    decode.add_argument("--config", default="bridge.yaml", type=nonempty(),
                        help="bridge parameters file, for the morphogear calibration (a name in "
                             "config/, or a path)")
    decode.set_defaults(func=run_decode)


def _config(path: str):
    from firmware_bridge.link import BridgeConfig
    from morphoarms_ros.config import load_node_params

    params = load_node_params("robot.yaml", "serial_bridge_node")
    params.update(load_node_params(path, "serial_bridge_node"))
    return BridgeConfig.from_params(params)


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def run_encode(args: argparse.Namespace) -> int:
    from firmware_bridge import morphogear, ticks
    from firmware_bridge.joints import JOINT_NAMES, LimitError

    try:
        # Numbers as floats: a 5000-digit integer would exceed int parsing's limit, and
        # one of 400 digits cannot become a float; both become inf and are refused below.
        goals = json.loads(args.joints, parse_int=float, parse_constant=float)
    except json.JSONDecodeError as exc:
        return _fail(f"--joints is not JSON: {exc}")
    except RecursionError:
        return _fail("--joints is nested too deeply; give one object {joint: radians}")
    if not isinstance(goals, dict):
        return _fail("--joints must be a JSON object {joint: radians}")
    for name, value in goals.items():
        if isinstance(value, bool) or not isinstance(value, float):
            return _fail(f"{name}: {_short(value)} is not a number of radians")
        if not math.isfinite(value):
            return _fail(f"{name}: the value is not a finite number of radians")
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

    text = "".join("".join(args.hex).split()).replace(":", "")
    if not text:
        return _fail("no bytes given; pass them as hex, e.g. ffff0a0296009600960096009b")
    bad = next((i for i, c in enumerate(text) if c not in string.hexdigits), None)
    if bad is not None:
        return _fail(f"{text[bad]!r} (character {bad + 1} without spaces) is not a hex digit")
    if len(text) % 2:
        return _fail(f"{len(text)} hex digits is an odd number; each byte is two digits "
                     "(0a, not a)")
    data = bytes.fromhex(text)
    if args.profile == "morphogear":
        decoder = morphogear.Decoder()
        try:
            calibration = _config(args.config).morphogear
        except ValueError as exc:
            return _fail(str(exc))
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
