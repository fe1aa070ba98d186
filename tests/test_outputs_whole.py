"""Outputs are complete or absent (issue 21, items 2 and 3): a full disk (the file size
limit, RLIMIT_FSIZE, in a child process: no root needed) or an interruption leaves the old
file or nothing and one sentence; nothing is written through a symlink without --force, a
backup never overwrites an earlier one, an output that is an input is refused."""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.outputs import (MARKER, OutputError, fresh_backup, output_folder,
                                    write_output)
from morphoarms_ros.study.answers import answer_columns

REPO = Path(__file__).resolve().parent.parent
LIMIT = 600          # bytes: every output below is larger


def _answers(path: Path, participants: int = 3) -> Path:
    rows = [[f"P{i}"] + [10 + i] * 6 + [4, 2] * 5 + [(n + i) % 7 + 1 for n in range(26)]
            for i in range(participants)]
    path.write_text(",".join(answer_columns()) + "\n"
                    + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def _limited(args: list[str], limit: int = LIMIT, cwd: Path | None = None):
    """Run `morphoarms ARGS` in a child whose files may not grow past ``limit`` bytes
    (writes past it fail with EFBIG, as on a full disk; Python ignores SIGXFSZ)."""
    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-m", "morphoarms_ros", *args], cwd=cwd or REPO,
                          capture_output=True, text=True, timeout=300, preexec_fn=preexec,
                          env=env)


def _one_sentence(stderr: str) -> str:
    """The one error line (warnings about the input may come before it)."""
    lines = [line for line in stderr.strip().splitlines() if not line.startswith("warning:")]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


def _no_leftovers(folder: Path, *allowed: str) -> None:
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(allowed), names


def test_study_score_on_a_full_disk_leaves_the_old_file_and_no_partial_one(tmp_path):
    answers = _answers(tmp_path / "answers.csv")
    out = tmp_path / "scores.json"
    run = _limited(["study", "score", str(answers), "--json", str(out)])
    assert run.returncode == 1
    line = _one_sentence(run.stderr)
    assert "file size limit" in line and "nothing was written" in line
    _no_leftovers(tmp_path, "answers.csv")
    # over an existing file with --force: the old content stays whole
    out.write_text('{"old": true}\n')
    run = _limited(["study", "score", str(answers), "--json", str(out), "--force"])
    assert run.returncode == 1 and out.read_text() == '{"old": true}\n'
    _no_leftovers(tmp_path, "answers.csv", "scores.json")
    # and a rerun with room succeeds (nothing half-written blocks it)
    assert morphoarms(["study", "score", str(answers), "--json", str(out), "--force"]) == 0
    assert json.loads(out.read_text())["participants"] == ["P0", "P1", "P2"]


def test_description_and_study_init_on_a_full_disk(tmp_path):
    run = _limited(["description", "-o", str(tmp_path / "robot.urdf")])
    assert run.returncode == 1 and "file size limit" in _one_sentence(run.stderr)
    run = _limited(["study", "init", str(tmp_path / "mystudy")])
    assert run.returncode == 1 and "nothing was written" in _one_sentence(run.stderr)
    _no_leftovers(tmp_path)
    assert morphoarms(["study", "init", str(tmp_path / "mystudy")]) == 0
    assert (tmp_path / "mystudy" / "answers.csv").is_file()
    assert not (tmp_path / "mystudy" / MARKER).exists()   # the lab's own folder


def test_replay_and_metrics_json_on_a_full_disk(tmp_path):
    bag = REPO / "data" / "demo_session" / "bag"
    for args, limit in ((["replay", str(bag), "--json", str(tmp_path / "r.json"), "--quiet"],
                         2000),
                        (["metrics", str(bag), "--json", str(tmp_path / "m.json")], 60)):
        run = _limited(args, limit)
        assert run.returncode == 1, run.stderr
        assert "file size limit" in _one_sentence(run.stderr)
        _no_leftovers(tmp_path)


def test_a_folder_of_outputs_is_swapped_in_whole_or_not_at_all(tmp_path):
    target = tmp_path / "report"
    with output_folder(target, "--out") as building:
        (building / "report.md").write_text("run 1\n")
        (building / "report.json").write_text("{}\n")
    (target / "my-notes.txt").write_text("mine\n")          # a user's own file
    with pytest.raises(KeyboardInterrupt):                   # Ctrl-C half way
        with output_folder(target, "--out") as building:
            (building / "report.md").write_text("run 2\n")
            raise KeyboardInterrupt
    assert (target / "report.md").read_text() == "run 1\n"
    _no_leftovers(tmp_path, "report")
    with output_folder(target, "--out") as building:
        (building / "report.md").write_text("run 3\n")
        (building / "report.json").write_text("{}\n")
    assert (target / "report.md").read_text() == "run 3\n"
    assert (target / "my-notes.txt").read_text() == "mine\n"  # carried over, never lost
    _no_leftovers(tmp_path, "report")


def test_study_report_interrupted_leaves_the_old_report(tmp_path, monkeypatch):
    import morphoarms_ros.study.report as report_module

    study = tmp_path / "study"
    assert morphoarms(["study", "init", str(study), "--participants", "1"]) == 0
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("")
    (out / "report.md").write_text("old\n")
    (out / "report.json").write_text('{"old": 1}\n')

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report_module, "write_csvs", interrupted)
    monkeypatch.setattr(report_module, "markdown", lambda *a, **k: "new\n")
    monkeypatch.setattr(report_module, "report_dict", lambda *a, **k: {})
    monkeypatch.setattr("morphoarms_ros.study.figures.draw_all", lambda q, folder: {})

    class Q:
        questionnaires = None

    monkeypatch.setattr("morphoarms_ros.study.study.load_study", lambda *a, **k: Q())
    assert morphoarms(["study", "report", str(study), "--out", str(out)]) != 0  # Ctrl-C
    assert (out / "report.md").read_text() == "old\n"
    assert (out / "report.json").read_text() == '{"old": 1}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "study"]


# ------------------------------------------------------------------ symlinks
def test_nothing_is_written_through_a_symlink_without_force(tmp_path, capsys):
    answers = _answers(tmp_path / "answers.csv")
    users = tmp_path / "users-file.json"
    users.write_text("precious\n")
    made = tmp_path / "out"
    made.mkdir()
    (made / MARKER).write_text("")
    link = made / "scores.json"
    link.symlink_to(users)
    assert morphoarms(["study", "score", str(answers), "--json", str(link)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"is a symlink to {users}" in err
    assert users.read_text() == "precious\n"
    assert morphoarms(["study", "score", str(answers), "--json", str(link), "--force"]) == 0
    out = capsys.readouterr().out
    assert f"wrote {users} (through the symlink {link})" in out
    assert link.is_symlink() and json.loads(users.read_text())["participants"]


def test_write_output_refuses_a_symlink_and_names_its_target(tmp_path):
    target = tmp_path / "t.json"
    target.write_text("x")
    link = tmp_path / "l.json"
    link.symlink_to(target)
    with pytest.raises(OutputError, match=f"symlink to {target}"):
        write_output(link, "y", "--json")
    assert target.read_text() == "x"
    written = write_output(link, "y", "--json", force=True)
    assert target.read_text() == "y" and link.is_symlink()
    assert str(written) == f"{target} (through the symlink {link})"



def test_a_picture_through_a_symlink_has_the_format_of_the_name_given(tmp_path, capsys):
    target = tmp_path / "users-notes.txt"
    target.write_text("precious\n")
    link = tmp_path / "step.png"
    link.symlink_to(target)
    assert morphoarms(["gait", "step_forward", "--plot", str(link)]) == 2
    assert target.read_text() == "precious\n" and f"symlink to {target}" in capsys.readouterr().err
    assert morphoarms(["gait", "step_forward", "--plot", str(link), "--force"]) == 0
    assert target.read_bytes().startswith(b"\x89PNG") and link.is_symlink()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["step.png", "users-notes.txt"]

# ------------------------------------------------------------------ backups, inputs
def test_a_backup_never_overwrites_an_earlier_one(tmp_path):
    golden = tmp_path / "golden.json"
    golden.write_text("{}")
    assert fresh_backup(golden) == tmp_path / "golden.json.bak"
    (tmp_path / "golden.json.bak").write_text("the user's own backup")
    assert fresh_backup(golden) == tmp_path / "golden.json.bak.1"
    (tmp_path / "golden.json.bak.1").symlink_to(tmp_path / "elsewhere")
    assert fresh_backup(golden) == tmp_path / "golden.json.bak.2"


def test_update_golden_keeps_every_backup(tmp_path, capsys):
    from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS,
                                                 write_scripted_session)

    bag = write_scripted_session(tmp_path / "s", SHORT_SESSION, rate=50, duration=21,
                                 **SHORT_SESSION_PARAMS)
    golden = tmp_path / "golden.json"
    golden.write_text('{"commands": []}\n')
    mine = tmp_path / "golden.json.bak"
    mine.write_text("the user's backup\n")
    elsewhere = tmp_path / "elsewhere.txt"
    elsewhere.write_text("not to be touched\n")
    (tmp_path / "golden.json.bak.1").symlink_to(elsewhere)
    assert morphoarms(["replay", str(bag), "--expect", str(golden), "--update-golden",
                       "--force", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert f"previous golden kept as {tmp_path / 'golden.json.bak.2'}" in out
    assert mine.read_text() == "the user's backup\n"
    assert elsewhere.read_text() == "not to be touched\n"
    assert (tmp_path / "golden.json.bak.2").read_text() == '{"commands": []}\n'
    assert json.loads(golden.read_text())["commands"]


def test_an_output_that_is_an_input_is_refused_even_with_force(tmp_path, capsys):
    answers = _answers(tmp_path / "ans.csv")
    before = answers.read_text()
    same = tmp_path / "ans.json"
    os.link(answers, same)                      # the same file under a .json name
    for target in (same, tmp_path / "." / "ans.json"):
        assert morphoarms(["study", "score", str(answers), "--json", str(target),
                           "--force"]) == 1
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "is the answers file" in err
    assert answers.read_text() == before


def test_a_symlink_in_a_report_folder_is_never_written_through(tmp_path):
    users = tmp_path / "precious.md"
    users.write_text("the user's file\n")
    target = tmp_path / "report"
    with output_folder(target, "--out") as building:
        (building / "report.md").write_text("run 1\n")
    (target / "report.md").unlink()
    (target / "report.md").symlink_to(users)        # planted in the suite's own folder
    with output_folder(target, "--out") as building:
        (building / "report.md").write_text("run 2\n")
    assert users.read_text() == "the user's file\n"
    assert not (target / "report.md").is_symlink()
    assert (target / "report.md").read_text() == "run 2\n"


def test_replay_json_through_a_symlink_in_a_marked_folder_needs_force(tmp_path, capsys):
    users = tmp_path / "users.json"
    users.write_text("{}\n")
    made = tmp_path / "out"
    made.mkdir()
    (made / MARKER).write_text("")
    (made / "r.json").symlink_to(users)
    bag = REPO / "data" / "demo_session" / "bag"
    assert morphoarms(["replay", str(bag), "--json", str(made / "r.json"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: --json {made / 'r.json'} is a symlink to {users}; choose another "
                   f"path, or pass --force to write to {users} through it"]
    assert users.read_text() == "{}\n"
