"""``morphoarms gait``: JSON lines of a primitive's trajectory, refusals, the plot."""
from __future__ import annotations

import json

import pytest

from firmware_bridge.joints import JOINT_NAMES, stance_pose
from morphoarms_ros.cli import main
from morphoarms_ros.gait import GaitConfig, GaitEngine


def json_lines(capsys, *argv):
    assert main(["gait", *argv]) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines()]


def test_json_lines_are_the_cores_trajectory(capsys):
    lines = json_lines(capsys, "step_right", "--json", "--rate", "20")
    times = [line["t"] for line in lines]
    step = GaitConfig.from_files()["duration.step"]
    assert times == sorted(times) and times[0] == 0.0 and times[-1] == pytest.approx(step)
    assert len(lines) == round(step * 20) + 1
    assert all(list(line["joints"]) == list(JOINT_NAMES) for line in lines)
    assert lines[0]["joints"] == pytest.approx(stance_pose())
    # The paper's step ends with the side limbs (front and back for step_right) swept back.
    swept = stance_pose()
    swept["front_shoulder"], swept["back_shoulder"] = lines[-1]["joints"]["front_shoulder"], \
        lines[-1]["joints"]["back_shoulder"]
    assert lines[-1]["joints"] == pytest.approx(swept)
    assert abs(swept["front_shoulder"]) == pytest.approx(GaitConfig.from_files()["step.sweep_angle"])
    engine = GaitEngine(GaitConfig.from_files())
    engine.command("step_right", 0.0)
    for line in lines:
        assert line["joints"] == pytest.approx(engine.sample(line["t"]), abs=1e-6)


def test_from_the_manipulation_pose(capsys):
    lines = json_lines(capsys, "arm_up", "--mode", "manipulation", "--json")
    assert lines[0]["joints"]["front_upper_arm"] == pytest.approx(
        GaitConfig.from_files()["manipulation.upper_arm"])
    assert lines[-1]["joints"] != lines[0]["joints"]


def test_a_refused_primitive_says_why(capsys):
    assert main(["gait", "gripper_open", "--json"]) == 1
    assert "not valid in locomotion mode" in capsys.readouterr().err


def test_summary_and_plot(capsys, tmp_path):
    out = tmp_path / "step.png"
    assert main(["gait", "step_forward", "--plot", str(out), "--set", "step.xi_formula=paper"]) == 0
    text = capsys.readouterr().out
    assert "sweep" in text and "mm forward" in text
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"


def test_bad_overrides_are_refused(capsys):
    assert main(["gait", "step_forward", "--set", "time_scale=0"]) == 2
    assert "time_scale" in capsys.readouterr().err
