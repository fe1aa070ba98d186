"""answers.csv: one row per participant with the three questionnaires' answers, checked
cell by cell. The columns are the issue's: participant, tlx_<subscale> (1..20),
sus_1..sus_10 (1..5), ueq_1..ueq_26 (1..7), and optionally the 15 TLX pairwise choices
tlx_pair_<a>_<b> (the chosen subscale's name) and a free-text ``notes`` column."""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from morphoarms_ros.numbers import parse_integer
from morphoarms_ros.study.problems import Collector, Problem, StudyInputError, read_rows
from morphoarms_ros.study.tables import sus_tables, tlx_tables, ueq_tables

PARTICIPANT = "participant"
NOTES = "notes"
_PARTICIPANT_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def tlx_columns() -> list[str]:
    return [f"tlx_{s}" for s in tlx_tables().subscales]


def sus_columns() -> list[str]:
    return [f"sus_{i}" for i in range(1, sus_tables().items + 1)]


def ueq_columns() -> list[str]:
    return [f"ueq_{item.number}" for item in ueq_tables().items]


def pair_columns() -> list[str]:
    return [f"tlx_pair_{a}_{b}" for a, b in tlx_tables().pairs]


def answer_columns() -> list[str]:
    """The required columns, in the template's order."""
    return [PARTICIPANT] + tlx_columns() + sus_columns() + ueq_columns()


def _ranges() -> dict[str, tuple[int, int]]:
    out = {c: tlx_tables().answer_range for c in tlx_columns()}
    out.update({c: sus_tables().answer_range for c in sus_columns()})
    out.update({c: ueq_tables().answer_range for c in ueq_columns()})
    return out


def participant_problem(participant: str, seen: dict[str, int], shown: str,
                        line: int) -> Problem | None:
    """The problem with a row's participant id, if any: blank, unusable as the name of
    their sessions/ folder, or already seen (``seen``: participant -> row)."""
    why = None
    if not participant:
        why = "the participant is blank"
    elif not _PARTICIPANT_ID.match(participant):
        why = (f"participant {participant!r} must be letters, digits, '_', '-' or '.' (it "
               "names the sessions/ folder)")
    elif participant in seen:
        why = f"participant {participant} appears twice (first in row {seen[participant]})"
    return None if why is None else Problem(shown, why, line, PARTICIPANT)


@dataclass
class AnswerSheet:
    """The checked answers. Values are ints, or None for a cell left blank (only with
    allow_missing, each such cell also in ``missing``)."""
    file: str
    participants: list[str] = field(default_factory=list)
    rows: dict[str, dict[str, int | None]] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)
    #: participant -> {(a, b): chosen subscale or None}; empty when the sheet has no pairs
    pairs: dict[str, dict[tuple[str, str], str | None]] = field(default_factory=dict)
    missing: list[Problem] = field(default_factory=list)

    def answers(self, columns: list[str]) -> dict[str, list[int | None]]:
        """participant -> the values of ``columns``, in participant order."""
        return {p: [self.rows[p][c] for c in columns] for p in self.participants}

    @property
    def has_pairs(self) -> bool:
        return bool(self.pairs)


def read_answers(path: str | Path, allow_missing: bool = False,
                 shown: str | None = None) -> AnswerSheet:
    """Read and check answers.csv. Raises StudyInputError listing every problem: a missing
    or unknown column, a blank, non-integer or out-of-range answer, a duplicate or badly
    named participant. With ``allow_missing`` a blank cell or a missing answer column is
    recorded in ``sheet.missing`` instead."""
    path = Path(path)
    shown = shown or str(path)
    header_line, header, body = read_rows(path, shown)
    sheet = AnswerSheet(shown)
    found = Collector(shown, allow_missing, sheet.missing)
    with_pairs = _check_header(header, header_line, found)
    index = {c: i for i, c in enumerate(header)}
    for line, cells in body:
        cells = [c.strip() for c in cells]
        if len(cells) > len(header) and any(cells[len(header):]):
            found.error(f"{len(cells)} cells but {len(header)} columns", line)
        cells += [""] * (len(header) - len(cells))
        participant = cells[index[PARTICIPANT]]
        problem = participant_problem(participant, sheet.lines, shown, line)
        if problem:
            found.problems.append(problem)
            continue
        sheet.rows[participant] = _answers_of(participant, cells, index, line, found)
        if with_pairs:
            sheet.pairs[participant] = _pairs_of(participant, cells, index, line, found)
        sheet.participants.append(participant)
        sheet.lines[participant] = line
    if not sheet.participants and not found.problems:
        found.error("has no participant rows")
    if found.problems:
        raise StudyInputError(found.problems)
    return sheet


def _check_header(header: list[str], line: int, found: Collector) -> bool:
    """Unknown, doubled and missing columns; whether the 15 TLX pair columns are there."""
    known = set(answer_columns()) | set(pair_columns()) | {NOTES}
    for i, column in enumerate(header):
        if column not in known:
            found.error(f"unknown column {column!r}", line, column)
        if column in header[:i]:
            found.error("the column appears twice", line, column)
    if PARTICIPANT not in header:
        found.error("the required column is missing", line, PARTICIPANT)
        raise StudyInputError(found.problems)
    for column in answer_columns():
        if column not in header:
            found.missing("the required column is missing", line, column)
    present = [c for c in pair_columns() if c in header]
    if present and len(present) != len(pair_columns()):
        lacking = [c for c in pair_columns() if c not in header]
        found.error("weighted TLX needs all 15 pairwise columns; missing "
                    + ", ".join(lacking), line)
        return False
    return bool(present)


def _answers_of(participant: str, cells: list[str], index: dict[str, int], line: int,
                found: Collector) -> dict[str, int | None]:
    """One row's answers, each checked against its instrument's range (None if blank)."""
    columns = answer_columns()[1:]
    values: dict[str, int | None] = {c: None for c in columns}
    present = [c for c in columns if c in index]
    if present and not any(cells[index[c]] for c in present):
        found.missing(f"no answers yet for {participant} (every answer cell is blank)", line)
        return values
    ranges = _ranges()
    for column in present:
        text = cells[index[column]]
        low, high = ranges[column]
        if not text:
            found.missing(f"no answer for {participant}", line, column)
            continue
        try:
            value = parse_integer(text)    # 010 is ten; 1_0, 1.0 and 3 in Arabic digits are refused
        except ValueError:
            found.error(f"{text!r} is not a whole number from {low} to {high}", line, column)
            continue
        if not low <= value <= high:
            found.error(f"{value} is out of range {low}..{high}", line, column)
            continue
        values[column] = value
    return values


def _pairs_of(participant: str, cells: list[str], index: dict[str, int], line: int,
              found: Collector) -> dict[tuple[str, str], str | None]:
    """One row's 15 TLX pairwise choices (None if blank)."""
    choices: dict[tuple[str, str], str | None] = {}
    for (a, b), column in zip(tlx_tables().pairs, pair_columns()):
        text = cells[index[column]].lower()
        choices[(a, b)] = None
        if not text:
            found.missing(f"no choice for {participant}", line, column)
        elif text not in (a, b):
            found.error(f"{text!r} is neither {a!r} nor {b!r}", line, column)
        else:
            choices[(a, b)] = text
    return choices
