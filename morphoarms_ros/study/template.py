"""``morphoarms study init DIR``: the study folder a lab fills in."""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path

from morphoarms_ros.study.answers import answer_columns
from morphoarms_ros.study.participants import COLUMNS as PARTICIPANT_COLUMNS
from morphoarms_ros.study.tables import tlx_tables, ueq_tables

ANSWERS = "answers.csv"
PARTICIPANTS = "participants.csv"
SESSIONS = "sessions"

#: Brooke (1996), the ten SUS statements in their standard order and alternation.
SUS_STATEMENTS = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)


def participant_ids(count: int) -> list[str]:
    width = max(2, len(str(count)))
    return [f"P{i:0{width}d}" for i in range(1, count + 1)]


def answers_header_comment() -> list[str]:
    tlx = tlx_tables()
    lines = ["# One row per participant. Lines starting with # are comments.",
             "# NASA-TLX, the paper's sheet: each subscale 1 (very low) .. 20 (very high); for",
             "#   performance 1 = perfect, 20 = failure.",
             "#   " + ", ".join(f"tlx_{s} = {tlx.labels[s]}" for s in tlx.subscales),
             "#   Optional weighted TLX: add the 15 columns tlx_pair_<a>_<b> (a before b in the",
             "#   order above) holding the name of the subscale chosen as more important.",
             "# SUS: 1 = strongly disagree .. 5 = strongly agree.",
             ]
    lines += [f"#   sus_{i}: {s}" for i, s in enumerate(SUS_STATEMENTS, start=1)]
    lines.append("# UEQ: 1 = the left term .. 7 = the right term, as printed on the sheet.")
    lines += [f"#   ueq_{item.number}: {item.left} (1) .. {item.right} (7)"
              for item in ueq_tables().items]
    return lines


def _csv_line(cells: list[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


README = """# MorphoArms user study: {name}

Fill in, then run `morphoarms study report {name}` (or `morphoarms study score
{name}/answers.csv` for the questionnaires alone). Design notes and sources: docs/study.md.

- `participants.csv`: one row per participant: `participant` (an id such as P01; it names
  the sessions folder), `age` (years), `sex`, `arm_experience` and `mocap_experience`
  (free text such as none, some, expert; the report counts each answer).
- `answers.csv`: one row per participant with the questionnaires, answered on paper or
  on screen right after the task (the comment lines at its top give every item's text):
  - `tlx_mental` .. `tlx_frustration`: NASA-TLX, whole numbers 1..20;
  - `sus_1` .. `sus_10`: SUS, 1..5, in the standard item order;
  - `ueq_1` .. `ueq_26`: UEQ, 1..7 from the left term to the right term, in the official
    item order;
  - optionally the 15 `tlx_pair_<a>_<b>` columns for the weighted TLX, and `notes`.
- `sessions/<participant>/`: that participant's session bags (`morphoarms record` writes
  them): each bag is one run of the task and one row of Table I.

Every answer must be filled; a blank, out-of-range or duplicate entry stops the report
with the file, row and column named. `--allow-missing` reports partial data instead and
lists what was missing.
"""


def check_template_folder(folder: str | Path) -> None:
    """FileExistsError unless ``folder`` is new or an empty folder (nothing is overwritten)."""
    folder = Path(folder)
    if os.path.lexists(folder) and (not folder.is_dir() or folder.is_symlink()
                                    or any(folder.iterdir())):
        raise FileExistsError(f"{folder} exists and is not an empty folder; choose a new one")


def write_template(folder: str | Path, participants: int = 10,
                   name: str | None = None) -> list[Path]:
    """Write the template into ``folder`` (new, or an empty folder, or the temporary folder
    ``study init`` builds it in, which may hold only the suite's marker; ``name`` is the
    study's name in the README, default the folder's). Raises FileExistsError when the
    folder holds anything else: nothing is overwritten."""
    from morphoarms_ros.outputs import MARKER

    folder = Path(folder)
    if os.path.lexists(folder) and (not folder.is_dir() or any(
            p.name != MARKER for p in folder.iterdir())):
        raise FileExistsError(f"{folder} exists and is not an empty folder; choose a new one")
    if participants < 1:
        raise ValueError("a study needs at least one participant")
    ids = participant_ids(participants)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    answers = "\n".join(answers_header_comment()) + "\n" + _csv_line(answer_columns())
    answers += "".join(_csv_line([p] + [""] * (len(answer_columns()) - 1)) for p in ids)
    people = ("# One row per participant, as the paper reports them.\n"
              + _csv_line(PARTICIPANT_COLUMNS)
              + "".join(_csv_line([p] + [""] * (len(PARTICIPANT_COLUMNS) - 1)) for p in ids))
    for name, text in ((ANSWERS, answers), (PARTICIPANTS, people),
                       ("README.md", README.format(name=name or folder.name))):
        (folder / name).write_text(text)
        written.append(folder / name)
    for p in ids:
        (folder / SESSIONS / p).mkdir(parents=True)
        written.append(folder / SESSIONS / p)
    return written

