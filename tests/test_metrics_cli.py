"""``morphoarms metrics``: per session and as a table; from a recorded stream or a replay."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.session.core_replay import replay_core
from morphoarms_ros.session.metrics import clock, format_metrics
from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS, SHORT_SESSION_S,
                                             write_scripted_session)

REPO = Path(__file__).resolve().parent.parent
DEMO_BAG = REPO / "data" / "demo_session" / "bag"


def test_metrics_table_over_sessions(tmp_path, capsys):
    short = write_scripted_session(tmp_path / "short", SHORT_SESSION, rate=50, duration=SHORT_SESSION_S,
                                   **SHORT_SESSION_PARAMS)
    recorded = tmp_path / "recorded"
    replay_core(DEMO_BAG, record=recorded)
    out_json = tmp_path / "m.json"
    assert morphoarms(["metrics", str(DEMO_BAG), str(short), str(recorded),
                       "--json", str(out_json)]) == 0
    out = capsys.readouterr().out
    golden = json.loads((DEMO_BAG.parent / "golden.json").read_text())["metrics"]
    expected = format_metrics(golden)
    # The replay and the recording of what the nodes published give the same figures.
    assert f"{DEMO_BAG} (core replay): {expected}" in out
    assert f"{recorded} (recorded /gait_status): experiment {clock(golden['experiment_time'])}" in out
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("session"))
    assert "walk to goal" in lines[header] and "trials" in lines[header]
    assert lines[-1].startswith("mean")
    data = json.loads(out_json.read_text())
    # keyed by each bag as given (two bags that share a file name both stay)
    assert data[str(recorded)]["trials"] == 2 and data[str(short)]["trials"] == 0


def test_metrics_json_keeps_two_bags_that_share_a_file_name(tmp_path, capsys):
    a = write_scripted_session(tmp_path / "A" / "run", SHORT_SESSION, rate=50, duration=21,
                               **SHORT_SESSION_PARAMS)
    b = write_scripted_session(tmp_path / "B" / "run", SHORT_SESSION, rate=50, duration=21,
                               **SHORT_SESSION_PARAMS)
    out_json = tmp_path / "m.json"
    assert morphoarms(["metrics", str(a), str(b), "--json", str(out_json)]) == 0
    data = json.loads(out_json.read_text())
    assert sorted(data) == sorted([str(a), str(b)])
    table = capsys.readouterr().out
    rows = [line for line in table.splitlines() if line.startswith(str(tmp_path))]
    assert any(line.startswith(f"{a} ") for line in rows) and \
        any(line.startswith(f"{b} ") for line in rows)
    # the same bag twice is refused, in one sentence
    assert morphoarms(["metrics", str(a), str(a) + "/", "--json",
                       str(tmp_path / "n.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "are the same bag" in err[0]
    assert not (tmp_path / "n.json").exists()


def test_metrics_reports_unusable_bags_and_fails(tmp_path, capsys):
    assert morphoarms(["metrics", str(tmp_path / "nothing")]) == 1
    assert "no bag at" in capsys.readouterr().err


def test_session_modules_import_without_rclpy():
    modules = ["morphoarms_ros.session.bags", "morphoarms_ros.session.core_replay",
               "morphoarms_ros.session.report", "morphoarms_ros.session.golden",
               "morphoarms_ros.session.metrics", "morphoarms_ros.session.picture",
               "morphoarms_ros.session.from_topics", "morphoarms_ros.session.ros_replay",
               "morphoarms_ros.session.scripted", "morphoarms_ros.commands.replay",
               "morphoarms_ros.commands.record", "morphoarms_ros.commands.metrics",
               "morphoarms_ros.commands.demo"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + "print('rclpy' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=REPO, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "False"
