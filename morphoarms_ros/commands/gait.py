"""``morphoarms gait PRIMITIVE``: a primitive's joint trajectory from rest, as JSON lines
or a summary, with an optional picture of the joints and the simulated body path."""
from __future__ import annotations

import sys

from morphoarms_ros.commands._arguments import bounded, nonempty
from morphoarms_ros.gait.config import GAIT_PARAMETERS
from morphoarms_ros.vocabulary import COMMANDS

#: --rate: the range of gait_node's control_rate, so the samples are ones a node could send.
RATE_RANGE = next(spec.range for spec in GAIT_PARAMETERS if spec.name == "control_rate")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "gait", help="print or plot a gait primitive's joint trajectory",
        description="Plan PRIMITIVE from the resting pose of --mode (stance, or the "
                    "manipulation pose) with config/gait.yaml and config/robot.yaml, exactly as "
                    "gait_node would, and print it: one JSON object per line "
                    '{"t": seconds, "joints": {name: radians}} with --json, else a summary.')
    parser.add_argument("primitive", choices=COMMANDS, metavar="PRIMITIVE",
                        help="a command word: " + " ".join(COMMANDS))
    parser.add_argument("--mode", choices=("locomotion", "manipulation"), default="locomotion",
                        help="the mode to start from")
    parser.add_argument("--json", action="store_true", help="print the samples as JSON lines")
    parser.add_argument("--rate", type=bounded(*RATE_RANGE, unit="Hz"), default=50.0,
                        help=f"samples per second, {RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} "
                             "(gait_node's control_rate range)")
    parser.add_argument("--plot", metavar="FILE.png", type=nonempty(),
                        help="draw joint angles and the body path (.png, .svg or .pdf)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    parser.add_argument("--set", metavar="NAME=VALUE", action="append", default=[],
                        help="override a gait parameter, e.g. --set step.xi_formula=paper")
    parser.set_defaults(func=run)


def _parse_value(item: str, text: str):
    import yaml

    from morphoarms_ros.numbers import NumberError, yaml_loader

    try:
        # numbers by the suite's grammar (010 is ten, 1e300 a number, 1_0 none)
        value = yaml.load(text, Loader=yaml_loader())
    except NumberError as exc:
        raise ValueError(f"--set {_short(item)}: {exc}") from None
    except (yaml.YAMLError, RecursionError, ValueError):  # ValueError: a 5000-digit integer
        raise ValueError(f"--set {_short(item)}: the value is not a YAML scalar or list") from None
    for number in value if isinstance(value, list) else [value]:
        if isinstance(number, int) and not isinstance(number, bool) and abs(number) > 1e300:
            raise ValueError(f"--set {_short(item)}: the number is too large")
    return value


def _short(text: str) -> str:
    return repr(text) if len(text) <= 60 else repr(text[:57] + "...")


def run(args) -> int:
    import json

    from morphoarms_ros.body_sim import simulate
    from morphoarms_ros.gait import GaitConfig, GaitEngine
    from morphoarms_ros.vocabulary import Mode

    from morphoarms_ros.outputs import PICTURE_SUFFIXES, OutputError, check_file

    try:
        if args.plot:
            check_file(args.plot, "--plot", PICTURE_SUFFIXES, force=args.force)
        config = GaitConfig.from_files()
        if args.set:
            params = dict(config.params)
            for item in args.set:
                name, sep, value = item.partition("=")
                if not sep or name not in params:
                    raise ValueError(f"--set {_short(item)}: expected NAME=VALUE with a gait parameter name")
                params[name] = _parse_value(item, value)
            config = GaitConfig(params, config.limits)
        engine = GaitEngine(config, Mode.parse(args.mode))
    except (ValueError, OutputError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result = engine.command(args.primitive, 0.0)
    if not result.accepted:
        print(f"error: {args.primitive} refused in {args.mode} mode: {result.reason}", file=sys.stderr)
        return 1
    active = engine.active_trajectory()
    trajectory = active[0] if active else None
    times = list(trajectory.times(args.rate)) if trajectory else [0.0]
    samples = [(t, engine.sample(t)) for t in times]
    if args.json:
        for t, joints in samples:
            print(json.dumps({"t": round(t, 6), "joints": joints}))
    else:
        motion = simulate(samples, config.geometry, config["body_sim.contact_tolerance"])
        print(f"{args.primitive} from {args.mode}: {result.t_end - result.t_start:.3f} s, "
              f"{len(trajectory.paths) if trajectory else 0} segments; body "
              f"{motion.forward * 1000:+.1f} mm forward, {motion.lateral * 1000:+.1f} mm left, "
              f"yaw {motion.yaw * 57.29577951308232:+.2f} deg, foot slip {motion.slip * 1000:.1f} mm")
        if trajectory:
            for t0, t1, label in trajectory.segment_labels():
                print(f"  {t0:7.3f} .. {t1:7.3f} s  {label}")
    if args.plot:
        from morphoarms_ros.gait.plot import plot_trajectory

        if trajectory is None:
            print("error: nothing to plot: the primitive does nothing from this pose", file=sys.stderr)
            return 1
        motion = simulate(samples, config.geometry, config["body_sim.contact_tolerance"])
        from morphoarms_ros.outputs import output_file

        try:
            with output_file(args.plot, "--plot", args.force) as temporary:
                plot_trajectory(trajectory, motion, temporary)
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
