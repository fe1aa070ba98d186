"""participants.csv: who took part, as the paper reports them (age, sex, experience with
robot arms and with motion capture)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from morphoarms_ros.study.answers import PARTICIPANT, participant_problem
from morphoarms_ros.numbers import parse_integer
from morphoarms_ros.study.problems import Collector, Problem, StudyInputError, read_rows

COLUMNS = [PARTICIPANT, "age", "sex", "arm_experience", "mocap_experience"]
AGE_RANGE = (1, 120)


@dataclass
class ParticipantTable:
    file: str
    participants: list[str] = field(default_factory=list)
    rows: dict[str, dict[str, str | int | None]] = field(default_factory=dict)
    missing: list[Problem] = field(default_factory=list)


def read_participants(path: str | Path, allow_missing: bool = False,
                      shown: str | None = None) -> ParticipantTable:
    """Read and check participants.csv (StudyInputError listing every problem; with
    ``allow_missing`` blanks and missing columns go to ``table.missing``)."""
    path = Path(path)
    shown = shown or str(path)
    header_line, header, body = read_rows(path, shown)
    table = ParticipantTable(shown)
    found = Collector(shown, allow_missing, table.missing)
    for i, column in enumerate(header):
        if column not in COLUMNS:
            found.error(f"unknown column {column!r}", header_line, column)
        if column in header[:i]:
            found.error("the column appears twice", header_line, column)
    if PARTICIPANT not in header:
        found.error("the required column is missing", header_line, PARTICIPANT)
        raise StudyInputError(found.problems)
    for column in COLUMNS[1:]:
        if column not in header:
            found.missing("the required column is missing", header_line, column)
    index = {c: i for i, c in enumerate(header)}
    lines: dict[str, int] = {}
    for line, cells in body:
        cells = [c.strip() for c in cells]
        if len(cells) > len(header) and any(cells[len(header):]):
            found.error(f"{len(cells)} cells but {len(header)} columns", line)
        cells += [""] * (len(header) - len(cells))
        participant = cells[index[PARTICIPANT]]
        problem = participant_problem(participant, lines, shown, line)
        if problem:
            found.problems.append(problem)
            continue
        row: dict[str, str | int | None] = {c: None for c in COLUMNS[1:]}
        for column in (c for c in COLUMNS[1:] if c in index):
            text = cells[index[column]]
            if not text:
                found.missing(f"blank for {participant}", line, column)
            elif column == "age":
                row[column] = _age(text, line, found)
            else:
                row[column] = text
        lines[participant] = line
        table.participants.append(participant)
        table.rows[participant] = row
    if found.problems:
        raise StudyInputError(found.problems)
    return table


def _age(text: str, line: int, found: Collector) -> int | None:
    try:
        age = parse_integer(text)
    except ValueError:
        found.error(f"{text!r} is not a whole number of years", line, "age")
        return None
    if not AGE_RANGE[0] <= age <= AGE_RANGE[1]:
        found.error(f"{age} is out of range {AGE_RANGE[0]}..{AGE_RANGE[1]}", line, "age")
        return None
    return age
