"""Inputs that used to hang or mislead (issue 21, items 4 and 5): a FIFO or /dev/zero named
as any input file, a huge or multi-line or tab-separated CSV, participants.csv shapes, the
number grammar. Each bad input is one sentence and never a hang or a traceback."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.inputs import InputFileError, check_regular_file, read_input_text
from morphoarms_ros.numbers import NumberError, parse_integer, parse_number, parse_real
from morphoarms_ros.study.answers import answer_columns, read_answers
from morphoarms_ros.study.participants import COLUMNS, read_participants
from morphoarms_ros.study.problems import StudyInputError

REPO = Path(__file__).resolve().parent.parent
DEMO_BAG = REPO / "data" / "demo_session" / "bag"


def _error_line(capsys) -> str:
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if not line.startswith("warning:")]
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture
def fifo(tmp_path) -> Path:
    path = tmp_path / "pipe.csv"
    os.mkfifo(path)
    return path


# ------------------------------------------------------------------ not a regular file
def test_the_one_check_names_what_the_path_is(tmp_path, fifo):
    for path, kind in ((fifo, "a FIFO"), (Path("/dev/zero"), "a character device"),
                       (tmp_path, "a folder")):
        with pytest.raises(InputFileError) as caught:
            check_regular_file(path, "the answers")
        assert f"is {kind}" in str(caught.value) and "not a regular file" in str(caught.value)
    with pytest.raises(InputFileError, match="no such file"):
        read_input_text(tmp_path / "absent", "the answers")
    big = tmp_path / "big"
    big.write_bytes(b"x" * 2048)
    with pytest.raises(InputFileError, match="right file"):
        read_input_text(big, "the token", max_bytes=1024)


def test_a_fifo_or_dev_zero_as_answers_csv(capsys, fifo):
    for path in (fifo, "/dev/zero"):
        assert morphoarms(["study", "score", str(path)]) == 1
        line = _error_line(capsys)
        assert "not a regular file" in line


def test_a_fifo_or_dev_zero_as_a_params_file(capsys, fifo):
    for path in (fifo, "/dev/zero"):
        assert morphoarms(["replay", str(DEMO_BAG), "--params", str(path), "--quiet"]) == 2
        assert "not a regular file" in _error_line(capsys)


def test_a_fifo_as_a_trajectory_and_as_a_token_file(capsys, fifo):
    assert morphoarms(["mocap-sim", "--trajectory", str(fifo), "--port", "59999"]) == 2
    assert "not a regular file" in _error_line(capsys)
    from morphoarms_ros.station.access import read_token_file

    with pytest.raises(ValueError, match="not a regular file"):
        read_token_file(fifo)
    with pytest.raises(ValueError, match="not a regular file"):
        read_token_file("/dev/zero")


def test_a_session_params_yaml_that_is_not_a_file_is_an_error(tmp_path, capsys):
    bag = Path(shutil.copytree(DEMO_BAG, tmp_path / "bag"))
    for extra in bag.glob("session_params.yaml"):
        extra.unlink()
    (bag / "session_params.yaml").mkdir()
    assert morphoarms(["replay", str(bag), "--quiet"]) == 2
    line = _error_line(capsys)
    assert "session_params.yaml is a folder, not a regular file" in line, line


# ------------------------------------------------------------------ CSV shapes
def _answers_text(notes: str | None = None, participants: int = 2) -> str:
    columns = answer_columns() + (["notes"] if notes is not None else [])
    rows = []
    for i in range(participants):
        row = [f"P{i}"] + ["10"] * 6 + ["4", "2"] * 5 + ["5"] * 26
        if notes is not None:
            row.append(notes)
        rows.append(",".join(row))
    return ",".join(columns) + "\n" + "\n".join(rows) + "\n"


def test_a_multi_line_quoted_notes_cell_as_excel_writes_it(tmp_path):
    path = tmp_path / "answers.csv"
    path.write_text(_answers_text('"first line\r\n# not a comment, ""quoted""\r\nlast"'))
    sheet = read_answers(path)
    assert sheet.participants == ["P0", "P1"]
    assert sheet.lines == {"P0": 2, "P1": 5}           # rows are the lines they start on


def test_a_cell_over_128_kib_is_one_sentence(tmp_path, capsys):
    path = tmp_path / "answers.csv"
    path.write_text(_answers_text("x" * (200 * 1024)))
    assert morphoarms(["study", "score", str(path)]) == 1
    assert "row 2: a cell is longer than 128 KiB" in _error_line(capsys)


def test_a_quote_never_closed_is_one_sentence(tmp_path, capsys):
    path = tmp_path / "answers.csv"
    path.write_text(_answers_text('"never closed', participants=1))
    assert morphoarms(["study", "score", str(path)]) == 1
    assert "row 2: a quoted cell is never closed" in _error_line(capsys)


def test_a_tab_separated_file_gets_a_hint(tmp_path, capsys):
    path = tmp_path / "answers.csv"
    path.write_text(_answers_text().replace(",", "\t"))
    assert morphoarms(["study", "score", str(path)]) == 1
    assert "separated by tabs" in _error_line(capsys)


def test_participants_csv_refuses_extra_cells_and_doubled_columns(tmp_path):
    path = tmp_path / "participants.csv"
    path.write_text(",".join(COLUMNS) + "\nP01,30,f,none,none,surplus\n")
    with pytest.raises(StudyInputError) as caught:
        read_participants(path)
    assert any("6 cells but 5 columns" in p.message for p in caught.value.problems)
    path.write_text(",".join(COLUMNS + ["age"]) + "\nP01,30,f,none,none,31\n")
    with pytest.raises(StudyInputError) as caught:
        read_participants(path)
    assert any(p.message == "the column appears twice" and p.column == "age"
               for p in caught.value.problems)


# ------------------------------------------------------------------ numbers
def test_the_number_grammar_people_expect():
    assert parse_integer("010") == 10 and parse_integer("+7") == 7
    assert parse_real("1e300") == 1e300 and parse_number("2.5") == 2.5
    for bad in ("1_0", "0x10", "٣", "1.0.0", "", "1e", "nan"):
        with pytest.raises(NumberError):
            parse_number(bad)
    with pytest.raises(NumberError, match="finite"):
        parse_real("1e999")


def test_answers_refuse_1_0_and_read_010_as_ten(tmp_path):
    path = tmp_path / "answers.csv"
    text = _answers_text().replace("P0,10,", "P0,1_0,", 1).replace("P1,10,", "P1,010,", 1)
    path.write_text(text)
    with pytest.raises(StudyInputError) as caught:
        read_answers(path)
    assert [p.message for p in caught.value.problems] == \
        ["'1_0' is not a whole number from 1 to 20"]


def test_set_and_option_numbers(capsys):
    with pytest.raises(SystemExit) as caught:       # an argparse error
        morphoarms(["gait", "step_forward", "--rate", "1_0"])
    assert caught.value.code == 2
    assert "'1_0' is not a number" in capsys.readouterr().err
    assert morphoarms(["gait", "step_forward", "--set", "time_scale=1e300"]) == 2
    assert "time_scale=1e+300 is outside" in _error_line(capsys)     # a number, in no range
    assert morphoarms(["gait", "step_forward", "--set", "time_scale=010"]) == 0
    out = capsys.readouterr().out
    assert morphoarms(["gait", "step_forward", "--set", "time_scale=10"]) == 0
    assert capsys.readouterr().out == out                               # 010 is ten, not 8


# ------------------------------------------------------------------ absurd poses in a bag
def _with_absurd_poses(source: Path, out: Path, every: int = 50) -> int:
    """A copy of ``source`` whose every ``every``-th left-hand pose is at x = 1e300 (finite,
    absurd); returns how many."""
    from morphoarms_ros.session.bags import BagWriter, SessionBag, session_typestore

    store = session_typestore()
    changed = 0
    with SessionBag(source) as bag, BagWriter(out, "mcap") as writer:
        n = 0
        for m in bag.messages():
            writer.add_topic(m.topic, m.msgtype)
            raw = m.raw
            if m.topic == "/hand/left/pose":
                n += 1
                if n % every == 0:
                    msg = bag.decode(m)
                    msg.pose.position.x = 1e300
                    raw = store.serialize_cdr(msg, m.msgtype)
                    changed += 1
            writer.write(m.topic, m.log_time_ns, raw)
    return changed


def test_absurd_finite_poses_are_rejected_and_counted_in_replay(tmp_path, capsys):
    from morphoarms_ros.mocap.relay import configured_workspace_radius
    from morphoarms_ros.session.core_replay import replay_core

    bag = tmp_path / "absurd"
    changed = _with_absurd_poses(DEMO_BAG, bag)
    assert changed > 0
    result = replay_core(bag, trace=False)
    assert result.out_of_workspace == {"left": changed}
    warning = [w for w in result.warnings() if "workspace_radius" in w]
    assert warning == [f"left hand: {changed} pose(s) farther from the origin than the "
                       f"relay's workspace_radius ({configured_workspace_radius():g} m) were "
                       "rejected and replayed as invalid samples"]
    # replayed as invalid samples, exactly as the recogniser counts a NaN pose
    assert result.hand_counters["left"]["invalid_samples"] >= changed
    assert morphoarms(["replay", str(bag), "--quiet"]) == 0
    assert f"left hand: {changed} pose(s) farther" in capsys.readouterr().err


# ------------------------------------------------------------------ --params typos
def test_params_file_typos_are_reported(tmp_path, capsys):
    from morphoarms_ros.config import params_file_problems

    good = tmp_path / "good.yaml"
    good.write_text("gait_node:\n  ros__parameters:\n    time_scale: 0.5\n"
                    "/**:\n  ros__parameters:\n    use_sim_time: true\n")
    assert params_file_problems(good) == []
    bad = tmp_path / "bad.yaml"
    bad.write_text("gait_nod:\n  ros__parameters:\n    time_scale: 0.5\n"
                   "gesture_node:\n  ros__parameters:\n    hold_tme: 0.5\n")
    problems = params_file_problems(bad)
    assert problems[0] == f"--params {bad}: 'gait_nod' is no node of the suite; did you mean gait_node?"
    assert problems[1].startswith(f"--params {bad}: gesture_node has no parameter 'hold_tme'")
    assert morphoarms(["replay", str(DEMO_BAG), "--params", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("error: --params") for line in err)


# ------------------------------------------------------------------ empty names
@pytest.mark.parametrize("argv", [
    ["replay", str(DEMO_BAG), "--json", ""], ["replay", str(DEMO_BAG), "--picture", ""],
    ["replay", str(DEMO_BAG), "--serial", ""], ["replay", str(DEMO_BAG), "--record", " "],
    ["metrics", str(DEMO_BAG), "--json", ""], ["description", "-o", ""],
    ["study", "score", "answers.csv", "--json", ""], ["study", "report", ".", "--out", ""],
    ["replay", ""], ["replay", str(DEMO_BAG), "--expect", ""],
    ["replay", str(DEMO_BAG), "--params", ""], ["replay", str(DEMO_BAG), "--left-topic", ""],
    ["metrics", ""], ["demo", "--session", ""], ["demo", "--golden", ""], ["demo", "--params", ""],
    ["gait", "step_forward", "--plot", ""], ["frames", "decode", "--profile", "ticks",
                                                 "--config", "", "aa"],
    ["mocap-sim", "--port", "9", "--script", ""], ["mocap-sim", "--port", "9", "--trajectory", ""],
    ["mocap-sim", "--port", "9", "--host", ""], ["mocap-sim", "--port", "9", "--left-object", ""],
    ["mocap-sim", "--port", "9", "--gait-params", ""], ["station", "--interface", ""],
    ["station", "--token-file", ""], ["stm32-sim", "--link", ""],
    ["up", "--station-interface", ""], ["up", "--station-token-file", ""]])
def test_an_empty_path_is_an_error_not_a_default(argv, capsys):
    with pytest.raises(SystemExit) as caught:
        morphoarms(argv)
    assert caught.value.code == 2
    assert "is empty" in capsys.readouterr().err


#: Options that take text with no argparse type, each checked later by its own command with
#: a sentence of its own for "" (the test above, or its command's tests).
CHECKED_BY_THEIR_COMMAND = {("doctor", "--port"), ("up", "--port"), ("frames encode", "--joints"),
                            ("frames decode", "hex"), ("gait", "--set"), ("mocap-sim", "--axis-map"),
                            ("demo", "--scene"), ("replay", "--scene"), ("stm32-sim", "--scene"),
                            ("foxglove", "--interface"), ("record", "out"), ("record", "--ros-args")}


def test_every_text_option_refuses_an_empty_value():
    """The class, not the cases: an option or argument that takes text has a type that
    refuses "" (``nonempty``, a number, a choice) unless its command checks it itself."""
    import argparse

    from morphoarms_ros.cli import build_parser

    def untyped(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield from untyped(sub, f"{prefix} {name}".strip())
            elif (action.nargs != 0 and not action.choices and action.type in (None, str)
                  and not isinstance(action, (argparse._HelpAction, argparse._VersionAction))):
                yield prefix, (action.option_strings or [action.dest])[0]

    assert set(untyped(build_parser(), "")) == CHECKED_BY_THEIR_COMMAND


def test_every_number_option_reads_the_suites_number_grammar(capsys):
    """Python's int and float read 1_0 as ten and float reads nan: no option uses them."""
    import argparse

    from morphoarms_ros.cli import build_parser

    def typed(parser):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    yield from typed(sub)
            else:
                yield action

    assert not [a.option_strings for a in typed(build_parser()) if a.type in (int, float)]
    for argv in (["mocap-sim", "--port", "1_0"], ["mocap-sim", "--port", "9", "--rate", "1_0"],
                 ["up", "--relay-port", "0x10"], ["station", "--port", "1_0"],
                 ["replay", str(DEMO_BAG), "--time-tolerance", "nan"]):
        with pytest.raises(SystemExit) as caught:
            morphoarms(argv)
        assert caught.value.code == 2
        assert "is not a" in capsys.readouterr().err


def test_an_empty_port_is_an_error_not_the_default(capsys):
    assert morphoarms(["up", "--port", ""]) == 2
    assert "the serial port is empty" in _error_line(capsys)
    assert morphoarms(["doctor", "--port", "", "--timeout", "0.1"]) == 1
    assert "the serial port is empty" in capsys.readouterr().out


def test_a_golden_that_cannot_be_read_is_an_error_before_the_demo_runs(tmp_path, capsys):
    """Before, the demo ran, then said "note: no golden to check against" and exited 0."""
    missing = tmp_path / "golden.json"
    assert morphoarms(["demo", "--golden", str(missing)]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith("error: --golden: cannot read") and str(missing) in captured.err
    assert "commands:" not in captured.out and "MorphoArms demo" not in captured.out
    assert morphoarms(["demo", "--physics", "--golden", str(missing)]) == 2
    assert "checked against its recorded outcome" in capsys.readouterr().err
