"""``morphoarms demo`` (``make demo``): the bundled session through the real nodes."""
from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEMO_SESSION = REPO / "data" / "demo_session"
#: The paper's task on the physics twin (scripts/make_paper_task_session.py): the session
#: ``demo --physics`` replays, checked against the outcome recorded with it.
PAPER_TASK_SESSION = REPO / "data" / "paper_task_session"
OUT = REPO / "out" / "demo"


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo", help="replay the bundled demo session through the real nodes",
        description="A scripted operator does the paper's task (walk to the object, switch "
                    "to manipulation, grasp, drop into the box, switch back, walk back). Its "
                    "bag is replayed through gesture_node, gait_node and serial_bridge_node "
                    "to the simulated STM32; the recognised commands print as they happen, "
                    "then a summary, the metrics and the picture's path. Writes "
                    f"{OUT / 'report.json'} and {OUT / 'session.png'} unless told otherwise.")
    from morphoarms_ros.commands._arguments import nonempty
    from morphoarms_ros.commands.replay import add_replay_arguments

    add_replay_arguments(parser)
    parser.set_defaults(mode="ros", func=run, bag=None,
                        json=str(OUT / "report.json"), picture=str(OUT / "session.png"))
    parser.add_argument("--session", dest="bag", metavar="BAG", type=nonempty(),
                        help="another session bag (default: data/demo_session/bag; with "
                             "--physics data/paper_task_session/bag, the paper's task on the twin)")
    parser.add_argument("--golden", default=None, type=nonempty(),
                        help="golden report the replay is checked against (default: "
                             "data/demo_session/golden.json for the demo session; none for "
                             "another --session). The paper's task (--physics) is checked "
                             "against its recorded outcome instead")


def _explain(event) -> str:
    if not event.accepted and event.reason == "busy":
        return ("part of the script: the operator repeats the gesture while the step still "
                "runs, and the gait refuses it")
    return ""


def run(args) -> int:
    from morphoarms_ros.commands.replay import (draw, draw_twin_picture, physics_summary,
                                                run_replay, twin_picture_path, write_report)
    from morphoarms_ros.session.golden import compare
    from morphoarms_ros.session.report import ReportError, SessionReport

    paper_task = args.bag is None and args.physics
    golden_path = args.golden
    if golden_path is None and args.bag is None and not paper_task:
        golden_path = str(DEMO_SESSION / "golden.json")
    if paper_task and golden_path is not None:
        print("error: --golden: the paper's task is checked against its recorded outcome "
              f"({PAPER_TASK_SESSION / 'outcome.json'}), not a golden report", file=sys.stderr)
        return 2
    golden = None
    if golden_path is not None:  # read first: a golden that cannot be read fails before the run
        try:
            golden = SessionReport.read(golden_path)
        except ReportError as exc:
            print(f"error: --golden: {exc}", file=sys.stderr)
            return 2
    if args.bag is None:
        args.bag = str((PAPER_TASK_SESSION if paper_task else DEMO_SESSION) / "bag")
    if not Path(args.bag).exists():
        maker = "make_paper_task_session.py" if paper_task else "make_demo_session.py"
        print(f"error: no demo session at {args.bag} (scripts/{maker} writes it)", file=sys.stderr)
        return 1
    if args.physics:
        args.mode = "core"  # the twin replaces the cores' kinematic body simulator
    if args.physics:
        how = "pure cores with the MuJoCo physics twin behind the simulated STM32"
    elif args.mode != "ros":
        how = "pure cores (core mode)"
    elif getattr(args, "realtime", False):
        how = ("real nodes (gesture_node, gait_node, serial_bridge_node) as processes on "
               "wall-paced sim time, to the simulated STM32 on a pty")
    else:
        how = ("real nodes (gesture_node, gait_node, serial_bridge_node) in lockstep on sim "
               "time, to the simulated STM32 through the bridge's serial transport")
    header = f"MorphoArms demo: {args.bag} through the {how}"
    if any(Path(p).parent == OUT for p in (args.json, args.picture) if p):
        from morphoarms_ros.outputs import OutputError, own_folder

        try:
            own_folder(OUT, "the demo's output folder")
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    result, code = run_replay(args, announce_header=header, explain=_explain)
    if result is None:
        return code
    report = result.report
    print("\nsummary")
    print(report.summary())
    if getattr(result, "wall_time", None):
        print(f"wall time: {result.wall_time:.1f} s for {report.duration:.0f} s of session")
    physics = getattr(result, "physics", None)
    if physics is not None:
        print(physics_summary(physics))
    print(f"report:  {write_report(report, args.json, physics)}")
    print(f"picture: {draw(result.trace, args.bag, args.picture)}")
    if physics is not None:
        print(f"picture: {draw_twin_picture(result, twin_picture_path(args.picture))} (the twin's path, the ball)")
        if physics["tipped_over"]:
            from morphoarms_ros.twin.replay import TIPPED_OVER_EXIT, tipped_sentence

            print(f"error: {tipped_sentence(physics)}", file=sys.stderr)
            return TIPPED_OVER_EXIT
    if paper_task:
        return _check_paper_task(physics)
    if golden is None:
        print("note: no --golden given for this session: nothing checked")
        return 0
    comparison = compare(report, golden)
    if comparison.equal:
        print(f"commands, primitives and serial stream match the golden report {golden_path}"
              if not comparison.notes else
              f"commands and primitives match the golden report {golden_path}")
        return 0
    print(f"DIFFERS from the golden report {golden_path}:\n{comparison.diff}")
    return 1


def _check_paper_task(physics: dict) -> int:
    """The paper-task replay against the outcome its script recorded (the demo golden
    belongs to the kinematic demo session)."""
    import json

    outcome_path = PAPER_TASK_SESSION / "outcome.json"
    try:
        recorded = json.loads(outcome_path.read_text())["replay"]["ball_in_box"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"note: no recorded outcome to check against ({outcome_path}: {exc})")
        return 0 if physics["ball_in_box"] else 1
    verdict = "the ball is in the box" if physics["ball_in_box"] else "the ball is NOT in the box"
    if physics["ball_in_box"] == recorded:
        print(f"paper's task: {verdict}, as recorded in {outcome_path}")
        return 0 if physics["ball_in_box"] else 1
    print(f"paper's task: {verdict}, but {outcome_path} recorded ball_in_box: {recorded}")
    return 1
