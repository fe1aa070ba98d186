"""Kinematic body simulation: displacement per primitive, straightness, foot slip, and
the comparison of the xi formulas that sets the default."""
from __future__ import annotations

import math

import pytest

from firmware_bridge.joints import stance_pose
from morphoarms_ros.body_sim import BodyPose, BodySimulator, simulate
from morphoarms_ros.gait import GaitConfig, GaitEngine
from morphoarms_ros.vocabulary import Mode

CONFIG = GaitConfig.from_files()
PAPER = CONFIG  # the default gait is the paper's
BALANCED = CONFIG.with_changes(**{"gait.type": "balanced"})
L_MAX = CONFIG.geometry.stance_reach()


def run(word, config=CONFIG, start=None):
    trajectory, _ = GaitEngine(config).plan(word, Mode.LOCOMOTION, stance_pose())
    return simulate(((t, trajectory.sample(t)) for t in trajectory.times(200)), config.geometry,
                    config["body_sim.contact_tolerance"], start)


def test_standing_still_keeps_the_pose_on_four_feet():
    sim = BodySimulator(CONFIG.geometry)
    for i in range(5):
        pose = sim.update(stance_pose(), i * 0.1)
    assert (pose.x, pose.y, pose.yaw) == (0.0, 0.0, 0.0)
    assert pose.z == pytest.approx(0.155 * 0.5 + 0.275)
    assert sim.feet_in_contact == ("front", "right", "back", "left")
    assert sum(sim.slip.values()) == 0.0


@pytest.mark.parametrize("word, forward, lateral", [("step_forward", 1, 0), ("step_backward", -1, 0),
                                                    ("step_left", 0, 1), ("step_right", 0, -1)])
def test_a_step_moves_the_body_straight_along_the_leading_limb(word, forward, lateral):
    motion = run(word, PAPER)
    # The leading and trailing feet rise with the sweep's progress: for its first 2 mm
    # (contact_tolerance) the kinematic simulator still counts them down, and they hold
    # the body back by 5 mm.
    assert motion.forward == pytest.approx(forward * L_MAX, abs=0.007)
    assert motion.lateral == pytest.approx(lateral * L_MAX, abs=0.007)
    assert abs(motion.yaw) < math.radians(0.1)
    assert motion.max_deviation < 0.001


@pytest.mark.parametrize("word, forward, lateral", [("step_forward", 1, 0), ("step_left", 0, 1)])
def test_the_balanced_step_ends_where_the_papers_does_after_swaying_aside(word, forward, lateral):
    motion = run(word, BALANCED)
    assert motion.forward == pytest.approx(forward * L_MAX, abs=0.003)
    assert motion.lateral == pytest.approx(lateral * L_MAX, abs=0.003)
    assert abs(motion.yaw) < math.radians(0.1)
    # Before each lift the body moves balance.sway inside the other three feet, and back.
    assert CONFIG["balance.sway"] - 0.005 < motion.max_deviation < CONFIG["balance.sway"] + 0.02


def test_a_step_from_a_turned_pose_goes_along_the_body_heading():
    start = BodyPose(1.0, 2.0, math.pi / 2)
    motion = run("step_forward", start=start)
    assert motion.forward == pytest.approx(L_MAX, abs=0.007)
    last = motion.poses[-1]
    assert (last.x, last.y) == pytest.approx((1.0, 2.0 + motion.forward), abs=0.001)


@pytest.mark.parametrize("word, sign", [("rotate_left", 1), ("rotate_right", -1)])
def test_rotation_turns_the_body_in_place(word, sign):
    motion = run(word)
    assert sign * motion.yaw > math.radians(10)
    assert math.hypot(motion.forward, motion.lateral) < 0.002


def test_the_paper_xi_beats_the_correction_and_the_exact_one_keeps_the_feet_still():
    slip = {f: run("step_forward", PAPER.with_changes(step__xi_formula=f)).slip
            for f in ("paper", "corrected", "straight")}
    assert slip["straight"] < 0.25 * slip["paper"]
    assert slip["paper"] < slip["corrected"]
    # Of the two published formulas the paper's is the straighter: it is the default.
    assert CONFIG["step.xi_formula"] == "paper"


def test_slip_is_counted_when_the_feet_cannot_all_hold():
    sim = BodySimulator(CONFIG.geometry)
    sim.update(stance_pose(), 0.0)
    pose = stance_pose()
    pose["front_shoulder"] = 0.3  # one foot swings alone with all four on the ground
    sim.update(pose, 0.1)
    assert sum(sim.slip.values()) > 0.01


def test_simulate_needs_samples():
    with pytest.raises(ValueError):
        simulate([])
