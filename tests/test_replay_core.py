"""Core-mode replay: deterministic, the CLI's regression gate, clear errors, round trip."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from morphoarms_ros.cli import main as morphoarms
from firmware_bridge.joints import stance_pose
from morphoarms_ros.gait import GaitConfig, GaitEngine
from morphoarms_ros.session.bags import BagError
from morphoarms_ros.vocabulary import Mode
from morphoarms_ros.session.core_replay import ReplayError, replay_core
from morphoarms_ros.session.from_topics import report_from_recording
from morphoarms_ros.session.golden import compare
from morphoarms_ros.session.report import SessionReport
from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS, SHORT_SESSION_S,
                                             write_scripted_session)

REPO = Path(__file__).resolve().parent.parent
DEMO = REPO / "data" / "demo_session"


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory) -> Path:
    return write_scripted_session(tmp_path_factory.mktemp("session") / "bag", SHORT_SESSION,
                                  rate=100, duration=SHORT_SESSION_S, noise=0.001, **SHORT_SESSION_PARAMS)


def test_short_session_replays_to_the_expected_commands_and_primitives(short_bag):
    report = replay_core(short_bag).report
    assert [(c.hand, c.command, c.accepted, c.reason) for c in report.commands] == [
        ("right", "step_forward", True, ""), ("right", "step_left", False, "busy"),
        ("right", "step_left", True, ""), ("left", "switch_mode", True, ""),
        ("left", "gripper_open", True, ""), ("left", "switch_mode", True, "")]
    assert [p.name for p in report.primitives] == [
        "step_forward", "step_left", "switch_mode", "gripper_open", "switch_mode"]
    # time_scale 0.25 from the bag's session_params.yaml: a switch asks for 15 s * 0.25,
    # and the servos' speed stretches it to what the gait plans.
    switch = report.primitives[2]
    engine = GaitEngine(GaitConfig.from_files().with_changes(**SHORT_SESSION_PARAMS))
    for primitive in report.primitives[:3]:
        assert engine.command(primitive.name, primitive.t_start).accepted
    planned = engine.active_trajectory()[0]  # from the pose step_left ended in
    assert planned.stretched and planned.duration > 3.75
    assert switch.t_end - switch.t_start == pytest.approx(planned.duration, abs=0.021)
    assert report.frames_sent > 100 and len(report.serial_sha256) == 64
    assert report.final_body_pose.x == pytest.approx(0.23, abs=0.01)
    assert report.final_body_pose.y == pytest.approx(0.23, abs=0.01)
    assert report.metrics["trials"] == 0 and report.metrics["walk_to_goal_time"] > 0


def test_core_mode_is_deterministic(short_bag, tmp_path):
    first = replay_core(short_bag).report
    second = replay_core(short_bag).report
    assert first.to_json() == second.to_json()
    assert first.serial_sha256 == second.serial_sha256
    # a copy of the bag elsewhere (the source path aside) gives the very same report
    copy = tmp_path / "copy"
    shutil.copytree(short_bag, copy)
    third = replay_core(copy).report
    third.source = first.source
    assert third.to_json() == first.to_json()


def test_profiles_give_different_serial_streams(short_bag):
    from morphoarms_ros.session.core_replay import settings_for_bag

    ticks = replay_core(short_bag, settings_for_bag(short_bag, profile="ticks")).report
    morphogear = replay_core(short_bag, settings_for_bag(short_bag, profile="morphogear")).report
    assert ticks.serial_sha256 != morphogear.serial_sha256
    assert [c.command for c in ticks.commands] == [c.command for c in morphogear.commands]


def test_sqlite3_bag_replays_the_same(short_bag, tmp_path):
    sqlite_bag = write_scripted_session(tmp_path / "sq", SHORT_SESSION, rate=100, duration=SHORT_SESSION_S,
                                        noise=0.001, storage="sqlite3", **SHORT_SESSION_PARAMS)
    a, b = replay_core(short_bag).report, replay_core(sqlite_bag).report
    assert compare(a, b).equal


def test_the_bundled_demo_matches_its_golden():
    report = replay_core(DEMO / "bag").report
    result = compare(report, SessionReport.read(DEMO / "golden.json"))
    assert result.equal, result.diff
    assert report.metrics["trials"] == 2 and len(report.commands) > 20
    # The paper's pace: 2:24 of hands at 30 Hz; a bag that stays small enough to ship.
    assert sum(p.stat().st_size for p in (DEMO / "bag").iterdir()) < 1_500_000


def test_replay_cli_passes_and_fails_the_golden_gate(short_bag, tmp_path, capsys):
    golden = tmp_path / "golden.json"
    assert morphoarms(["replay", str(short_bag), "--expect", str(golden), "--update-golden",
                       "--quiet"]) == 0
    assert json.loads(golden.read_text())["commands"][1]["reason"] == "busy"
    capsys.readouterr()
    assert morphoarms(["replay", str(short_bag), "--expect", str(golden), "--quiet"]) == 0
    assert "matches" in capsys.readouterr().out
    # Tamper with the golden as a behaviour change would: the gate fails with a diff.
    data = json.loads(golden.read_text())
    data["commands"][1]["accepted"] = True
    data["commands"][1]["reason"] = ""
    data["primitives"].pop()
    data["serial_sha256"] = "0" * 64
    golden.write_text(json.dumps(data))
    assert morphoarms(["replay", str(short_bag), "--expect", str(golden), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS" in out
    assert "- [2.780 s] right step_left accepted" in out
    assert "+ [2.780 s] right step_left rejected (busy)" in out
    assert "+ [22.780..27.180 s] primitive switch_mode" in out  # not in the golden
    assert "serial stream:" in out and "0" * 64 in out


def test_replay_cli_writes_report_and_picture(short_bag, tmp_path, capsys):
    report, picture = tmp_path / "r.json", tmp_path / "p.png"
    assert morphoarms(["replay", str(short_bag), "--json", str(report), "--picture",
                       str(picture)]) == 0
    out = capsys.readouterr().out
    assert "step_left        rejected: busy" in out  # commands printed as they happen
    assert SessionReport.read(report).commands[0].command == "step_forward"
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and picture.stat().st_size > 20_000


def test_bag_without_hand_poses_is_a_clear_error(shared_data, capsys):
    bag = shared_data / "rosbag2_fixtures" / "talker_mcap"
    with pytest.raises(ReplayError, match="no hand pose topics"):
        replay_core(bag)
    assert morphoarms(["replay", str(bag)]) == 1
    err = capsys.readouterr().err
    assert "no hand pose topics" in err and "/hand/left/pose" in err and "Traceback" not in err


def test_remapped_hand_topics_replay(short_bag, tmp_path, capsys):
    # The hands recorded under other names: without remapping the replay names them.
    from morphoarms_ros.session.bags import BagWriter, SessionBag

    renamed = tmp_path / "renamed"
    with SessionBag(short_bag) as bag, BagWriter(renamed) as writer:
        for hand in ("left", "right"):
            writer.add_topic(f"/vicon/{hand}_glove", "geometry_msgs/msg/PoseStamped")
        for message in bag.messages():
            writer.write(message.topic.replace("/hand/", "/vicon/").replace("/pose", "_glove"),
                         message.log_time_ns, message.raw)
    shutil.copy(short_bag / "session_params.yaml", renamed)
    assert morphoarms(["replay", str(renamed), "--quiet"]) == 1
    assert "/vicon/left_glove" in capsys.readouterr().err  # the hint names what is there
    assert morphoarms(["replay", str(renamed), "--quiet", "--left-topic", "/vicon/left_glove",
                       "--right-topic", "/vicon/right_glove"]) == 0
    assert "6 recognised, 5 accepted" in capsys.readouterr().out


def test_truncated_bag_is_a_clear_error_in_the_cli(short_bag, tmp_path, capsys):
    broken = tmp_path / "broken"
    shutil.copytree(short_bag, broken)
    storage = next(broken.glob("*.mcap"))
    storage.write_bytes(storage.read_bytes()[:5000])
    with pytest.raises(BagError):
        replay_core(broken)
    assert morphoarms(["replay", str(broken), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "cannot read bag" in err and "Traceback" not in err


def test_nonexistent_bag_and_bad_options(tmp_path, capsys):
    assert morphoarms(["replay", str(tmp_path / "none"), "--quiet"]) == 1
    assert "no bag at" in capsys.readouterr().err
    assert morphoarms(["replay", str(tmp_path), "--serial", "loop://"]) == 2
    assert "--realtime" in capsys.readouterr().err


@pytest.mark.parametrize("options, words", [
    (["--left-topic", "/nope"], "--left-topic /nope is not in the bag"),
    (["--mode", "ros", "--realtime", "--serial", "/dev/nonexistent"], "does not exist"),
    (["--mode", "ros", "--rate", "5"], "--realtime only"),
    (["--mode", "ros", "--realtime", "--rate", "0"], "between 0.1 and 20"),
    (["--mode", "ros", "--realtime", "--rate", "1000"], "between 0.1 and 20"),
    (["--realtime"], "applies to --mode ros"),
    (["--time-tolerance", "-1"], "--time-tolerance must be"),
    (["--json", "{tmp}"], "is a folder"),
    (["--json", "{tmp}/missing/r.json"], "does not exist"),
    (["--json", "{tmp}/existing.json"], "exists already"),
    (["--picture", "{tmp}/x.xyz"], "'.xyz' is not supported"),
    (["--record", "{tmp}"], "exists already"),
    (["--json", "{tmp}/same.json", "--record", "{tmp}/same.json"], "the same path"),
])
def test_replay_refuses_a_wrong_option_in_one_sentence_before_replaying(
        short_bag, tmp_path, capsys, options, words):
    (tmp_path / "existing.json").write_text("keep me")
    options = [o.replace("{tmp}", str(tmp_path)) for o in options]
    assert morphoarms(["replay", str(short_bag), "--quiet", *options]) == 2
    captured = capsys.readouterr()
    assert words in captured.err and captured.err.count("\n") == 1, captured.err
    assert "commands:" not in captured.out  # refused before the replay ran
    assert (tmp_path / "existing.json").read_text() == "keep me"


@pytest.mark.parametrize("options", [["--mode", "ros", "--realtime", "--rate", "inf"],
                                     ["--mode", "ros", "--realtime", "--rate", "nan"],
                                     ["--time-tolerance", "nan"], ["--time-tolerance", "1_0"]])
def test_replay_refuses_a_number_it_cannot_read_before_replaying(short_bag, capsys, options):
    with pytest.raises(SystemExit) as caught:
        morphoarms(["replay", str(short_bag), "--quiet", *options])
    assert caught.value.code == 2
    captured = capsys.readouterr()
    assert f"argument {options[-2]}: " in captured.err and "is not a" in captured.err
    assert "commands:" not in captured.out


def test_a_wrong_session_parameter_is_one_sentence(short_bag, tmp_path, capsys):
    bag = tmp_path / "bag"
    shutil.copytree(short_bag, bag)
    (bag / "session_params.yaml").write_text("gait_node:\n  ros__parameters:\n    time_scale: -3\n")
    assert morphoarms(["replay", str(bag), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "session_params.yaml" in err and "time_scale" in err and "Traceback" not in err


def test_existing_outputs_need_force_and_update_golden_keeps_a_backup(short_bag, tmp_path, capsys):
    report = tmp_path / "r.json"
    report.write_text("{}")
    assert morphoarms(["replay", str(short_bag), "--quiet", "--json", str(report)]) == 2
    assert morphoarms(["replay", str(short_bag), "--quiet", "--json", str(report), "--force"]) == 0
    assert SessionReport.read(report).commands
    golden = tmp_path / "golden.json"
    golden.write_text('{"commands": []}')
    args = ["replay", str(short_bag), "--quiet", "--expect", str(golden), "--update-golden"]
    assert morphoarms(args) == 2
    assert "--force" in capsys.readouterr().err and golden.read_text() == '{"commands": []}'
    assert morphoarms(args + ["--force"]) == 0
    assert (tmp_path / "golden.json.bak").read_text() == '{"commands": []}'
    assert SessionReport.read(golden).commands


def test_record_round_trip_core(short_bag, tmp_path):
    """core replay --record writes inputs and outputs; replaying that bag gives the same
    report, and the recorded output stream gives the same commands and primitives."""
    recorded = tmp_path / "recorded"
    original = replay_core(short_bag, record=recorded).report
    again = replay_core(recorded).report  # the hand poses were recorded byte for byte
    assert again.to_dict() | {"source": ""} == original.to_dict() | {"source": ""}
    from_outputs = report_from_recording(recorded)
    assert from_outputs is not None
    result = compare(from_outputs, original, time_tolerance=0.05)
    assert result.equal, result.diff
    assert from_outputs.final_body_pose.x == pytest.approx(original.final_body_pose.x, abs=1e-6)


def test_occluded_and_garbled_poses_are_counted_and_reported(tmp_path, capsys):
    from tests.helpers import write_garbled_session

    garbled = write_garbled_session(tmp_path)
    result = replay_core(garbled)
    assert [c.command for c in result.report.commands] == ["step_forward"]
    assert len(result.bad_messages) == 1
    assert result.hand_counters["left"]["invalid_samples"] >= 10  # the NaN occlusion window
    assert morphoarms(["replay", str(garbled), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "1 hand pose message(s) did not decode" in err and "invalid samples" in err


def test_demo_command_core_mode_prints_summary_and_picture(tmp_path, capsys):
    picture, report = tmp_path / "demo.png", tmp_path / "demo.json"
    assert morphoarms(["demo", "--mode", "core", "--picture", str(picture),
                       "--json", str(report)]) == 0
    out = capsys.readouterr().out
    assert "step_forward     rejected: busy" in out  # commands as they happen
    assert "part of the script" in out  # the refusal is explained as scripted
    assert "summary" in out and "metrics:" in out and "trials 2" in out
    assert f"picture: {picture}" in out and picture.stat().st_size > 20_000
    assert "match the golden report" in out


def test_core_replay_from_the_cli_loads_neither_rclpy_nor_matplotlib(short_bag, tmp_path):
    """Start-up: core mode needs no ROS and draws nothing unless asked."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from morphoarms_ros.cli import main\n"
            f"code = main(['replay', {str(short_bag)!r}, '--quiet', '--json', "
            f"{str(tmp_path / 'r.json')!r}])\n"
            "heavy = sorted({m.split('.')[0] for m in sys.modules} & {'rclpy', 'matplotlib'})\n"
            "print('loaded:', heavy, 'exit', code)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "loaded: [] exit 0" in result.stdout, result.stdout + result.stderr
