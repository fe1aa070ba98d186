#!/usr/bin/env python3
"""Write a synthetic user study: a filled `morphoarms study init` folder with N participants.

Each participant's session is a scripted operator doing a short version of the paper's
task (forward steps, the switch to manipulation, one to three grasp trials, the switch
back, the steps back), written with the scripted-session tools at time_scale 0.25 with
the paper's gait (the default: its 4 s step) and 30 Hz, so a 10-participant study replays
in seconds. The questionnaire answers are drawn
from a seeded model of each participant's attitude (SUS near the paper's 70 +- 17, UEQ
scales near +1), with one participant answering the UEQ at random so that the
inconsistency heuristic has something to flag. The 15 TLX pairwise choices are included,
so the weighted TLX is computed too.

    .venv/bin/python scripts/make_synthetic_study.py --out /tmp/synthetic_study [--participants 10] [--seed 1]
"""
from __future__ import annotations

import argparse
import csv
import random
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from morphoarms_ros.session.scripted import write_scripted_session  # noqa: E402
from morphoarms_ros.study.answers import answer_columns, pair_columns  # noqa: E402
from morphoarms_ros.study.participants import COLUMNS as PARTICIPANT_COLUMNS  # noqa: E402
from morphoarms_ros.study.tables import tlx_tables, ueq_tables  # noqa: E402
from morphoarms_ros.study.template import (ANSWERS, PARTICIPANTS, SESSIONS,  # noqa: E402
                                           answers_header_comment, participant_ids,
                                           write_template)
from morphoarms_ros.vocabulary import Mode  # noqa: E402

RATE_HZ = 30.0
TIME_SCALE = 0.25
#: Where each UEQ scale's answers centre (on -3..+3) for an average participant.
UEQ_CENTRE = {"attractiveness": 1.3, "perspicuity": 0.9, "efficiency": 0.8,
              "dependability": 0.9, "stimulation": 1.2, "novelty": 1.0}
INCONSISTENT = 7   # this participant answers the UEQ at random


def task_gestures(steps: int, trials: int) -> tuple[list[tuple], float]:
    """(t, hand, command, mode) gestures of one short task run, and its duration (s); each
    gesture once the previous primitive has ended (the default gait at TIME_SCALE)."""
    from morphoarms_ros.gait import GaitConfig, GaitEngine
    from morphoarms_ros.session.scripted import next_gesture_time

    L, M = Mode.LOCOMOTION, Mode.MANIPULATION
    words = ([("right", "step_forward", L)] * steps + [("left", "switch_mode", L)]
             + [("left", "gripper_open", M), ("left", "gripper_close", M)] * trials
             + [("left", "switch_mode", M)] + [("right", "step_backward", L)] * steps)
    engine = GaitEngine(GaitConfig.from_files().with_changes(time_scale=TIME_SCALE))
    gestures, t = [], 1.5   # the recogniser calibrates neutral during the first second
    for hand, word, mode in words:
        gestures.append((t, hand, word, mode))
        t = next_gesture_time(engine, word, t)
    return gestures, t + 2.0


def _clip(value: float, low: int, high: int) -> int:
    return int(min(high, max(low, round(value))))


def answers_row(participant: str, index: int, rng: random.Random) -> list:
    attitude = rng.gauss(0.0, 0.6)
    tlx = [_clip(rng.gauss(centre - 2.5 * attitude, 2.5), 1, 20)
           for centre in (12, 7, 9, 7, 11, 7)]
    sus = []
    for number in range(1, 11):
        agree = 3.9 + 0.9 * attitude if number % 2 else 2.1 - 0.9 * attitude
        sus.append(_clip(rng.gauss(agree, 0.6), 1, 5))
    ueq = []
    for item in ueq_tables().items:
        if index == INCONSISTENT:
            ueq.append(rng.randint(1, 7))
            continue
        positive = _clip(rng.gauss(UEQ_CENTRE[item.scale] + 0.7 * attitude, 0.8), -3, 3)
        ueq.append(4 - positive if item.positive_left else positive + 4)
    pairs = [a if rng.random() < 0.5 else b for a, b in tlx_tables().pairs]
    return [participant, *tlx, *sus, *ueq, *pairs]


def participants_row(participant: str, rng: random.Random) -> list:
    return [participant, rng.randint(21, 34), rng.choice(["F", "M", "M"]),
            rng.choice(["none", "some", "some", "expert"]), rng.choice(["none", "some"])]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a new (or empty) folder")
    parser.add_argument("--participants", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    if not 1 <= args.participants <= 99:
        print("--participants must be 1..99", file=sys.stderr)
        return 2
    try:
        write_template(args.out, args.participants)
    except FileExistsError as exc:
        print(exc, file=sys.stderr)
        return 1
    rng = random.Random(args.seed)
    ids = participant_ids(args.participants)
    with (args.out / ANSWERS).open("w", newline="") as handle:
        handle.write("\n".join(answers_header_comment()) + "\n")
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(answer_columns() + pair_columns())
        for index, participant in enumerate(ids, start=1):
            writer.writerow(answers_row(participant, index, rng))
    with (args.out / PARTICIPANTS).open("w", newline="") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(PARTICIPANT_COLUMNS)
        for participant in ids:
            writer.writerow(participants_row(participant, rng))
    for participant in ids:
        gestures, duration = task_gestures(steps=rng.randint(1, 3), trials=rng.randint(1, 3))
        write_scripted_session(args.out / SESSIONS / participant / "bag", gestures,
                               rate=RATE_HZ, duration=duration, time_scale=TIME_SCALE,
                               noise=0.001, seed=rng.randint(0, 10_000))
    print(f"wrote {args.out}: {args.participants} participants with answers and one "
          f"session bag each")
    return 0


if __name__ == "__main__":
    sys.exit(main())
