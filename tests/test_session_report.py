"""The report schema, golden comparison with a readable diff, and the metrics definitions."""
from __future__ import annotations

import json

import pytest

from morphoarms_ros.session.golden import compare
from morphoarms_ros.session.metrics import (SessionMetrics, clock, compute_metrics,
                                            format_metrics, format_table)
from morphoarms_ros.session.report import (BodyPose2D, CommandEvent, PrimitiveEvent,
                                           ReportError, SessionReport)


def _report(**changes) -> SessionReport:
    base = dict(
        commands=[CommandEvent(1.0, "right", "step_forward", True),
                  CommandEvent(2.0, "right", "step_left", False, "busy"),
                  CommandEvent(6.0, "left", "switch_mode", True)],
        primitives=[PrimitiveEvent("step_forward", 1.0, 5.0),
                    PrimitiveEvent("switch_mode", 6.0, 21.0)],
        frames_sent=120, serial_sha256="ab" * 32, final_body_pose=BodyPose2D(0.23, 0.0, 0.0),
        mode="core")
    base.update(changes)
    return SessionReport(**base)


def test_report_json_has_the_issue_layout_and_round_trips(tmp_path):
    report = _report()
    path = report.write(tmp_path / "r.json")
    data = json.loads(path.read_text())
    assert set(data) >= {"commands", "primitives", "frames_sent", "serial_sha256",
                         "final_body_pose", "metrics"}
    assert data["commands"][1] == {"t": 2.0, "hand": "right", "command": "step_left",
                                   "accepted": False, "reason": "busy"}
    assert data["primitives"][0] == {"name": "step_forward", "t_start": 1.0, "t_end": 5.0,
                                     "stretched": False}
    assert set(data["final_body_pose"]) == {"x", "y", "yaw"}
    assert SessionReport.read(path) == report


def test_bad_report_files_are_clear_errors(tmp_path):
    (tmp_path / "a.json").write_text("{not json")
    with pytest.raises(ReportError, match="not JSON"):
        SessionReport.read(tmp_path / "a.json")
    (tmp_path / "b.json").write_text(json.dumps({"commands": [{"t": 1, "hand": "middle",
                                                               "command": "x", "accepted": 1}]}))
    with pytest.raises(ReportError, match="left or right"):
        SessionReport.read(tmp_path / "b.json")
    with pytest.raises(ReportError, match="cannot read"):
        SessionReport.read(tmp_path / "missing.json")


def test_equal_reports_compare_equal():
    result = compare(_report(), _report())
    assert result.equal and result.diff == ""


def test_changed_verdict_gives_a_readable_diff():
    changed = _report(commands=[CommandEvent(1.0, "right", "step_forward", True),
                                CommandEvent(2.0, "right", "step_left", True),
                                CommandEvent(6.0, "left", "switch_mode", True)])
    result = compare(changed, _report())
    assert not result.equal
    lines = result.diff.splitlines()
    assert lines[0].startswith("commands:")
    assert "- [2.000 s] right step_left rejected (busy)" in lines
    assert "+ [2.000 s] right step_left accepted" in lines


def test_missing_primitive_and_moved_time_show_in_the_diff():
    actual = _report(primitives=[PrimitiveEvent("step_forward", 1.0, 5.5)])
    diff = compare(actual, _report()).diff
    assert "- [6.000..21.000 s] primitive switch_mode" in diff
    assert "(time moved)" in diff and "[1.000..5.500 s]" in diff


def test_serial_stream_is_compared_between_deterministic_reports_only():
    other = _report(serial_sha256="cd" * 32, frames_sent=121)
    result = compare(other, _report())
    assert not result.equal and "serial stream" in result.diff and "121 frames" in result.diff
    lockstep = _report(serial_sha256="cd" * 32, mode="ros")  # lockstep: as exact as core
    result = compare(lockstep, _report())
    assert not result.equal and "serial stream" in result.diff
    realtime = _report(serial_sha256="cd" * 32, mode="realtime")
    result = compare(realtime, _report())
    assert result.equal and "not compared" in result.notes[0]


def test_realtime_tolerance_accepts_small_delays_but_not_large_ones():
    late = _report(mode="realtime", commands=[CommandEvent(1.1, "right", "step_forward", True),
                                         CommandEvent(2.1, "right", "step_left", False, "busy"),
                                         CommandEvent(6.1, "left", "switch_mode", True)])
    assert compare(late, _report()).equal
    assert not compare(late, _report(), time_tolerance=0.05).equal


# --- metrics ---------------------------------------------------------------------------
def _task_primitives():
    P = PrimitiveEvent
    return [P("step_forward", 10, 14), P("rotate_left", 15, 25), P("step_forward", 30, 34),
            P("switch_mode", 40, 55),                  # to manipulation
            P("arm_forward", 60, 60.2), P("gripper_close", 61, 66),   # trial 1
            P("gripper_open", 70, 75), P("gripper_close", 80, 85),    # trial 2
            P("gripper_open", 90, 95),
            P("switch_mode", 100, 115),                # back to locomotion
            P("step_backward", 120, 124), P("step_backward", 130, 134)]


def test_metrics_follow_the_written_definitions():
    m = compute_metrics(_task_primitives())
    assert m.experiment_time == pytest.approx(134 - 10)
    assert m.walk_to_goal_time == pytest.approx(40 - 10)
    assert m.telemanipulation_time == pytest.approx(100 - 55)
    assert m.trials == 2
    assert m.walk_to_start_time == pytest.approx(134 - 115)


def test_metrics_of_a_session_that_never_reached_manipulation():
    m = compute_metrics([PrimitiveEvent("step_forward", 3, 7)])
    assert m == SessionMetrics(experiment_time=4.0)
    assert compute_metrics([]) == SessionMetrics()
    assert "walk to goal -" in format_metrics(m)


def test_metrics_without_the_switch_back_end_at_the_last_primitive():
    prims = _task_primitives()[:9]
    m = compute_metrics(prims)
    assert m.telemanipulation_time == pytest.approx(95 - 55)
    assert m.walk_to_start_time is None


def test_gripper_close_outside_manipulation_is_not_a_trial():
    prims = [PrimitiveEvent("gripper_close", 1, 2)] + _task_primitives()
    assert compute_metrics(prims).trials == 2


def test_table_over_sessions_has_a_mean_row():
    a = compute_metrics(_task_primitives())
    b = SessionMetrics(100.0, 50.0, 20.0, 1, 30.0)
    table = format_table([("one", a), ("two", b)]).splitlines()
    assert table[0].split()[0] == "session" and "telemanipulation" in table[0]
    assert table[-1].split()[0] == "mean"
    assert table[-1].split()[4] == "1.5"
    assert clock(454) == "7:34" and clock(None) == "-"
