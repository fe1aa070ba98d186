"""A filled study folder read and checked as a whole: the answers, the participants, every
participant's session bags measured (Table I) through a metrics function the caller gives
(the command passes ``morphoarms metrics``' own), and the consistency between the three."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from morphoarms_ros.study.answers import AnswerSheet, read_answers
from morphoarms_ros.study.participants import ParticipantTable, read_participants
from morphoarms_ros.study.problems import Problem, StudyInputError
from morphoarms_ros.study.scoring import Questionnaires, score_sheet
from morphoarms_ros.study.template import ANSWERS, PARTICIPANTS, SESSIONS

BAG_SUFFIXES = (".mcap", ".db3")


class SessionUnreadable(Exception):
    """Raised by a metrics function for a bag it cannot measure (the message says why)."""


#: bag path -> (where the figures came from, Table I metrics dict); SessionUnreadable on failure
MetricsFunction = Callable[[Path], tuple[str, dict]]


@dataclass(frozen=True)
class SessionRow:
    participant: str
    bag: str          # relative to the study folder
    source: str
    metrics: dict
    label: str


@dataclass
class Study:
    folder: Path
    sheet: AnswerSheet | None
    people: ParticipantTable | None
    questionnaires: Questionnaires | None
    sessions: list[SessionRow] = field(default_factory=list)
    #: partial data accepted with allow_missing, one sentence each
    notes: list[str] = field(default_factory=list)

    @property
    def participants(self) -> list[str]:
        """Everyone the study knows of, answers first, in file order."""
        seen: list[str] = []
        for source in ((self.sheet.participants if self.sheet else []),
                       (self.people.participants if self.people else []),
                       [row.participant for row in self.sessions]):
            seen += [p for p in source if p not in seen]
        return seen


def session_bags(folder: Path) -> tuple[list[Path], list[Path]]:
    """(bags, other entries) in one participant's sessions folder: a folder with
    metadata.yaml or holding one .mcap/.db3 file is a bag, as is a bare .mcap/.db3 file;
    the folder itself is one bag when it holds metadata.yaml."""
    if (folder / "metadata.yaml").exists():
        return [folder], []
    bags, other = [], []
    for entry in sorted(folder.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir() or entry.suffix in BAG_SUFFIXES:
            bags.append(entry)
        else:
            other.append(entry)
    return bags, other


def load_study(folder: str | Path, metrics_of: MetricsFunction, allow_missing: bool = False,
               scale_100: bool = False, ueq_suspicious_at: int | None = None,
               incomplete_of: Callable[[Path], str | None] = lambda bag: None) -> Study:
    """Read, check and measure a study folder. Raises StudyInputError listing every problem;
    with ``allow_missing`` the ones that only leave data out (blank answers, a participant
    without sessions or without answers, an unreadable bag, a bag whose recording was cut
    short: ``incomplete_of`` says why, or None) become ``study.notes``. Files in sessions/
    that are not bags are listed in the notes, never an error."""
    folder = Path(folder)
    if not folder.is_dir():
        raise StudyInputError([Problem(str(folder), "no such study folder (make one with "
                                                    "`morphoarms study init`)")])
    partial: list[Problem] = []
    sheet, people = _read_tables(folder, allow_missing, partial)
    ignored: list[Problem] = []
    with_bags = _session_folders(folder / SESSIONS, ignored)
    partial += _cross_check(folder, sheet, people, with_bags)
    rows = []
    for participant, bags in with_bags.items():
        for bag in bags:
            try:
                source, metrics = metrics_of(bag)
            except SessionUnreadable as exc:
                partial.append(Problem(str(bag), f"unreadable bag: {exc}"))
                continue
            incomplete = incomplete_of(bag)
            if incomplete:
                partial.append(Problem(str(bag), f"{incomplete}: its figures cover only what "
                                                 "was recorded"))
            label = participant if len(bags) == 1 else f"{participant}/{bag.name}"
            rows.append(SessionRow(participant, str(bag.relative_to(folder)), source, metrics,
                                   label))
    if partial and not allow_missing:
        raise StudyInputError(partial + [Problem(str(folder), "use --allow-missing to "
                                                              "report the partial data")])
    return Study(folder, sheet, people, score_sheet(sheet, scale_100, ueq_suspicious_at), rows,
                 [p.sentence() for p in partial + ignored])


def _read_tables(folder: Path, allow_missing: bool,
                 partial: list[Problem]) -> tuple[AnswerSheet, ParticipantTable]:
    """answers.csv and participants.csv, checked; blanks go to ``partial``."""
    problems: list[Problem] = []
    tables = {}
    for name, reader in ((ANSWERS, read_answers), (PARTICIPANTS, read_participants)):
        path = folder / name
        if name == PARTICIPANTS and allow_missing and not path.exists():
            partial.append(Problem(str(path), "no such file; no demographics"))
            tables[name] = ParticipantTable(str(path))
            continue
        try:
            tables[name] = reader(path, allow_missing, shown=str(path))
        except StudyInputError as exc:
            problems += exc.problems
            continue
        partial += tables[name].missing
    if problems:
        raise StudyInputError(problems)
    return tables[ANSWERS], tables[PARTICIPANTS]


def _session_folders(sessions: Path, ignored: list[Problem]) -> dict[str, list[Path]]:
    """participant -> their bags, for every sessions/<participant>/ holding any."""
    with_bags: dict[str, list[Path]] = {}
    if not sessions.is_dir():
        return with_bags
    for entry in sorted(p for p in sessions.iterdir() if not p.name.startswith(".")):
        if not entry.is_dir():
            ignored.append(Problem(str(entry), "is not a participant's folder; not used"))
            continue
        bags, other = session_bags(entry)
        ignored += [Problem(str(path), "is not a bag; not used") for path in other]
        if bags:
            with_bags[entry.name] = bags
    return with_bags


def _cross_check(folder: Path, sheet: AnswerSheet, people: ParticipantTable,
                 with_bags: dict[str, list[Path]]) -> list[Problem]:
    """Everyone with answers has a participants.csv row and sessions, and the other way
    round (without participants.csv, already noted, only answers and sessions)."""
    out = []
    answered = set(sheet.participants)
    listed = set(people.participants) if (folder / PARTICIPANTS).exists() else answered
    for p in sheet.participants:
        if p not in listed:
            out.append(Problem(str(folder / PARTICIPANTS), f"no row for {p}, who has answers "
                               f"(answers.csv row {sheet.lines[p]})", None, "participant"))
        if p not in with_bags:
            out.append(Problem(str(folder / SESSIONS / p), f"no session bags for {p}, who has "
                               f"answers (answers.csv row {sheet.lines[p]})"))
    for p in people.participants:
        if p not in answered:
            out.append(Problem(str(folder / ANSWERS), f"no row for {p}, who is in "
                               "participants.csv", None, "participant"))
    for p in with_bags:
        if p not in answered and p not in listed:
            out.append(Problem(str(folder / ANSWERS), f"no row for {p}, who has sessions in "
                               f"{folder / SESSIONS / p}", None, "participant"))
    return out
