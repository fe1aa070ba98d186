"""``morphoarms study init|score|report``: the user-study toolkit (docs/study.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    from morphoarms_ros.commands._arguments import bounded

    parser = subparsers.add_parser(
        "study", help="user study: folder template, questionnaire scores, the paper's report",
        description="The paper's user study from raw data: NASA-TLX, SUS and UEQ scored with "
                    "the published rules and tables, Table I from every participant's bags "
                    "(docs/study.md).")
    sub = parser.add_subparsers(dest="study_command", metavar="STEP", required=True)
    formatter = argparse.ArgumentDefaultsHelpFormatter

    init = sub.add_parser("init", help="write a study folder template to fill in",
                          formatter_class=formatter,
                          description="Write DIR/participants.csv, DIR/answers.csv (every "
                                      "item's text in its header comment), DIR/sessions/<id>/ "
                                      "and a README. DIR must be new or empty.")
    init.add_argument("folder", metavar="DIR", type=Path,
                      help="the study folder to create (new, or an empty folder)")
    init.add_argument("--participants", type=bounded(1, 1000, integer=True), default=10,
                      help="how many participant rows and sessions folders (P01, P02, ...)")
    init.set_defaults(func=run_init)

    score = sub.add_parser("score", help="score answers.csv (SUS, NASA-TLX, UEQ)",
                           formatter_class=formatter,
                           description="SUS with its Sauro-Lewis percentile and Bangor "
                                       "adjective, raw (and weighted) NASA-TLX, the six UEQ "
                                       "scales with Cronbach's alpha, the benchmark category "
                                       "and the inconsistency flags.")
    score.add_argument("answers", metavar="ANSWERS.csv", type=Path,
                       help="the questionnaire answers (the answers.csv of study init)")
    score.add_argument("--json", metavar="OUT", type=_path, default=None,
                       help="write the scores as JSON")
    score.add_argument("--force", action="store_true", help="overwrite an existing --json file")
    _common(score)
    score.set_defaults(func=run_score)

    report = sub.add_parser("report", help="the paper's tables and figures for a study folder",
                            formatter_class=formatter,
                            description="Table I from each participant's session bags (as "
                                        "`morphoarms metrics`), the questionnaires, as "
                                        "report.md, CSV and JSON files and three figures.")
    report.add_argument("folder", metavar="DIR", type=Path,
                        help="a study folder (participants.csv, answers.csv, sessions/)")
    report.add_argument("--out", metavar="OUT", type=_path, default=None,
                        help="report folder (default DIR/report): new, empty, or one this "
                             "command wrote before (it is rewritten)")
    report.add_argument("--replay", action="store_true",
                        help="always replay the hand poses, even if a bag recorded /gait_status")
    _common(report)
    report.set_defaults(func=run_report)


def _path(text: str) -> Path:
    """An argparse type: a path that is not empty ("" is a mistake, not the current folder)."""
    from morphoarms_ros.commands._arguments import nonempty

    return Path(nonempty()(text))


def _common(parser) -> None:
    from morphoarms_ros.commands._arguments import bounded
    from morphoarms_ros.study.tables import ueq_tables

    parser.add_argument("--ueq-suspicious-at", metavar="N", type=bounded(1, 6, integer=True),
                        default=ueq_tables().scales_to_flag,
                        help="flag a UEQ response as suspicious when N or more of its six "
                             "scales are answered inconsistently (best and worst item more "
                             "than 3 apart); the UEQ handbook says 2 or 3, its data analysis "
                             "tool uses 3")
    parser.add_argument("--allow-missing", action="store_true",
                        help="report partial data (blank answers, participants without "
                             "sessions or answers, unreadable bags) instead of failing")
    parser.add_argument("--tlx-100", action="store_true",
                        help="rescale NASA-TLX ratings from the 1..20 sheet to 0..100 (x 5)")


def _fail(exc) -> int:
    from morphoarms_ros.study.problems import StudyInputError

    lines = [p.sentence() for p in exc.problems] if isinstance(exc, StudyInputError) else [str(exc)]
    for line in lines:
        print(f"error: {line}", file=sys.stderr)
    return 1


def run_init(args) -> int:
    from morphoarms_ros.study.template import check_template_folder, write_template

    from morphoarms_ros.outputs import output_folder

    try:
        check_template_folder(args.folder)
        with output_folder(args.folder, "DIR", marker=False) as building:
            written = write_template(building, args.participants, name=args.folder.name)
    except (FileExistsError, ValueError) as exc:   # OutputError is a ValueError
        return _fail(exc)
    print(f"wrote {args.folder}: answers.csv, participants.csv, README.md and "
          f"{args.participants} sessions folders ({len(written)} entries); fill them in, then "
          f"run `morphoarms study report {args.folder}`")
    return 0


def run_score(args) -> int:
    import json

    from morphoarms_ros.outputs import (JSON_SUFFIXES, OutputError, check_file,
                                        check_not_input, write_output)
    from morphoarms_ros.study.answers import read_answers
    from morphoarms_ros.study.problems import StudyInputError
    from morphoarms_ros.study.scoring import score_sheet, summary_lines

    try:
        if args.json:
            check_file(args.json, "--json", JSON_SUFFIXES, args.force)
            check_not_input(args.json, "--json", {"the answers file": args.answers})
    except OutputError as exc:
        return _fail(exc)
    try:
        sheet = read_answers(args.answers, args.allow_missing)
    except StudyInputError as exc:
        return _fail(exc)
    scores = score_sheet(sheet, args.tlx_100, args.ueq_suspicious_at)
    print("\n".join(summary_lines(scores)))
    if args.json:
        data = {"answers": str(args.answers), **scores.to_dict()}
        try:
            written = write_output(args.json, json.dumps(data, indent=2) + "\n", "--json",
                                   args.force)
        except OutputError as exc:
            return _fail(exc)
        print(f"wrote {written}")
    return 0


def bag_metrics(replay: bool = False):
    """The metrics function of the report: `morphoarms metrics`' own, one bag at a time."""
    from morphoarms_ros.commands.metrics import session_metrics
    from morphoarms_ros.session.bags import BagError
    from morphoarms_ros.study.study import SessionUnreadable

    def measure(bag: Path) -> tuple[str, dict]:
        try:
            return session_metrics(str(bag), replay)
        except (BagError, ValueError) as exc:  # a ReplayError is a ValueError
            raise SessionUnreadable(str(exc)) from None

    return measure


def run_report(args) -> int:
    from morphoarms_ros.outputs import OutputError, check_folder, output_folder
    from morphoarms_ros.session.bags import cut_short
    from morphoarms_ros.study.problems import StudyInputError
    from morphoarms_ros.study.report import write_report
    from morphoarms_ros.study.scoring import summary_lines
    from morphoarms_ros.study.study import load_study

    if not args.folder.is_dir():
        return _fail(f"{args.folder}: no such study folder (make one with "
                     "`morphoarms study init`)")
    target = args.out or args.folder / "report"
    try:
        check_folder(target, "--out")   # checked before the bags are measured
    except OutputError as exc:
        return _fail(exc)
    try:
        study = load_study(args.folder, bag_metrics(args.replay), args.allow_missing,
                           args.tlx_100, args.ueq_suspicious_at, incomplete_of=cut_short)
        # built in a temporary sibling and swapped in whole: a failure or Ctrl-C leaves
        # the old report (or none), never a mix of the two runs
        with output_folder(target, "--out") as building:
            written = [p.relative_to(building) for p in write_report(study, building)]
    except (StudyInputError, OutputError) as exc:
        return _fail(exc)
    print("\n".join(summary_lines(study.questionnaires)))
    for note in study.notes:
        print(f"note: {note}")
    print(f"wrote {target}: " + ", ".join(str(p) for p in written))
    return 0
