"""Bad study input as sentences that name the file, the row and the column."""
from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator


@dataclass(frozen=True)
class Problem:
    file: str
    message: str
    row: int | None = None        # the line in the file (a spreadsheet shows the same row)
    column: str | None = None

    def sentence(self) -> str:
        where = [self.file]
        if self.row is not None:
            where.append(f"row {self.row}")
        if self.column is not None:
            where.append(f"column {self.column}")
        return f"{', '.join(where)}: {self.message}"


class StudyInputError(Exception):
    """One or more problems in the study's files (all of them, so one run lists them all)."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        super().__init__("\n".join(p.sentence() for p in self.problems))


class Collector:
    """Where a file's problems go: errors, or (with allow_missing) notes of missing data
    into ``missing``."""

    def __init__(self, shown: str, allow_missing: bool, missing: list[Problem]):
        self.shown, self.allow_missing, self.missing_notes = shown, allow_missing, missing
        self.problems: list[Problem] = []

    def error(self, message: str, row: int | None = None, column: str | None = None) -> None:
        self.problems.append(Problem(self.shown, message, row, column))

    def missing(self, message: str, row: int | None = None, column: str | None = None) -> None:
        problem = Problem(self.shown, message, row, column)
        (self.missing_notes if self.allow_missing else self.problems).append(problem)


#: The longest cell a study CSV may hold (the csv module's own default limit).
MAX_CELL = 128 * 1024


def _records(text: str) -> Iterator[tuple[int, str]]:
    """(first line number, text) of each CSV record, a quoted cell spanning lines (as
    Excel writes a notes cell with line breaks) kept in one record; comment lines ('#')
    and blank lines outside a quoted cell are skipped."""
    pending: list[str] = []
    start = 0
    quotes = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if not pending:
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            start = number
        pending.append(line)
        quotes += line.count('"')
        if quotes % 2 == 0:
            yield start, "\n".join(pending)
            pending, quotes = [], 0
    if pending:
        yield start, "\n".join(pending)


def read_rows(path: Path, shown: str) -> tuple[int, list[str], Iterator[tuple[int, list[str]]]]:
    """(header line, header cells, (line, cells) of each data row) of a CSV file whose
    lines starting with '#' are comments and blank lines are skipped; a quoted cell may
    span lines. ``shown`` names the file in problems. Raises StudyInputError when it is not
    a regular file, cannot be read, has no header, uses ';' or tabs, has a cell over 128 KiB
    or a quote left open."""
    from morphoarms_ros.inputs import InputFileError, read_input_bytes

    try:
        data = read_input_bytes(path, "the file")
    except InputFileError as exc:
        if not os.path.lexists(path):
            raise StudyInputError([Problem(shown, "no such file")]) from None
        if os.path.isdir(path):
            raise StudyInputError([Problem(shown, "is a folder, not a CSV file")]) from None
        message = str(exc).replace(f"the file {path} ", "").replace(f"the file {path}: ", "")
        raise StudyInputError([Problem(shown, message)]) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise StudyInputError([Problem(shown, f"is not UTF-8 text (byte {exc.start}); "
                                              "save it as CSV UTF-8")]) from None
    parsed = []
    for line, record in _records(text):
        if len(record) > MAX_CELL and max((len(c) for c in _cells_unchecked(record)),
                                          default=0) > MAX_CELL:
            raise StudyInputError([Problem(shown, f"a cell is longer than {MAX_CELL // 1024} "
                                                  "KiB; is this the right file?", line)])
        try:
            rows = list(csv.reader(io.StringIO(record, newline="")))
        except csv.Error as exc:
            raise StudyInputError([Problem(shown, f"is not valid CSV ({exc})", line)]) from None
        if record.count('"') % 2:
            raise StudyInputError([Problem(shown, "a quoted cell is never closed", line)])
        parsed.append((line, rows[0] if rows else []))
    if not parsed:
        raise StudyInputError([Problem(shown, "has no header row")])
    (header_line, header), body = parsed[0], parsed[1:]
    header = [cell.strip() for cell in header]
    if len(header) == 1 and ";" in header[0]:
        raise StudyInputError([Problem(shown, "columns are separated by ';'; save it with "
                                              "commas (CSV UTF-8)", header_line)])
    if len(header) == 1 and "\t" in header[0]:
        raise StudyInputError([Problem(shown, "columns are separated by tabs (a TSV file); "
                                              "save it with commas (CSV UTF-8)", header_line)])
    return header_line, header, iter(body)


def _cells_unchecked(record: str) -> list[str]:
    """The cells of a record, read with no size limit (to measure them)."""
    limit = csv.field_size_limit()
    csv.field_size_limit(max(limit, len(record) + 1))
    try:
        return next(csv.reader(io.StringIO(record, newline="")), [])
    except csv.Error:
        return [record]
    finally:
        csv.field_size_limit(limit)
