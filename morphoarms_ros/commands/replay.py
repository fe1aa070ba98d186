"""``morphoarms replay BAG``: replay a recorded session (deterministic core mode, or
through the real nodes) and report, compare with a golden, picture."""
from __future__ import annotations

import argparse
import sys

from typing import Callable

from morphoarms_ros import topics
from morphoarms_ros.commands._arguments import nonempty, real


def add_replay_arguments(parser: argparse.ArgumentParser) -> None:
    """The options replay and demo share."""
    parser.add_argument("--mode", choices=("core", "ros"), default="core",
                        help="core: the pure cores on simulated time, no DDS; ros: the real "
                             "nodes on sim time with the STM32 simulator, in lockstep (one "
                             "process, the clock steps when every callback has run). Both "
                             "are deterministic and give the same report, serial stream "
                             "included, as fast as the machine allows: they have no rate "
                             "(default: core; for morphoarms demo: ros)")
    parser.add_argument("--realtime", action="store_true",
                        help="ros mode: the nodes as separate processes, the clock paced on "
                             "wall time (--rate), the bridge on a pty: for latency and "
                             "jitter under real timing; its report is not reproducible")
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument("--rate", type=real(), default=None,
                      help="--realtime only: sim seconds per wall second, 0.1 to 20 "
                           "(default 1)")
    pace.add_argument("--fast", action="store_true",
                      help="--realtime only: the highest rate the nodes keep up with here (10)")
    parser.add_argument("--profile", choices=("morphogear", "ticks"), default=None,
                        help="wire profile (default: config/bridge.yaml's)")
    parser.add_argument("--serial", metavar="URL", default=None, type=nonempty("URL"),
                        help="--realtime only: the bridge opens this pyserial URL or device "
                             "instead of the built-in STM32 simulator")
    parser.add_argument("--params", metavar="FILE", action="append", default=[], type=nonempty(),
                        help="extra ROS params file applied over config/ (repeatable; a "
                             "session_params.yaml in the bag folder is applied first)")
    parser.add_argument("--left-topic", default=topics.HAND_POSE["left"], type=nonempty("topic"),
                        help=f"the bag's topic of the left hand pose (default: "
                             f"{topics.HAND_POSE['left']})")
    parser.add_argument("--right-topic", default=topics.HAND_POSE["right"], type=nonempty("topic"),
                        help=f"the bag's topic of the right hand pose (default: "
                             f"{topics.HAND_POSE['right']})")
    parser.add_argument("--json", metavar="REPORT", default=None, type=nonempty(),
                        help="write the report here")
    parser.add_argument("--picture", metavar="PNG", default=None, type=nonempty(),
                        help="draw the session picture here")
    parser.add_argument("--record", metavar="OUT", default=None, type=nonempty(),
                        help="record the replay's inputs and outputs into a new bag")
    parser.add_argument("--longest-span", action="store_true",
                        help="core mode: when the bag's clock jumps (a gap of more than 5 "
                             "minutes between two messages, as a Pi recording before its NTP "
                             "sync leaves), replay only its longest consistent span instead "
                             "of refusing the bag")
    parser.add_argument("--physics", action="store_true",
                        help="core mode: the MuJoCo physics twin in place of the kinematic "
                             "body simulator, behind the simulated STM32; the report gains "
                             "a 'physics' section; a tip-over ends the replay (exit 3)")
    parser.add_argument("--scene", default="paper_task",
                        help="with --physics: the task scene, or 'none' for a bare floor")
    parser.add_argument("--quiet", action="store_true", help="do not print commands as they happen")
    parser.add_argument("--force", action="store_true",
                        help="overwrite an existing --json, --picture or golden file")


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "replay", help="replay a recorded session and report what the pipeline did",
        description="Replay a session bag (mcap or sqlite3; a folder with metadata.yaml or a "
                    "single .mcap/.db3 file). The hand poses drive the pipeline; the report "
                    "lists every recognised command, every primitive, the serial stream's "
                    "frame count and SHA-256, the final body pose and the task metrics. "
                    "--expect makes it a regression gate.",
    )
    parser.add_argument("bag", metavar="BAG", type=nonempty(),
                        help="the session bag: a folder with metadata.yaml, or one .mcap or "
                             ".db3 file")
    add_replay_arguments(parser)
    parser.add_argument("--expect", metavar="GOLDEN", default=None, type=nonempty(),
                        help="compare with this golden report; exit 1 with a diff if the "
                             "commands, primitives or (core and lockstep ros mode) the serial "
                             "stream differ")
    parser.add_argument("--update-golden", action="store_true",
                        help="with --expect: rewrite the golden from this replay (an existing "
                             "golden needs --force; the old one is kept as GOLDEN.bak)")
    parser.add_argument("--time-tolerance", type=real(), default=None,
                        help="seconds two event times may differ in --expect (default: "
                             "1e-6 between core and lockstep ros reports, 0.25 with a "
                             "--realtime one)")
    parser.set_defaults(func=run)


def check_outputs(args) -> str | None:
    """Every path the replay will write, checked before it starts (one sentence, or None)."""
    from morphoarms_ros.outputs import (JSON_SUFFIXES, PICTURE_SUFFIXES, OutputError,
                                        check_distinct, check_file, check_new_folder,
                                        check_not_input)

    force = getattr(args, "force", False)
    try:
        if args.json:
            check_file(args.json, "--json", JSON_SUFFIXES, force)
        if args.picture:
            check_file(args.picture, "--picture", PICTURE_SUFFIXES, force)
            if getattr(args, "physics", False):
                check_file(twin_picture_path(args.picture), "--picture (the twin's)",
                           PICTURE_SUFFIXES, force)
        if args.record:
            check_new_folder(args.record, "--record")
        check_distinct({"--json": args.json, "--picture": args.picture,
                        "--record": args.record, "--expect": getattr(args, "expect", None)})
        inputs = {"the bag": args.bag, "--expect": getattr(args, "expect", None),
                  **{f"--params {p}": p for p in getattr(args, "params", []) or []}}
        if getattr(args, "update_golden", False):
            inputs.pop("--expect")              # the one output that replaces an input
        for option, path in (("--json", args.json), ("--picture", args.picture),
                             ("--record", args.record)):
            check_not_input(path, option, inputs)
    except OutputError as exc:
        return str(exc)
    return None


def run_replay(args, *, announce_header: str | None = None,
               explain: Callable[[object], str] | None = None):
    """Run the replay the arguments describe; returns (result, exit code or None).
    ``explain(event)`` may add a note to a printed command."""
    import math
    import os
    from pathlib import Path

    if args.mode == "core":
        # A core replay calls no BLAS routine (numpy plans the curves element by element):
        # numpy need not start OpenBLAS's thread pool as it loads (about 60 ms of its
        # import); a value the user set is kept.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from morphoarms_ros.session.bags import BagError
    from morphoarms_ros.session.core_replay import (ReplayError, ReplayOptionError, replay_core,
                                                    settings_for_bag)
    from morphoarms_ros.session.progress import ProgressBar
    from morphoarms_ros.session.report import format_command

    tolerance = getattr(args, "time_tolerance", None)
    if tolerance is not None and not (math.isfinite(tolerance) and tolerance >= 0):
        print(f"error: --time-tolerance must be a number of seconds, 0 or more, got {tolerance}",
              file=sys.stderr)
        return None, 2
    problem = check_outputs(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return None, 2

    realtime = getattr(args, "realtime", False)
    physics = None
    if getattr(args, "physics", False):
        if args.mode != "core":
            print("error: --physics applies to --mode core (the twin replaces the kinematic "
                  "body simulator of the cores)", file=sys.stderr)
            return None, 2
        # A replay renders nothing: MuJoCo need not load its OpenGL back end (a third of
        # its import time); a MUJOCO_GL the user set is kept.
        os.environ.setdefault("MUJOCO_GL", "disable")
        from morphoarms_ros.twin.physics import TwinError
        from morphoarms_ros.twin.replay import PhysicsRun

        try:
            physics = PhysicsRun(None if args.scene == "none" else args.scene)
        except TwinError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return None, 2
    if realtime and args.mode != "ros":
        print("error: --realtime applies to --mode ros", file=sys.stderr)
        return None, 2
    if args.serial and not realtime:
        print("error: --serial applies to --mode ros --realtime (core and lockstep ros mode "
              "use their own STM32 simulator)", file=sys.stderr)
        return None, 2
    if (args.rate is not None or args.fast) and not realtime:
        print("error: --rate/--fast pace --realtime only; core and lockstep ros mode have no "
              "rate (they run as fast as the machine allows)", file=sys.stderr)
        return None, 2
    if realtime:
        from morphoarms_ros.session.ros_replay import DEFAULT_RATE, FAST_RATE, check_rate

        rate = FAST_RATE if args.fast else (DEFAULT_RATE if args.rate is None else args.rate)
        try:
            check_rate(rate)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return None, 2
        if args.serial and "://" not in args.serial and not Path(args.serial).exists():
            print(f"error: --serial {args.serial} does not exist (a device path or a pyserial "
                  "URL such as loop://)", file=sys.stderr)
            return None, 2
    try:
        from morphoarms_ros.config import params_file_problems

        # a misspelt node or parameter in a --params file would change nothing, silently
        typos = [p for name in args.params for p in params_file_problems(name)]
        if typos:
            for typo in typos:
                print(f"error: {typo}", file=sys.stderr)
            return None, 2
        settings = settings_for_bag(args.bag, {"left": args.left_topic, "right": args.right_topic},
                                    args.profile, [Path(p) for p in args.params])
    except (ReplayError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return None, 2
    try:
        settings.validate()  # a bad parameter fails here, before any work
    except (ValueError, TypeError) as exc:
        print(f"error: the replay's parameters (config/, the bag's session_params.yaml, "
              f"--params): {exc}", file=sys.stderr)
        return None, 2
    settings.required_hands = tuple(hand for hand, topic in (("left", args.left_topic),
                                                             ("right", args.right_topic))
                                    if topic != topics.HAND_POSE[hand])
    bar = ProgressBar(1.0, label=f"replay ({args.mode})", stream=sys.stdout)

    def on_command(event):
        if args.quiet:
            return
        bar.clear()
        note = explain(event) if explain else ""
        print(format_command(event) + (f"  ({note})" if note else ""), flush=True)

    def progress(done, total):
        bar.total = max(total, 1e-9)
        bar.update(done, f"{done:6.1f}/{total:.1f} s")

    if announce_header and not args.quiet:
        print(announce_header, flush=True)
    trace = bool(args.picture)  # the series are kept only for a picture
    longest_span = getattr(args, "longest_span", False)
    if longest_span and args.mode != "core":
        print("error: --longest-span applies to --mode core", file=sys.stderr)
        return None, 2
    try:
        if args.mode != "core":     # core mode checks the clock itself, where it reads
            from morphoarms_ros.session.bags import SessionBag
            from morphoarms_ros.session.clock import check_clock

            with SessionBag(args.bag) as opened:
                check_clock(opened, settings.hand_topics.values())
        if args.mode == "core":
            result = replay_core(args.bag, settings, on_command=on_command, progress=progress,
                                 record=args.record, trace=trace, physics=physics,
                                 longest_span=longest_span)
            if physics is not None:
                result.physics = physics.report(result.report.primitives)
                result.physics_run = physics
        elif realtime:
            from morphoarms_ros.session.ros_replay import replay_ros

            result = replay_ros(args.bag, settings, rate=rate, serial_url=args.serial,
                                on_command=on_command, progress=progress, record=args.record)
        else:
            from morphoarms_ros.session.lockstep import replay_lockstep

            result = replay_lockstep(args.bag, settings, on_command=on_command,
                                     progress=progress, record=args.record, trace=trace)
    except (BagError, ReplayError) as exc:
        bar.clear()
        print(f"error: {exc}", file=sys.stderr)
        return None, 2 if isinstance(exc, ReplayOptionError) else 1
    except Exception as exc:
        from morphoarms_ros.session.lockstep import LockstepError
        from morphoarms_ros.session.ros_replay import RosReplayError

        if not isinstance(exc, (RosReplayError, LockstepError)):  # a bug: keep its traceback
            raise
        bar.clear()
        print(f"error: {exc}", file=sys.stderr)
        return None, 1
    bar.close()
    if realtime and args.serial and not result.report.frames_sent:
        print(f"error: the bridge sent nothing on --serial {args.serial} (could it open it?); "
              "the report cannot be trusted", file=sys.stderr)
        return None, 1
    for warning in getattr(result, "warnings", lambda: [])():
        print(f"warning: {warning}", file=sys.stderr)
    from morphoarms_ros.session.bags import cut_short

    partial = cut_short(args.bag)
    if partial:
        print(f"warning: {args.bag}: {partial}; the replay covers only what was recorded",
              file=sys.stderr)
    return result, None


def run(args) -> int:
    from morphoarms_ros.session.golden import compare
    from morphoarms_ros.session.report import ReportError, SessionReport

    if args.update_golden and not args.expect:
        print("error: --update-golden needs --expect GOLDEN (the file to rewrite)", file=sys.stderr)
        return 2
    if args.update_golden:
        from morphoarms_ros.outputs import JSON_SUFFIXES, OutputError, check_file, fresh_backup

        try:
            check_file(args.expect, "--expect", JSON_SUFFIXES, args.force)
        except OutputError as exc:
            print(f"error: {exc} (with --update-golden; the old golden is then kept as "
                  f"{fresh_backup(args.expect)})", file=sys.stderr)
            return 2
    golden = None
    if args.expect and not args.update_golden:
        try:
            golden = SessionReport.read(args.expect)
        except ReportError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    result, code = run_replay(args)
    if result is None:
        return code
    report = result.report
    print(report.summary())
    physics = getattr(result, "physics", None)
    if physics is not None:
        print(physics_summary(physics))
    from morphoarms_ros.outputs import OutputError, output_file

    force = getattr(args, "force", False)
    try:
        if args.json:
            print(f"report: {write_report(report, args.json, physics, force)}")
        if args.picture:
            with output_file(args.picture, "--picture", force) as temporary:
                draw(result.trace, args.bag, temporary)
            print(f"picture: {args.picture}")
            if physics is not None:
                twin = twin_picture_path(args.picture)
                with output_file(twin, "--picture (the twin's)", force) as temporary:
                    draw_twin_picture(result, temporary)
                print(f"picture: {twin}")
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if physics is not None and physics["tipped_over"]:
        from morphoarms_ros.twin.replay import TIPPED_OVER_EXIT, tipped_sentence

        print(f"error: {tipped_sentence(physics)}", file=sys.stderr)
        return TIPPED_OVER_EXIT
    if args.record:
        print(f"recorded: {args.record}")
    if args.update_golden:
        from pathlib import Path

        from morphoarms_ros.outputs import fresh_backup, write_output

        old = Path(args.expect)
        try:
            if old.is_file():
                backup = fresh_backup(old)     # never over an earlier backup
                write_output(backup, old.read_bytes(), "the golden's backup")
                print(f"previous golden kept as {backup}")
            print(f"golden updated: {report.write(args.expect, '--expect', force)}")
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        return 0
    if golden is not None:
        comparison = compare(report, golden, args.time_tolerance)
        for note in comparison.notes:
            print(f"note: {note}")
        if not comparison.equal:
            print(f"DIFFERS from {args.expect}:\n{comparison.diff}")
            return 1
        print(f"matches {args.expect}")
    return 0


def twin_picture_path(picture: str) -> str:
    """Where --physics draws the twin's picture: beside --picture, ``NAME_twin.png``."""
    from pathlib import Path

    path = Path(picture)
    return str(path.with_name(f"{path.stem}_twin{path.suffix}"))


def write_report(report, path, physics: dict | None, force: bool = False):
    """The report as JSON, with the ``physics`` section when there is one, written whole or
    not at all (OutputError)."""
    if physics is None:
        return report.write(path, "--json", force)
    import json

    from morphoarms_ros.outputs import write_output

    data = report.to_dict()
    data["physics"] = physics
    return write_output(path, json.dumps(data, indent=2) + "\n", "--json", force)


def physics_summary(physics: dict) -> str:
    pose = physics["final_body_pose"]
    worst = max(physics["peak_torque_ratio"].items(), key=lambda item: item[1])
    margin = physics["min_stability_margin_m"]
    lines = [
        "physics:    " + ("TIPPED OVER at t = %.2f s" % physics["tipped_at"] if physics["tipped_over"]
                          else "stayed up") + f", {len(physics['primitives'])} primitives on the twin",
        f"            final body pose x {pose['x']:.3f} m, y {pose['y']:.3f} m, yaw {pose['yaw']:.3f} rad",
        f"            peak torque / stall {worst[1]:.2f} ({worst[0]}); "
        f"{len(physics['saturated_s'])} servos saturated at some point",
        "            min stability margin " + ("n/a" if margin is None else f"{margin * 100:.1f} cm"),
        f"            ball_in_box: {physics['ball_in_box']}",
    ]
    return "\n".join(lines)


def draw_twin_picture(result, path):
    """The twin's picture into ``path`` (the caller's temporary for twin_picture_path)."""
    from morphoarms_ros.twin.picture import draw_twin

    run = result.physics_run
    kinematic = [(x, y) for _, x, y, _ in result.trace.body] if result.trace and result.trace.body else []
    return draw_twin(path, run.observer.path_samples(), kinematic,
                     run.observer.ball_path, run.twin.scene)


def draw(trace, bag, path) -> "object":
    from pathlib import Path

    from morphoarms_ros.session.picture import TaskLayout, draw_session

    folder = Path(bag) if Path(bag).is_dir() else Path(bag).parent
    layout = None
    for candidate in (folder / "layout.json", folder.parent / "layout.json"):
        if candidate.is_file():
            layout = TaskLayout.load(candidate)
            break
    # A bag folder named just "bag" (as data/demo_session/bag) is named by its parent.
    name = folder.parent.name if folder.name == "bag" else Path(bag).name
    return draw_session(trace, path, layout, title=f"MorphoArms session: {name}")
