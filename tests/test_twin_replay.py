"""``morphoarms replay BAG --physics``: the physics report, the tip-over exit, clear errors."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import LONG_WORK_TIMEOUT, console_script
from morphoarms_ros.session.scripted import write_scripted_session
from morphoarms_ros.vocabulary import Mode

REPO = Path(__file__).resolve().parent.parent
DEMO_BAG = REPO / "data" / "demo_session" / "bag"

pytestmark = pytest.mark.slow


def replay(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([console_script("morphoarms"), "replay", *args, "--quiet"],
                          capture_output=True, text=True, timeout=600, **kwargs)


def test_replay_physics_writes_the_physics_report_and_the_twin_picture(tmp_path):
    report, picture = tmp_path / "r.json", tmp_path / "s.png"
    result = replay(str(DEMO_BAG), "--physics", "--json", str(report), "--picture", str(picture))
    assert result.returncode == 0, result.stderr
    assert "ball_in_box: False" in result.stdout and "physics:" in result.stdout
    physics = json.loads(report.read_text())["physics"]
    assert physics["tipped_over"] is False and physics["tipped_at"] is None
    assert [p["name"] for p in physics["primitives"]] == \
        [p["name"] for p in json.loads(report.read_text())["primitives"]]
    assert physics["ball_in_box"] is False  # the demo's operator aims at its own layout
    assert set(physics["final_body_pose"]) == {"x", "y", "z", "yaw"}
    assert picture.is_file() and (tmp_path / "s_twin.png").is_file()


def test_a_tip_over_ends_the_replay_with_a_sentence_and_exit_3(tmp_path):
    # Raising the front limb high without turning the side limbs forward first leaves the
    # centre of mass over the edge of the support (docs/twin.md): the robot falls forward.
    bag = write_scripted_session(tmp_path / "tip", [(1.0, "left", "switch_mode", Mode.LOCOMOTION)],
                                 rate=30.0, **{"manipulation.side_angle": 0.0,
                                               "manipulation.upper_arm": 0.78,
                                               "manipulation.forearm": -0.3})
    report = tmp_path / "r.json"
    result = replay(str(bag), "--physics", "--scene", "none", "--json", str(report))
    assert result.returncode == 3, result.stderr
    assert "tipped over at t =" in result.stderr and "during switch_mode" in result.stderr
    assert "Traceback" not in result.stderr
    physics = json.loads(report.read_text())["physics"]
    assert physics["tipped_over"] is True and physics["tipped_at"] > 1.0
    assert physics["tipped_during"] == "switch_mode"


def test_physics_needs_core_mode_and_a_known_scene(tmp_path):
    ros = replay(str(DEMO_BAG), "--physics", "--mode", "ros")
    assert ros.returncode == 2 and "--physics applies to --mode core" in ros.stderr
    scene = replay(str(DEMO_BAG), "--physics", "--scene", "moon")
    assert scene.returncode == 2 and "unknown scene 'moon'" in scene.stderr
    assert "Traceback" not in ros.stderr + scene.stderr


def test_physics_without_mujoco_says_how_to_install_it():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from morphoarms_ros.cli import main\n"
            f"sys.exit(main(['replay', {str(DEMO_BAG)!r}, '--physics', '--quiet']))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "needs MuJoCo" in result.stderr and "pip install mujoco" in result.stderr
    assert "Traceback" not in result.stderr


PAPER_TASK = REPO / "data" / "paper_task_session"


@pytest.mark.timeout(LONG_WORK_TIMEOUT)
def test_the_paper_task_session_ends_with_the_ball_in_the_box(tmp_path):
    # scripts/make_paper_task_session.py wrote the bag by gesturing through the real
    # pipeline while watching the twin; the replay of what it recorded must put the ball
    # in the box again, with the robot upright throughout.
    report = tmp_path / "r.json"
    result = replay(str(PAPER_TASK / "bag"), "--physics", "--json", str(report))
    assert result.returncode == 0, result.stderr
    assert "ball_in_box: True" in result.stdout
    physics = json.loads(report.read_text())["physics"]
    assert physics["ball_in_box"] is True
    assert physics["tipped_over"] is False and physics["tipped_at"] is None
    names = [p["name"] for p in physics["primitives"]]
    assert names.count("switch_mode") >= 2 and "gripper_close" in names
    recorded = json.loads((PAPER_TASK / "outcome.json").read_text())
    assert recorded["replay"]["ball_in_box"] is True
    final = physics["final_body_pose"]
    assert final == pytest.approx(recorded["replay"]["final_body_pose"], abs=1e-3)
    # At the paper's pace on the paper's gait, the walks take as long as Table I's ten
    # users took on the real robot (walk to goal 1:21..5:32, walk to start 0:54..2:01),
    # compared at Table I's resolution, whole seconds.
    report = json.loads(report.read_text())
    assert report["gait_types"] == ["paper"]
    metrics = report["metrics"]
    assert 81 <= round(metrics["walk_to_goal_time"]) <= 332, metrics
    assert 54 <= round(metrics["walk_to_start_time"]) <= 121, metrics


def test_physics_reports_of_a_pool_are_those_of_one_replay_at_a_time(tmp_path):
    from morphoarms_ros.session.bags import BagError
    from morphoarms_ros.twin.replay import physics_reports, replay_physics

    step = write_scripted_session(tmp_path / "step", [(1.0, "right", "step_forward")], rate=30.0)
    tip = write_scripted_session(tmp_path / "tip", [(1.0, "left", "switch_mode", Mode.LOCOMOTION)],
                                 rate=30.0, **{"manipulation.side_angle": 0.0,
                                               "manipulation.upper_arm": 0.78,
                                               "manipulation.forearm": -0.3})
    alone = [replay_physics(bag, scene=None).physics for bag in (step, tip)]
    assert alone[0]["tipped_over"] is False and alone[1]["tipped_over"] is True
    assert physics_reports([step, tip], jobs=2, scene=None) == alone
    with pytest.raises(BagError):
        physics_reports([step, tmp_path / "no_such_bag"], jobs=2, scene=None)
    with pytest.raises(ValueError, match="jobs must be at least 1"):
        physics_reports([step], jobs=0)
