"""Gait core: every primitive's invariants, the state machine, the configuration."""
from __future__ import annotations

import math
import subprocess
import sys

import pytest

from firmware_bridge.joints import JOINT_NAMES, LIMBS, STANCE, JointLimits, stance_pose
from morphoarms_ros.config import load_node_params
from morphoarms_ros.gait import (GAIT_DEFAULTS, GAIT_PARAMETERS, GAIT_TYPES, GaitConfig, GaitEngine,
                                 PlanError, start_pose)
from morphoarms_ros.gait.config import joint_speed_limits
from morphoarms_ros.gait.primitives import manipulation_pose
from morphoarms_ros.kinematics import LimbGeometry, forward_kinematics, limb_angles
from morphoarms_ros.vocabulary import COMMANDS, Mode

CONFIG = GaitConfig.from_files()
GAITS = {name: CONFIG.with_changes(**{"gait.type": name}) for name in GAIT_TYPES}
# Each command and the resting modes it is valid in, from the paper (robot.md).
VALID_IN = {
    **{w: {Mode.LOCOMOTION} for w in ("step_forward", "step_backward", "step_left", "step_right",
                                      "rotate_left", "rotate_right")},
    "switch_mode": {Mode.LOCOMOTION, Mode.MANIPULATION},
    **{w: {Mode.MANIPULATION} for w in ("arm_forward", "arm_backward", "arm_left", "arm_right",
                                        "arm_up", "arm_down", "gripper_open", "gripper_close")},
}
RATE = 1000.0


def samples(trajectory, rate=RATE):
    return [(t, trajectory.sample_vector(t)) for t in trajectory.times(rate)]


def check_invariants(config, trajectory, start):
    limits = config.limits
    points = samples(trajectory)
    assert points[0][1] == pytest.approx(tuple(start[n] for n in JOINT_NAMES))
    for _, vector in points:
        for name, value in zip(JOINT_NAMES, vector):
            assert limits.within(name, value), (trajectory.name, name, value)
    # Sampled at 1 kHz, no joint moves faster than its servo's configured Moving Speed.
    fastest = 0.0
    speed = config.joint_speed_vector
    for (t0, a), (t1, b) in zip(points, points[1:]):
        if t1 > t0:
            fastest = max(fastest, max(abs(y - x) / v for x, y, v in zip(a, b, speed)) / (t1 - t0))
    assert fastest <= 1 + 1e-6, (trajectory.name, fastest)
    return points


def valid_cases():
    for word, modes in VALID_IN.items():
        for mode in modes:
            yield word, mode


@pytest.mark.parametrize("time_scale", [1.0, 0.1])
@pytest.mark.parametrize("word, mode", sorted(valid_cases(), key=str))
def test_every_primitive_stays_within_limits_and_speed(word, mode, time_scale):
    config = CONFIG.with_changes(time_scale=time_scale)
    engine = GaitEngine(config, mode)
    start = engine.sample(0.0)
    trajectory, final_mode = engine.plan(word, mode, start)
    check_invariants(config, trajectory, start)
    end = trajectory.sample(trajectory.duration)
    if word == "switch_mode":
        other = Mode.MANIPULATION if mode == Mode.LOCOMOTION else Mode.LOCOMOTION
        assert final_mode == other
        assert end == pytest.approx(start_pose(config, other))
    elif mode == Mode.LOCOMOTION and not word.startswith("step"):
        assert end == pytest.approx(stance_pose(config["gripper.closed"]))


def end_poses(config):
    """(mode, pose) of every pose a primitive of this gait can end in, as far as a
    different next primitive cares: stance, each step's end, the manipulation pose and
    one after arm moves."""
    poses = [(Mode.LOCOMOTION, stance_pose(config["gripper.closed"]))]
    for word in ("step_forward", "step_backward", "step_left", "step_right"):
        trajectory, _ = GaitEngine(config).plan(word, Mode.LOCOMOTION, poses[0][1])
        end = trajectory.sample(trajectory.duration)
        if all(end != p for _, p in poses):
            poses.append((Mode.LOCOMOTION, end))
    engine = GaitEngine(config, Mode.MANIPULATION)
    poses.append((Mode.MANIPULATION, engine.sample(0.0)))
    t = 0.0
    for word in ("arm_left", "arm_up", "gripper_open"):
        t = engine.command(word, t).t_end
    poses.append((Mode.MANIPULATION, engine.sample(t)))
    return poses


@pytest.mark.parametrize("gait", GAIT_TYPES)
def test_every_primitive_of_every_gait_from_every_end_pose_keeps_to_the_servos_speed(gait):
    config = GAITS[gait]
    planned = 0
    for mode, start in end_poses(config):
        for word, modes in VALID_IN.items():
            if mode in modes:
                try:
                    trajectory, _ = GaitEngine(config, mode, start).plan(word, mode, start)
                except PlanError as exc:  # an arm move out of reach: refused, nothing planned
                    assert word.startswith("arm_"), exc
                    continue
                check_invariants(config, trajectory, start)
                planned += 1
    assert planned >= 15


def test_the_speed_limits_are_the_bridges_moving_speeds():
    limits = CONFIG.speed_limits
    # mx_speed 120 x 0.114 rpm: 1.43 rad/s on every MX joint; ax_speed 0: the AX-12A's maximum.
    for kind in ("shoulder", "upper_arm", "forearm"):
        assert limits[kind] == pytest.approx(120 * 0.114 * 2 * math.pi / 60)
    assert limits["gripper"] == pytest.approx(59.0 * 2 * math.pi / 60)
    slower = GaitConfig.from_params({"mx_speed": 60, "ax_speed": 100})
    assert slower.speed_limits["upper_arm"] == pytest.approx(limits["upper_arm"] / 2)
    assert slower.speed_limits["gripper"] == pytest.approx(100 * 0.111 * 2 * math.pi / 60)
    assert joint_speed_limits(2000, 0)["shoulder"] == pytest.approx(55.0 * 2 * math.pi / 60)
    robot = load_node_params("robot.yaml", "gait_node")
    assert GaitConfig.from_params(robot).speed_units == (robot["mx_speed"], robot["ax_speed"])


def test_durations_are_the_papers_and_scale():
    engine = GaitEngine(CONFIG)
    stance = start_pose(CONFIG, Mode.LOCOMOTION)
    manip = start_pose(CONFIG, Mode.MANIPULATION)
    step = engine.plan("step_forward", Mode.LOCOMOTION, stance)[0]
    assert step.duration == pytest.approx(4.0) and not step.stretched
    # The next step in the same direction swings the side limbs 60 deg in the air: still 4 s.
    again = engine.plan("step_forward", Mode.LOCOMOTION, step.sample(step.duration))[0]
    assert again.duration == pytest.approx(4.0) and not again.stretched
    balanced = GaitEngine(GAITS["balanced"]).plan("step_forward", Mode.LOCOMOTION, stance)[0]
    assert balanced.duration == pytest.approx(CONFIG["balance.step_duration"]) and balanced.duration > 4.0
    assert engine.plan("rotate_left", Mode.LOCOMOTION, stance)[0].duration == pytest.approx(10.0)
    assert engine.plan("switch_mode", Mode.LOCOMOTION, stance)[0].duration == pytest.approx(15.0)
    assert engine.plan("gripper_open", Mode.MANIPULATION, manip)[0].duration == pytest.approx(5.0)
    half = GaitEngine(CONFIG.with_changes(time_scale=2.0))
    assert half.plan("step_left", Mode.LOCOMOTION, stance)[0].duration == pytest.approx(
        2 * CONFIG["duration.step"])


def test_a_primitive_the_servos_cannot_take_in_its_duration_is_stretched_and_says_so():
    config = GaitConfig.from_params({"duration.step": 0.2, "mx_speed": 60})
    engine = GaitEngine(config)
    result = engine.command("step_forward", 0.0)
    trajectory, _ = engine.active_trajectory()
    assert trajectory.duration > 0.2 and trajectory.stretched and trajectory.requested == 0.2
    status = engine.status(0.1)
    assert status.stretched and status.duration == pytest.approx(result.t_end)
    check_invariants(config, trajectory, stance_pose())
    # A change of direction first returns to the initial position: longer than 4 s, said so.
    engine = GaitEngine(CONFIG)
    t = engine.command("step_forward", 0.0).t_end
    assert not engine.status(t).stretched
    turn = engine.command("step_left", t)
    assert turn.t_end - t > 4.0 and engine.status(t).stretched


@pytest.mark.parametrize("word, leading", [("step_forward", "front"), ("step_backward", "back"),
                                           ("step_left", "left"), ("step_right", "right")])
@pytest.mark.parametrize("gait", ["paper", "balanced"])
def test_step_sequence(word, leading, gait):
    config = GAITS[gait]
    trajectory, _ = GaitEngine(config).plan(word, Mode.LOCOMOTION, stance_pose())
    opposite = {"front": "back", "back": "front", "left": "right", "right": "left"}[leading]
    side = [l for l in LIMBS if l not in (leading, opposite)]
    extreme = config["step.sweep_angle"]
    labels = trajectory.segment_labels()
    sweep = [(a, b) for a, b, label in labels if label == "sweep"]
    assert len(sweep) == 1
    t0, t1 = sweep[0]
    at_start, at_end = trajectory.sample(t0), trajectory.sample(t1)
    for limb in side:
        first, last = at_start[f"{limb}_shoulder"], at_end[f"{limb}_shoulder"]
        assert abs(first) == pytest.approx(extreme) and last == pytest.approx(-first)
        # The limb's foot starts ahead of its shoulder (towards the leading limb).
        foot = forward_kinematics(limb, limb_angles(at_start, limb), config.geometry)
        lead_axis = forward_kinematics(leading, (0, STANCE["upper_arm"], STANCE["forearm"]),
                                       config.geometry)
        shoulder = forward_kinematics(limb, (0, STANCE["upper_arm"], STANCE["forearm"]), config.geometry)
        ahead = (foot.x - shoulder.x) * lead_axis.x + (foot.y - shoulder.y) * lead_axis.y
        assert ahead > 0
    for i in range(1, 20):
        pose = trajectory.sample(t0 + (t1 - t0) * i / 20)
        for limb in side:  # forearm vertical, body lifted (upper arm lower than in stance)
            assert pose[f"{limb}_upper_arm"] + pose[f"{limb}_forearm"] == pytest.approx(-math.pi / 2)
            assert pose[f"{limb}_upper_arm"] <= STANCE["upper_arm"] + 1e-9
            if 5 <= i <= 15:  # xi grows from 0 at the extremes (quadratically for the paper's)
                assert pose[f"{limb}_upper_arm"] < STANCE["upper_arm"] - 1e-4
        for limb in (leading, opposite):  # the paper's rise grows with the sweep's progress
            assert pose[f"{limb}_upper_arm"] > STANCE["upper_arm"]
    if gait == "balanced":  # outside the sweep at most one limb is off the ground at a time
        for t in trajectory.times(100):
            if t0 <= t <= t1:
                continue
            pose = trajectory.sample(t)
            raised = [l for l in side if pose[f"{l}_upper_arm"] > STANCE["upper_arm"] + 1e-6]
            assert len(raised) <= 1
        assert trajectory.sample(trajectory.duration) == pytest.approx(stance_pose())
        return
    # The paper's: both side limbs are off the ground exactly together; the step ends with
    # them swept back, the other two at stance.
    for t in trajectory.times(RATE):
        pose = trajectory.sample(t)
        raised = {l for l in side if pose[f"{l}_upper_arm"] > STANCE["upper_arm"] + 1e-6}
        assert raised in (set(), set(side)), t
    end = trajectory.sample(trajectory.duration)
    expected = stance_pose()
    for limb in side:
        expected[f"{limb}_shoulder"] = at_end[f"{limb}_shoulder"]
    assert end == pytest.approx(expected)


@pytest.mark.parametrize("first, then, returns", [
    ("step_forward", "step_forward", False), ("step_forward", "step_backward", False),
    ("step_forward", "step_left", True), ("step_left", "step_right", False),
    ("step_forward", "rotate_left", True), ("step_right", "switch_mode", True)])
def test_the_paper_gait_returns_to_the_initial_position_only_when_the_next_primitive_needs_it(
        first, then, returns):
    engine = GaitEngine(CONFIG)
    t = engine.command(first, 0.0).t_end
    start = engine.sample(t)
    assert engine.command(then, t).accepted
    trajectory, _ = engine.active_trajectory()
    labels = [label for _, _, label in trajectory.segment_labels()]
    # Returning means each limb away from stance goes back alone, lifted and put down.
    singles = [label for label in labels if label.startswith("put down ") and " and " not in label]
    assert bool(singles) == returns, labels
    if then == first:  # the side limbs swing 60 deg through the air, from back to front
        turn = next(a for a, b, label in trajectory.segment_labels() if label.startswith("turn "))
        lifted = trajectory.sample(turn)
        for limb in ("left", "right"):
            assert lifted[f"{limb}_shoulder"] == pytest.approx(start[f"{limb}_shoulder"])
        turned = trajectory.sample(next(b for a, b, label in trajectory.segment_labels()
                                        if label.startswith("turn ")))
        for limb in ("left", "right"):
            assert turned[f"{limb}_shoulder"] == pytest.approx(-start[f"{limb}_shoulder"])
            assert abs(turned[f"{limb}_shoulder"] - start[f"{limb}_shoulder"]) == \
                pytest.approx(2 * CONFIG["step.sweep_angle"])
    if then == "step_backward":  # the side limbs already stand where a backward step starts
        assert labels[0] == "sweep"




@pytest.mark.parametrize("word, sign", [("rotate_left", -1.0), ("rotate_right", 1.0)])
def test_rotation_turns_all_shoulders_feet_down_then_limbs_one_by_one(word, sign):
    trajectory, _ = GaitEngine(CONFIG).plan(word, Mode.LOCOMOTION, stance_pose())
    first_end = trajectory.segment_labels()[0][1]
    turned = trajectory.sample(first_end)
    for limb in LIMBS:
        assert turned[f"{limb}_shoulder"] == pytest.approx(sign * CONFIG["rotation.angle"])
        assert turned[f"{limb}_upper_arm"] == pytest.approx(STANCE["upper_arm"])
    for t in trajectory.times(100):
        pose = trajectory.sample(t)
        raised = [l for l in LIMBS if pose[f"{l}_upper_arm"] > STANCE["upper_arm"] + 1e-6]
        assert len(raised) <= 1
        if t <= first_end:
            assert not raised


def test_switch_mode_turns_the_side_limbs_forward_then_raises_the_front_limb():
    trajectory, _ = GaitEngine(CONFIG).plan("switch_mode", Mode.LOCOMOTION, stance_pose())
    end = trajectory.sample(trajectory.duration)
    assert end["left_shoulder"] == pytest.approx(-math.pi / 6)
    assert end["right_shoulder"] == pytest.approx(math.pi / 6)
    assert end["front_upper_arm"] > 0  # raised above the horizontal
    labels = [label for _, _, label in trajectory.segment_labels()]
    assert labels.index("raise front") > max(labels.index("put down left"),
                                             labels.index("put down right"))


def gripper_tip(pose):
    return forward_kinematics("front", limb_angles(pose, "front"), LimbGeometry())


@pytest.mark.parametrize("word, axis", [("arm_forward", (1, 0, 0)), ("arm_backward", (-1, 0, 0)),
                                        ("arm_left", (0, 1, 0)), ("arm_right", (0, -1, 0)),
                                        ("arm_up", (0, 0, 1)), ("arm_down", (0, 0, -1))])
def test_arm_commands_move_the_gripper_by_the_increment(word, axis):
    engine = GaitEngine(CONFIG, Mode.MANIPULATION)
    before = gripper_tip(engine.sample(0.0))
    result = engine.command(word, 0.0)
    assert result.accepted, result.reason
    assert result.t_end <= 0.5  # "instant"
    after = gripper_tip(engine.sample(result.t_end))
    step = CONFIG["arm.increment"]
    assert tuple(after) == pytest.approx(tuple(b + step * a for b, a in zip(before, axis)), abs=1e-9)


def test_arm_refuses_with_a_reason_when_unreachable_and_keeps_its_pose():
    engine = GaitEngine(CONFIG, Mode.MANIPULATION)
    t = 0.0
    for _ in range(100):
        result = engine.command("arm_forward", t)
        t = max(t, result.t_end) + 0.01
        if not result.accepted:
            break
    assert not result.accepted
    assert "reach" in result.reason or "limits" in result.reason
    pose = engine.sample(t)
    CONFIG.limits.check_all(pose)
    t += 10
    assert engine.sample(t) == pose
    engine, t = GaitEngine(CONFIG, Mode.MANIPULATION), 0.0
    left = 0
    for _ in range(100):
        result = engine.command("arm_left", t)
        t = max(t, result.t_end) + 0.01
        if not result.accepted:
            break
        left += 1
    assert not result.accepted and "limits" in result.reason and left >= 3
    assert abs(engine.sample(t)["front_shoulder"]) <= math.pi / 6 + 1e-9


def test_gripper_open_and_close():
    engine = GaitEngine(CONFIG, Mode.MANIPULATION)
    result = engine.command("gripper_open", 1.0)
    assert result.accepted and result.t_end == pytest.approx(6.0)
    assert engine.sample(3.5)["front_gripper"] == pytest.approx(0.6)
    assert engine.sample(6.0)["front_gripper"] == pytest.approx(CONFIG["gripper.open"])
    assert engine.command("gripper_close", 6.0).accepted
    assert engine.sample(11.0)["front_gripper"] == pytest.approx(CONFIG["gripper.closed"])


# -- state machine ---------------------------------------------------------------------
@pytest.mark.parametrize("mode", [Mode.LOCOMOTION, Mode.MANIPULATION])
@pytest.mark.parametrize("word", COMMANDS)
def test_every_command_in_every_idle_mode(word, mode):
    engine = GaitEngine(CONFIG, mode)
    result = engine.command(word, 0.0)
    if mode in VALID_IN.get(word, set()):
        assert result.accepted, result.reason
        assert result.reason == ""
    elif word == "cancel_rotation" and mode == Mode.LOCOMOTION:
        assert not result.accepted and result.reason == "no rotation in progress"
    else:
        assert not result.accepted
        assert result.reason == f"{word} is not valid in {mode.label} mode"
    status = engine.status(0.0)
    assert status.last_command == word and status.last_accepted == result.accepted
    assert (status.commands_accepted, status.commands_rejected) == (
        (1, 0) if result.accepted else (0, 1))


RUNNING = [(Mode.LOCOMOTION, w) for w in ("step_forward", "step_left", "rotate_left",
                                          "rotate_right", "switch_mode")] + \
          [(Mode.MANIPULATION, w) for w in ("arm_up", "gripper_open", "switch_mode")]


@pytest.mark.parametrize("mode, running", RUNNING)
def test_every_command_while_busy_is_rejected_except_cancel_during_rotation(mode, running):
    for word in COMMANDS:
        engine = GaitEngine(CONFIG, mode)
        started = engine.command(running, 0.0)
        assert started.accepted
        t = (started.t_start + started.t_end) / 2
        status = engine.status(t)
        assert status.busy and status.active_primitive == running
        assert status.mode == (Mode.TRANSITION if running == "switch_mode" else mode)
        result = engine.command(word, t)
        if word == "cancel_rotation" and running.startswith("rotate"):
            assert result.accepted
        else:
            assert not result.accepted and result.reason == "busy", (word, running)
            assert engine.status(t).active_primitive == running
        # Nothing queued: after the end the engine is idle.
        assert not engine.busy(max(started.t_end, result.t_end) + 1e-6)


def test_unknown_command_and_time_going_backwards_are_rejected():
    engine = GaitEngine(CONFIG)
    assert engine.command("jump", 0.0).reason == "unknown command 'jump'"
    assert engine.command("step_left", 5.0).accepted
    late = engine.command("step_right", 1.0)
    assert not late.accepted and "backwards" in late.reason


def test_cancel_rotation_returns_safely_to_stance_from_where_it_was():
    config = CONFIG
    engine = GaitEngine(config)
    rotation = engine.command("rotate_left", 0.0)
    engine.pop_events()
    for t_cancel in (1.0, 4.0):
        engine = GaitEngine(config)
        engine.command("rotate_left", 0.0)
        engine.pop_events()
        before = engine.sample(t_cancel)
        result = engine.command("cancel_rotation", t_cancel)
        assert result.accepted and result.t_end < rotation.t_end + 10
        events = [(e.kind, e.primitive) for e in engine.pop_events()]
        assert events == [("cancelled", "rotate_left"), ("started", "cancel_rotation")]
        assert engine.sample(t_cancel) == pytest.approx(before)
        trajectory, t_start = engine.active_trajectory()
        check_invariants(config, trajectory, before)
        assert engine.status(t_cancel + 0.1).active_primitive == "cancel_rotation"
        assert engine.sample(result.t_end) == pytest.approx(stance_pose(config["gripper.closed"]))
        assert not engine.busy(result.t_end)
        assert engine.pop_events()[-1].kind == "finished"


@pytest.mark.parametrize("word, mode", [("step_forward", Mode.LOCOMOTION), ("rotate_left", Mode.LOCOMOTION),
                                        ("switch_mode", Mode.LOCOMOTION), ("switch_mode", Mode.MANIPULATION),
                                        ("arm_up", Mode.MANIPULATION)])
def test_stop_holds_the_pose_the_primitive_had_reached(word, mode):
    engine = GaitEngine(CONFIG, mode)
    result = engine.command(word, 0.0)
    assert result.accepted, result.reason
    t_stop = (result.t_start + result.t_end) / 2
    before = engine.sample(t_stop)
    engine.pop_events()
    stopped = engine.stop(t_stop)
    assert stopped.accepted and stopped.primitive == word and "holding the present pose" in stopped.reason
    assert [(e.kind, e.primitive, e.t_end) for e in engine.pop_events()] == [("cancelled", word, t_stop)]
    assert not engine.busy(t_stop)
    # Held: the same pose now and long after, within the limits; the mode has not switched.
    for t in (t_stop, t_stop + 1.0, result.t_end + 100.0):
        assert engine.sample(t) == pytest.approx(before)
    CONFIG.limits.check_all(before)
    assert engine.mode == mode
    status = engine.status(t_stop)
    assert status.last_command == "stop" and status.last_accepted
    # The next command plans from the held pose.
    assert engine.stop(t_stop + 2.0).reason.startswith("nothing running")


def test_events_and_progress():
    engine = GaitEngine(CONFIG)
    result = engine.command("step_forward", 10.0)
    assert engine.status((10.0 + result.t_end) / 2).progress == pytest.approx(0.5)
    assert engine.status(result.t_end).busy is False
    events = engine.pop_events()
    assert [(e.kind, e.primitive, e.t_start, e.t_end) for e in events] == [
        ("started", "step_forward", 10.0, result.t_end), ("finished", "step_forward", 10.0, result.t_end)]
    assert engine.pop_events() == []


def test_the_engines_status_key_is_the_key_of_its_status():
    from morphoarms_ros.gait.engine import status_key

    engine = GaitEngine(CONFIG)
    t = 0.0
    for word in ("step_forward", "step_forward", "rotate_left", "cancel_rotation", "switch_mode",
                 "arm_up", "gripper_open", "nonsense", "switch_mode"):
        engine.command(word, t)
        end = t + 12.0
        while t < end:
            assert engine.status_key(t) == status_key(engine.status(t)), (word, t)
            t += 0.05


def test_mode_switch_round_trip_and_set_mode():
    engine = GaitEngine(CONFIG)
    assert engine.set_mode(Mode.LOCOMOTION, 0.0).reason == "already in locomotion mode"
    result = engine.set_mode(Mode.MANIPULATION, 0.0)
    assert result.accepted and engine.status(1.0).mode == Mode.TRANSITION
    assert engine.status(result.t_end).mode == Mode.MANIPULATION
    assert engine.sample(result.t_end) == pytest.approx(manipulation_pose(CONFIG, stance_pose()))
    back = engine.command("switch_mode", result.t_end)
    assert back.accepted and engine.status(back.t_end).mode == Mode.LOCOMOTION
    assert engine.sample(back.t_end) == pytest.approx(stance_pose())


def test_switch_back_after_arm_moves_is_within_limits():
    engine = GaitEngine(CONFIG, Mode.MANIPULATION)
    t = 0.0
    for word in ("arm_left", "arm_left", "arm_up", "gripper_open"):
        result = engine.command(word, t)
        assert result.accepted, result.reason
        t = result.t_end
    start = engine.sample(t)
    trajectory, mode = engine.plan("switch_mode", Mode.MANIPULATION, start)
    check_invariants(CONFIG, trajectory, start)
    end = trajectory.sample(trajectory.duration)
    expected = stance_pose(CONFIG["gripper.closed"])
    expected["front_gripper"] = CONFIG["gripper.open"]
    assert mode == Mode.LOCOMOTION and end == pytest.approx(expected)


# -- configuration ---------------------------------------------------------------------
def test_gait_yaml_holds_exactly_the_declared_parameters_at_their_defaults():
    params = load_node_params("gait.yaml", "gait_node")
    assert set(params) == {p.name for p in GAIT_PARAMETERS}
    for name, value in params.items():
        assert value == GAIT_DEFAULTS[name], name


def test_config_reads_the_shared_joint_limits():
    params = dict(load_node_params("robot.yaml", "gait_node"))
    params["joint_limits.shoulder"] = [-0.6, 0.6]
    config = GaitConfig.from_params(params)
    assert config.limits["left_shoulder"] == (-0.6, 0.6)
    assert GaitConfig.from_files().limits == JointLimits()


@pytest.mark.parametrize("name, value", [("time_scale", 0.0), ("time_scale", "fast"),
                                         ("step.xi_formula", "magic"), ("gait.type", "fast"),
                                         ("mx_speed", -1), ("mx_speed", 1.5),
                                         ("duration.step", True)])
def test_bad_parameters_are_refused_with_their_name(name, value):
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        GaitConfig.from_params({name: value})


def test_a_configuration_outside_the_joint_limits_is_refused():
    with pytest.raises(ValueError, match="limits"):
        GaitEngine(CONFIG.with_changes(step__sweep_angle=0.7))
    with pytest.raises(ValueError, match="limits"):
        GaitEngine(CONFIG.with_changes(gripper__open=2.0))
    engine = GaitEngine(CONFIG)
    assert "limits" in engine.reconfigure(CONFIG.with_changes(rotation__angle=0.9), 0.0)
    assert engine.reconfigure(CONFIG.with_changes(time_scale=2.0), 0.0) is None
    engine.command("step_left", 0.0)
    assert "while a primitive runs" in engine.reconfigure(CONFIG, 1.0)


def test_the_core_modules_do_not_import_rclpy():
    code = ("import sys, morphoarms_ros.gait, morphoarms_ros.kinematics, morphoarms_ros.body_sim, "
            "morphoarms_ros.commands.gait; sys.exit('rclpy' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
