"""``morphoarms study``: the template, the scores, the whole report of a synthetic
10-participant study (sessions written with the scripted-session tools, measured through
``morphoarms metrics``), and every kind of bad input named by file, row and column."""
from __future__ import annotations

import csv
import importlib.util
import json
import shutil
from pathlib import Path

import pytest

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.commands.metrics import session_metrics
from morphoarms_ros.study.answers import answer_columns

REPO = Path(__file__).resolve().parent.parent


def _synthetic_script():
    spec = importlib.util.spec_from_file_location("make_synthetic_study",
                                                  REPO / "scripts" / "make_synthetic_study.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study") / "synthetic"
    assert _synthetic_script().main(["--out", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study") / "small"
    assert _synthetic_script().main(["--out", str(folder), "--participants", "4"]) == 0
    return folder


@pytest.fixture
def study(small, tmp_path) -> Path:
    """A copy of a small synthetic study that a test may spoil."""
    return Path(shutil.copytree(small, tmp_path / "study"))


def _rows(path: Path) -> list[list[str]]:
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    return list(csv.reader(lines))


def _set_cell(path: Path, participant: str, column: str, value: str) -> int:
    """Change one answer; returns its row (file line) number."""
    lines = path.read_text().splitlines()
    header_at = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    header = next(csv.reader([lines[header_at]]))
    for i in range(header_at + 1, len(lines)):
        cells = next(csv.reader([lines[i]]))
        if cells[0] == participant:
            cells[header.index(column)] = value
            lines[i] = ",".join(cells)
            path.write_text("\n".join(lines) + "\n")
            return i + 1
    raise AssertionError(participant)


def test_init_writes_the_template_and_refuses_a_used_folder(tmp_path, capsys):
    folder = tmp_path / "lab"
    assert morphoarms(["study", "init", str(folder), "--participants", "3"]) == 0
    text = (folder / "answers.csv").read_text()
    assert "#   ueq_1: annoying (1) .. enjoyable (7)" in text
    assert "#   ueq_26: conservative (1) .. innovative (7)" in text
    assert "#   sus_2: I found the system unnecessarily complex." in text
    rows = _rows(folder / "answers.csv")
    assert rows[0] == answer_columns()
    assert [r[0] for r in rows[1:]] == ["P01", "P02", "P03"]
    assert _rows(folder / "participants.csv")[0] == ["participant", "age", "sex",
                                                      "arm_experience", "mocap_experience"]
    assert sorted(p.name for p in (folder / "sessions").iterdir()) == ["P01", "P02", "P03"]
    assert "allow-missing" in (folder / "README.md").read_text()
    capsys.readouterr()
    before = (folder / "answers.csv").read_text()
    assert morphoarms(["study", "init", str(folder)]) == 1
    assert "is not an empty folder" in capsys.readouterr().err
    assert (folder / "answers.csv").read_text() == before
    # the unfilled template: one sentence per participant, not one per cell
    assert morphoarms(["study", "score", str(folder / "answers.csv")]) == 1
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and "no answers yet for P01" in err[0]


def test_score_prints_and_writes_the_issue_json(synthetic, tmp_path, capsys):
    out = tmp_path / "scores.json"
    assert morphoarms(["study", "score", str(synthetic / "answers.csv"), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "percentile" in printed and "UEQ novelty" in printed and "flag: P07" in printed
    data = json.loads(out.read_text())
    assert set(data["sus"]) >= {"mean", "sd", "percentile", "adjective", "per_participant"}
    assert len(data["sus"]["per_participant"]) == 10
    assert set(data["tlx"]) == {"mental", "physical", "temporal", "performance", "effort",
                                "frustration"}
    assert all(set(v) >= {"mean", "sd"} for v in data["tlx"].values())
    assert data["tlx_overall"]["weighted"] is not None      # the script writes the 15 pairs
    assert set(data["ueq"]) == {"attractiveness", "perspicuity", "efficiency", "dependability",
                                "stimulation", "novelty"}
    assert all(set(v) >= {"mean", "sd", "alpha", "benchmark"} for v in data["ueq"].values())
    assert [f["participant"] for f in data["flags"]] == ["P07"]
    # an existing file is overwritten only with --force
    out.write_text('{"precious": true}')
    capsys.readouterr()
    assert morphoarms(["study", "score", str(synthetic / "answers.csv"), "--json", str(out)]) == 1
    assert "exists already" in capsys.readouterr().err
    assert out.read_text() == '{"precious": true}'
    assert morphoarms(["study", "score", str(synthetic / "answers.csv"), "--json", str(out),
                       "--force"]) == 0
    assert "sus" in json.loads(out.read_text())


def test_report_of_the_synthetic_study(synthetic, tmp_path, capsys):
    out = tmp_path / "report"
    assert morphoarms(["study", "report", str(synthetic), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    for heading in ("## Participants", "## Table I", "## NASA-TLX", "## SUS", "## UEQ",
                    "## Flags"):
        assert heading in md
    assert md.count("**mean ± sd**") == 4
    for figure in ("tlx", "sus", "ueq"):
        png = out / "figures" / f"{figure}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"(figures/{figure}.png)" in md
    data = json.loads((out / "report.json").read_text())
    sessions = data["table1"]["sessions"]
    assert [s["participant"] for s in sessions] == [f"P{i:02d}" for i in range(1, 11)]
    # Table I is the metrics command's own figures for each bag
    for s in sessions[:3]:
        assert session_metrics(str(synthetic / s["bag"]))[1]["trials"] == s["trials"]
    assert all(1 <= s["trials"] <= 3 and s["walk_to_start_time"] > 0 for s in sessions)
    mean_trials = sum(s["trials"] for s in sessions) / 10
    assert data["table1"]["summary"]["trials"]["mean"] == pytest.approx(mean_trials)
    table1 = _rows(out / "table1.csv")
    assert table1[0][:3] == ["participant", "bag", "source"] and len(table1) == 11
    scores = _rows(out / "questionnaires.csv")
    assert len(scores) == 11 and scores[7][0] == "P07" and scores[7][-1] == "1"
    assert any(r[0] == "sus" for r in _rows(out / "summary.csv"))
    # a second run replaces its own report; a folder it did not write is refused
    assert morphoarms(["study", "report", str(synthetic), "--out", str(out)]) == 0
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert morphoarms(["study", "report", str(synthetic), "--out", str(foreign)]) == 1
    assert "did not make and it is not empty" in capsys.readouterr().err
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]


def _fails_with(capsys, args, *expected) -> str:
    assert morphoarms(args) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, err
    return err


def test_an_answer_out_of_range_names_file_row_and_column(study, capsys):
    row = _set_cell(study / "answers.csv", "P03", "sus_4", "6")
    _fails_with(capsys, ["study", "score", str(study / "answers.csv")],
                f"answers.csv, row {row}, column sus_4: 6 is out of range 1..5")
    _set_cell(study / "answers.csv", "P03", "sus_4", "4.5")
    _fails_with(capsys, ["study", "report", str(study), "--allow-missing"],
                f"row {row}, column sus_4: '4.5' is not a whole number from 1 to 5")


def test_a_missing_column_and_a_duplicate_participant(study, capsys):
    answers = study / "answers.csv"
    lines = answers.read_text().splitlines()
    header_at = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    first = next(i for i in range(header_at + 1, len(lines)))
    lines.insert(first + 1, lines[first])                  # P01 twice
    answers.write_text("\n".join(lines) + "\n")
    _fails_with(capsys, ["study", "score", str(answers)],
                f"row {first + 2}, column participant: participant P01 appears twice "
                f"(first in row {first + 1})")
    rows = _rows(answers)
    drop = rows[0].index("ueq_5")
    with answers.open("w", newline="") as handle:
        # without the column, and without the duplicate row
        csv.writer(handle).writerows(r[:drop] + r[drop + 1:] for i, r in enumerate(rows)
                                     if i != 2)
    _fails_with(capsys, ["study", "score", str(answers)],
                "answers.csv, row 1, column ueq_5: the required column is missing")
    # partial data instead: the stimulation scale (ueq_5) is left out, the rest scored
    out = study / "partial.json"
    assert morphoarms(["study", "score", str(answers), "--allow-missing", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["ueq"]["stimulation"]["mean"] is None
    assert data["ueq"]["novelty"]["mean"] is not None
    assert any("ueq_5" in m for m in data["missing"])


def test_answers_without_sessions_and_sessions_without_answers(study, capsys):
    shutil.rmtree(study / "sessions" / "P03")
    shutil.copytree(study / "sessions" / "P02", study / "sessions" / "P11")
    err = _fails_with(capsys, ["study", "report", str(study)],
                      "no session bags for P03, who has answers",
                      "answers.csv, column participant: no row for P11, who has sessions",
                      "use --allow-missing")
    assert "P02" not in err
    assert not (study / "report").exists()
    assert morphoarms(["study", "report", str(study), "--allow-missing"]) == 0
    data = json.loads((study / "report" / "report.json").read_text())
    measured = [s["participant"] for s in data["table1"]["sessions"]]
    assert "P03" not in measured and "P11" in measured
    assert len(data["sus"]["per_participant"]) == 4
    md = (study / "report" / "report.md").read_text()
    assert "no session bags for P03" in md and "no row for P11" in md


def test_an_unreadable_bag_is_named(study, capsys):
    bag = study / "sessions" / "P02" / "bag"
    metadata = bag / "metadata.yaml"
    metadata.write_text("rosbag2_bagfile_information: [not, a, bag\n")
    _fails_with(capsys, ["study", "report", str(study)], f"{bag}: unreadable bag")
    assert morphoarms(["study", "report", str(study), "--allow-missing"]) == 0
    data = json.loads((study / "report" / "report.json").read_text())
    assert [s["participant"] for s in data["table1"]["sessions"]].count("P02") == 0
    assert any("unreadable bag" in n for n in data["notes"])


def test_participants_csv_is_checked_too(study, capsys):
    people = study / "participants.csv"
    rows = _rows(people)
    rows[3][1] = "two hundred"
    with people.open("w", newline="") as handle:
        csv.writer(handle).writerows(rows)
    _fails_with(capsys, ["study", "report", str(study)],
                "participants.csv, row 4, column age: 'two hundred' is not a whole number")
    _fails_with(capsys, ["study", "report", str(study / "nowhere")], "no such study folder")


def test_incomplete_tlx_pairs_and_unreadable_files(study, capsys):
    answers = study / "answers.csv"
    rows = _rows(answers)
    drop = rows[0].index("tlx_pair_mental_physical")
    with answers.open("w", newline="") as handle:
        csv.writer(handle).writerows(r[:drop] + r[drop + 1:] for r in rows)
    _fails_with(capsys, ["study", "score", str(answers)],
                "answers.csv, row 1: weighted TLX needs all 15 pairwise columns; missing "
                "tlx_pair_mental_physical")
    answers.write_text(";".join(answer_columns()) + "\n")
    _fails_with(capsys, ["study", "score", str(answers)], "columns are separated by ';'")
    answers.write_bytes("participant,sus_1\nP\xe9\n".encode("latin-1"))
    _fails_with(capsys, ["study", "score", str(answers)], "is not UTF-8 text")
    _fails_with(capsys, ["study", "score", str(study / "nothing.csv")],
                "nothing.csv: no such file")


def test_without_participants_csv_only_with_allow_missing(study, capsys):
    (study / "participants.csv").unlink()
    _fails_with(capsys, ["study", "report", str(study)], "participants.csv: no such file")
    assert morphoarms(["study", "report", str(study), "--allow-missing"]) == 0
    md = (study / "report" / "report.md").read_text()
    assert "## Participants" not in md and "participants.csv: no such file" in md
    assert md.count("**mean ± sd**") == 4


def test_score_json_into_a_missing_folder_is_one_sentence(small, tmp_path, capsys):
    _fails_with(capsys, ["study", "score", str(small / "answers.csv"), "--json",
                         str(tmp_path / "no" / "x.json")], "does not exist; create it first")


def test_percentile_words():
    from morphoarms_ros.study.report import ordinal, percentile_text

    assert [ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 56, 100)] == \
        ["1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "56th", "100th"]
    assert [percentile_text(p) for p in (99.9999, 100.0, 56.0, 0.3, 0.0)] == \
        [">99", "100", "56", "<1", "0"]


def test_files_that_are_not_bags_are_listed_not_fatal(study, capsys):
    (study / "sessions" / "P01" / "notes.txt").write_text("ball rolled away twice")
    (study / "sessions" / "README").write_text("one folder per participant")
    assert morphoarms(["study", "report", str(study)]) == 0
    notes = json.loads((study / "report" / "report.json").read_text())["notes"]
    assert any("notes.txt: is not a bag; not used" in n for n in notes)
    assert any("README: is not a participant's folder" in n for n in notes)
    assert len(json.loads((study / "report" / "report.json").read_text())["table1"]["sessions"]) == 4


def test_a_cut_short_bag_is_partial_data(study, capsys):
    """A session whose recording never finished (its recorder's marker left behind) is
    measured as far as it goes, but only with --allow-missing, and the notes say so."""
    from morphoarms_ros.session.bags import RECORDING_MARKER

    bag = study / "sessions" / "P02" / "bag"
    (bag / RECORDING_MARKER).write_text("")
    _fails_with(capsys, ["study", "report", str(study)], f"{bag}: its recording never finished")
    assert not (study / "report").exists()
    assert morphoarms(["study", "report", str(study), "--allow-missing"]) == 0
    out = capsys.readouterr().out
    assert "covers only what was recorded" in out or "cover only what was recorded" in out
    data = json.loads((study / "report" / "report.json").read_text())
    assert [s["participant"] for s in data["table1"]["sessions"]].count("P02") == 1
    assert any(str(bag) in n and "cover only what was recorded" in n for n in data["notes"])
    assert "cover only what was recorded" in (study / "report" / "report.md").read_text()
