"""``morphoarms metrics BAG...``: the paper's Table I columns per session and over all."""
from __future__ import annotations

import sys


def register(subparsers) -> None:
    from morphoarms_ros.commands._arguments import nonempty

    parser = subparsers.add_parser(
        "metrics", help="the paper's task metrics (Table I) of session bags",
        description="Experiment, walk-to-goal, telemanipulation and walk-to-start times and "
                    "the number of grasp trials of each session (definitions: "
                    "docs/sessions.md). A bag that recorded /gait_status is measured from "
                    "its recorded stream; a bag of hand poses only is replayed in core mode.")
    parser.add_argument("bags", metavar="BAG", nargs="+", type=nonempty(),
                        help="a session bag: a folder with metadata.yaml, or one .mcap or .db3 file")
    parser.add_argument("--replay", action="store_true",
                        help="always replay the hand poses, even if the bag recorded /gait_status")
    parser.add_argument("--json", metavar="FILE", default=None, type=nonempty(),
                        help="write {bag: metrics} as JSON, keyed by each BAG as given")
    parser.add_argument("--longest-span", action="store_true",
                        help="when a bag's clock jumps (a gap of more than 5 minutes between "
                             "two messages), measure only its longest consistent span, by "
                             "replaying its hand poses, instead of refusing it")
    parser.add_argument("--force", action="store_true", help="overwrite an existing --json file")
    parser.set_defaults(func=run)


def session_metrics(bag: str, replay: bool = False,
                    longest_span: bool = False) -> tuple[str, dict]:
    """(where the stream came from, metrics dict) of one bag; BagError/ReplayError on failure.
    A bag whose clock jumps is refused (ClockJumpError, a BagError), or with
    ``longest_span`` its longest consistent span is replayed and measured."""
    from morphoarms_ros.session.bags import SessionBag
    from morphoarms_ros.session.clock import check_clock
    from morphoarms_ros.session.core_replay import replay_core
    from morphoarms_ros.session.from_topics import report_from_recording

    if not replay:
        with SessionBag(bag) as opened:
            if check_clock(opened, None, longest_span) is not None:
                replay = True           # the recorded stream covers every span: replay one
    report = None if replay else report_from_recording(bag)
    if report is not None:
        return "recorded /gait_status", report.metrics
    result = replay_core(bag, trace=False, longest_span=longest_span)
    return "core replay", result.report.metrics


def run(args) -> int:
    import json

    from morphoarms_ros.outputs import (JSON_SUFFIXES, OutputError, check_file,
                                        check_not_input, write_output)
    from morphoarms_ros.session.bags import BagError, cut_short
    from morphoarms_ros.session.core_replay import ReplayError
    from morphoarms_ros.session.metrics import format_metrics, format_table

    if args.json:
        try:
            check_file(args.json, "--json", JSON_SUFFIXES, force=args.force)
            check_not_input(args.json, "--json", {f"the bag {b}": b for b in args.bags})
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    doubled = _doubled(args.bags)
    if doubled:
        print(f"error: {doubled}", file=sys.stderr)
        return 2
    rows = []
    failed = 0
    for bag in args.bags:
        try:
            source, metrics = session_metrics(bag, args.replay, args.longest_span)
        except (BagError, ReplayError, ValueError) as exc:
            partial = cut_short(bag)
            print(f"{bag}: error: {exc}" + (f"; {partial}" if partial else ""),
                  file=sys.stderr)
            failed += 1
            continue
        print(f"{bag} ({source}): {format_metrics(metrics)}")
        partial = cut_short(bag)
        if partial:
            print(f"warning: {bag}: {partial}; its figures cover only what was recorded",
                  file=sys.stderr)
        rows.append((bag, metrics))
    if rows:
        print()
        print(format_table(_labels(rows)))
    if args.json:
        # keyed by the bag as given: two bags that share a file name both stay
        try:
            write_output(args.json, json.dumps({bag: m for bag, m in rows}, indent=2) + "\n",
                         "--json", args.force)
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    return 1 if failed else 0


def _doubled(bags: list[str]) -> str | None:
    """The sentence refusing a bag given twice (the same path, resolved), or None."""
    import os

    seen: dict[str, str] = {}
    for bag in bags:
        key = os.path.realpath(bag)
        if key in seen:
            return (f"{bag} and {seen[key]} are the same bag; give each bag once")
        seen[key] = bag
    return None


def _labels(rows: list[tuple[str, dict]]) -> list[tuple[str, dict]]:
    """Short row labels for the table (the bag's name, or the folder's for a folder named
    "bag"), the full path where two bags would share a label."""
    from pathlib import Path

    def short(bag: str) -> str:
        return Path(bag).name if Path(bag).name != "bag" else str(bag)

    names = [short(bag) for bag, _ in rows]
    return [(name if names.count(name) == 1 else bag, m)
            for name, (bag, m) in zip(names, rows)]
