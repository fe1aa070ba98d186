"""BridgeCore: the exact bytes, start-up, rate limit, latest goal wins, reply accounting."""
from __future__ import annotations

import math

import pytest

from firmware_bridge import morphogear, ticks
from firmware_bridge.joints import LimitError, stance_pose
from firmware_bridge.link import BridgeConfig, BridgeCore
from firmware_bridge.stm32_sim import SimConfig, SimFaults, Stm32Sim

CONFIG = BridgeConfig.from_params({})


def run(core: BridgeCore, sim: Stm32Sim, start: float, end: float, dt: float = 0.005):
    """Drive core and simulator together from start to end; returns every frame sent."""
    sent = []
    t = start
    while t < end:
        for frame in core.due_frames(t):
            sent.append(frame)
            sim.receive(frame, t)
        core.on_reply_bytes(sim.output(t), t)
        t += dt
    return sent


def test_morphogear_startup_waits_then_goal():
    core = BridgeCore("morphogear", CONFIG)
    core.set_goals(stance_pose(), 0.0)
    assert core.startup(0.0) == [bytes.fromhex("ffff0206f7")]
    assert core.due_frames(0.49) == []
    speeds = core.due_frames(0.5)
    assert len(speeds) == 1 and speeds[0][3] == morphogear.SET_SPEEDS
    frames = core.due_frames(1.0)
    assert frames[0] == bytes.fromhex("ffff0205f8")
    goal_frames = morphogear.encode_goals(stance_pose(), CONFIG.morphogear, CONFIG.limits)
    assert frames[1:3] == goal_frames
    assert frames[3:] == [bytes.fromhex("ffff0204f9")]  # the 1 Hz torque poll falls due too
    assert core.started


def test_rate_limit_and_latest_goal_wins():
    core = BridgeCore("ticks", CONFIG)
    core.startup(0.0)
    goal = stance_pose()
    sent = []
    for step in range(10):  # 10 goals within 20 ms; write_rate 50 Hz allows one per 20 ms
        goal = dict(goal, front_shoulder=0.01 * step)
        core.set_goals(goal, step * 0.002)
        sent += core.due_frames(step * 0.002)
    goals = [f for f in sent if f[2] == ticks.GOAL]
    assert len(goals) == 1
    late = core.due_frames(0.025)
    assert len(late) == 1
    frame = ticks.Decoder().feed(late[0])[0]
    expected_tick = CONFIG.ticks.joints["front_shoulder"].to_ticks(0.09)
    assert ticks.goal_ticks(frame) == {1: expected_tick}  # only what changed, the latest value
    assert core.due_frames(0.05) == []  # nothing new: no goal frame, heartbeat not yet due


def test_a_goal_per_tick_on_sim_time_is_sent_on_its_tick():
    """Sim time's ticks are whole nanoseconds made seconds, so two ticks 20 ms apart can
    differ by 0.0199999...: a 50 Hz publisher meeting the 50 Hz limit must not be held
    every other tick (the servos would get half the goals, each a tick old)."""
    core = BridgeCore("ticks", CONFIG)
    core.startup(0.0)
    period_ns = 20_000_000
    start = 100
    assert any((k + 1) * period_ns * 1e-9 - k * period_ns * 1e-9 < 0.02
               for k in range(start, start + 100))  # the case this is about occurs here
    goal = stance_pose()
    held = 0
    for k in range(start, start + 100):
        t = k * period_ns * 1e-9
        goal = dict(goal, front_shoulder=0.001 * (k - start))
        core.set_goals(goal, t)
        frames = [f for f in core.due_frames(t) if f[2] == ticks.GOAL]
        held += not frames
    assert held == 0
    # and the limit still holds: a goal 10 ms after the last one waits
    t = (start + 100) * period_ns * 1e-9
    core.set_goals(dict(goal, front_shoulder=0.5), t - 0.01)
    assert [f for f in core.due_frames(t - 0.01) if f[2] == ticks.GOAL] == []


def test_rejected_goal_keeps_nothing():
    core = BridgeCore("morphogear", CONFIG)
    core.set_goals(stance_pose(), 0.0)
    bad = dict(stance_pose(), front_forearm=2.0, front_shoulder=0.1)
    with pytest.raises(LimitError, match="front_forearm"):
        core.set_goals(bad, 0.1)
    with pytest.raises(LimitError):
        core.set_goals({"front_shoulder": math.inf}, 0.1)
    assert core.stats.goals_rejected == 2
    assert core.goals["front_shoulder"] == 0.0


def test_partial_goals_wait_for_a_complete_mx_frame():
    core = BridgeCore("morphogear", CONFIG)
    core.startup(0.0)
    core.due_frames(1.0)
    core.set_goals({"front_shoulder": 0.1}, 1.0)
    assert core.due_frames(1.1) == []
    rest = {k: v for k, v in stance_pose().items() if not k.endswith("gripper") and k != "front_shoulder"}
    core.set_goals(rest, 1.2)
    frames = core.due_frames(1.2)
    assert len(frames) == 1 and frames[0][3] == morphogear.SET_MX


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_replies_are_acknowledged_and_round_trips_measured(profile):
    core = BridgeCore(profile, CONFIG)
    sim = Stm32Sim(profile, faults=SimFaults(delay=0.01))
    core.set_goals(stance_pose(0.2), 0.0)
    for frame in core.startup(0.0):
        sim.receive(frame, 0.0)
    run(core, sim, 0.0, 1.6)
    stats = core.stats
    assert stats.frames_sent >= 5
    assert stats.replies_missing == 0
    assert stats.frames_acknowledged == stats.frames_sent - (1 if core.silent_for(1.6) else 0)
    assert 0.01 <= stats.last_round_trip <= 0.02
    assert core.joint_positions  # morphogear: acknowledged goals; ticks: present positions


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_dropped_and_corrupted_replies_are_counted(profile):
    core = BridgeCore(profile, CONFIG)
    sim = Stm32Sim(profile, faults=SimFaults(drop=0.3, corrupt=0.3), seed=3)
    for frame in core.startup(0.0):
        sim.receive(frame, 0.0)
    pose = stance_pose()
    t = 0.0
    for step in range(100):
        core.set_goals(dict(pose, front_shoulder=0.001 * (step % 50)), t)
        run(core, sim, t, t + 0.03)
        t += 0.03
    run(core, sim, t, t + 0.3)
    stats = core.stats
    assert sim.counts.dropped > 5 and sim.counts.corrupted > 5
    # A flipped bit fails the checksum, or breaks the header so its bytes are discarded.
    assert stats.checksum_errors >= 1
    assert stats.bytes_discarded >= sim.counts.corrupted
    # Every reply the simulator dropped or corrupted is a reply missing.
    assert stats.replies_missing + core.pending_replies >= sim.counts.dropped + sim.counts.corrupted
    assert stats.frames_acknowledged + stats.replies_missing + core.pending_replies == stats.frames_sent


def test_reconnect_replays_startup_and_latest_goal():
    core = BridgeCore("ticks", CONFIG)
    sim = Stm32Sim("ticks")
    core.startup(0.0)
    core.set_goals(stance_pose(), 0.0)
    run(core, sim, 0.0, 0.1)
    core.set_goals({"front_shoulder": 0.2}, 0.1)  # while the link is down
    frames = core.startup(0.2)
    cmds = [f[2] for f in frames]
    assert cmds == [ticks.WATCHDOG, ticks.SPEEDS, ticks.TORQUE, ticks.GOAL]
    replay = ticks.goal_ticks(ticks.Decoder().feed(frames[-1])[0])
    assert len(replay) == 16  # the whole latest goal, not only what changed
    assert replay[1] == CONFIG.ticks.joints["front_shoulder"].to_ticks(0.2)
    assert core.stats.reconnects == 1


def test_ticks_heartbeat_when_idle():
    core = BridgeCore("ticks", CONFIG)
    core.startup(0.0)
    assert core.due_frames(0.05) == []
    assert core.due_frames(0.1) == [ticks.encode_heartbeat(3)]


def test_ticks_watchdog_torque_off_restarts_the_link():
    core = BridgeCore("ticks", CONFIG)
    sim = Stm32Sim("ticks", SimConfig(speed_scale=100))
    core.set_goals(stance_pose(), 0.0)
    for frame in core.startup(0.0):
        sim.receive(frame, 0.0)
    run(core, sim, 0.0, 0.5)
    assert sim.torque_on
    sim.step(3.0)  # the host was silent for longer than watchdog_torque_off (2 s)
    assert not sim.torque_on
    assert sim.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF
    run(core, sim, 3.0, 3.5)
    assert core.stats.watchdog_trips == 1
    assert sim.torque_on and not sim.flags


def test_morphogear_has_no_torque_off():
    core = BridgeCore("morphogear", CONFIG)
    with pytest.raises(ValueError, match="no torque-off"):
        core.request_torque(False, 0.0)
    core.startup(0.0)
    core.due_frames(1.0)
    core.request_torque(True, 1.0)
    assert core.due_frames(1.0) == [bytes.fromhex("ffff0205f8")]


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_reboot_replays_the_startup(profile):
    core = BridgeCore(profile, CONFIG)
    core.startup(0.0)
    core.due_frames(2.0)
    core.request_reboot(2.0)
    frames = core.due_frames(3.0)
    reboot = morphogear.REBOOT if profile == "morphogear" else ticks.REBOOT
    assert frames[0][2 if profile == "ticks" else 3] == reboot


def test_same_inputs_same_bytes():
    def session():
        core = BridgeCore("ticks", CONFIG)
        out = core.startup(0.0)
        for step in range(50):
            core.set_goals({"front_shoulder": 0.005 * step}, step * 0.01)
            out += core.due_frames(step * 0.01)
        return out
    assert session() == session()


def test_torque_requests_do_not_queue_up():
    core = BridgeCore("ticks", CONFIG)
    for _ in range(5):
        core.request_torque(False, 0.0)
    core.request_torque(True, 0.0)
    frames = [f for f in core.startup(0.0) if f[2] == ticks.TORQUE]
    # The start-up's torque on, then the one request left: the latest (on).
    assert [f[5] for f in frames] == [1, 1]


# --- /joint_states in REP 103 units (docs/bridge.md, "Joint states") -----------------------
def test_ticks_reading_has_positions_and_velocities_from_consecutive_statuses():
    from morphoarms_ros.description.joint_states import joint_state_values

    zero = [CONFIG.ticks.by_id[i].to_ticks(0.0) for i in range(1, 17)]
    moved = list(zero)
    moved[0] += 10  # front_shoulder, id 1
    # Answer real frames: a heartbeat sent at each time, acknowledged by a STATUS.
    core = BridgeCore("ticks", CONFIG)
    core.startup(0.0)
    core.due_frames(0.0)
    readings = []
    for t, present in ((1.0, zero), (1.5, moved)):
        frame = core.due_frames(t)[-1]
        core.on_reply_bytes(ticks.encode_status(frame[3], ticks.FLAG_TORQUE_ON, 0, present, [0] * 16), t)
        readings.append(core.joint_reading())
    first, second = readings
    assert first.names[0] == "front_shoulder" and len(first.names) == 16
    assert all(math.isnan(v) for v in first.velocity) and first.load == ()
    step = CONFIG.ticks.joints["front_shoulder"].to_angle(zero[0] + 10)
    assert second.position[0] == pytest.approx(step)
    assert second.velocity[0] == pytest.approx(step / 0.5)
    assert second.velocity[1:] == (0.0,) * 15
    values = joint_state_values(second)
    assert values.effort == () and values.velocity == second.velocity


def test_morphogear_loads_become_newton_metres_through_the_stall_torque():
    from morphoarms_ros.description.joint_states import joint_state_values, stall_torques

    core = BridgeCore("morphogear", CONFIG)
    sim = Stm32Sim("morphogear")
    core.set_goals(stance_pose(), 0.0)
    core.startup(0.0)
    run(core, sim, 0.0, 1.2)
    reading = core.joint_reading()
    assert reading.velocity == ()  # acknowledged goals, not measurements
    loads = [0] * 16
    for slot, offset in enumerate(morphogear.UPPER_ARM_LOAD_OFFSETS):
        loads[offset // 2] = (1023, -512, 0, 2000)[slot]  # 2000: beyond the register
    core._fifo.clear()
    core._record(morphogear.encode_frame(morphogear.READ_TORQUES), morphogear.READ_TORQUES, 2.0)
    core.on_reply_bytes(morphogear.torque_reply(loads), 2.0)
    values = joint_state_values(core.joint_reading())
    effort = dict(zip(values.names, values.effort))
    limbs = CONFIG.morphogear.limb_of_slot
    assert effort[f"{limbs[0]}_upper_arm"] == pytest.approx(8.4)  # MX-106 stall torque
    assert effort[f"{limbs[1]}_upper_arm"] == pytest.approx(-512 / 1023 * 8.4)
    assert effort[f"{limbs[2]}_upper_arm"] == 0.0
    assert math.isnan(effort[f"{limbs[3]}_upper_arm"]) and core.stats.loads_out_of_range == 1
    assert math.isnan(effort["front_shoulder"]) and len(values.effort) == len(values.names)
    for name, value in effort.items():
        assert math.isnan(value) or abs(value) <= stall_torques()[name]


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_late_replies_are_late_not_missing_and_the_link_is_not_silent(profile):
    """A loaded host reads the firmware's answers 0.3 s late (reply_timeout 0.1 s): every
    answer pairs with its own frame and counts late, none counts missing, and the firmware
    is never silent for longer than the gap between its answers."""
    core = BridgeCore(profile, CONFIG)
    sim = Stm32Sim(profile, faults=SimFaults(delay=0.3))
    for frame in core.startup(0.0):
        sim.receive(frame, 0.0)
    run(core, sim, 0.0, 1.5)
    pose = stance_pose()
    t, longest_silence = 1.5, 0.0
    for step in range(100):  # a goal every 20 ms for 2 s
        core.set_goals(dict(pose, front_shoulder=0.002 * step), t)
        run(core, sim, t, t + 0.02)
        t += 0.02
        if step >= 20:  # the goal stream's answers arrive (0.3 s = 15 goals behind)
            longest_silence = max(longest_silence, core.silent_for(t))
    stats = core.stats
    assert stats.replies_missing == 0
    assert stats.replies_late == stats.frames_acknowledged >= 80
    assert stats.last_round_trip == pytest.approx(0.3, abs=0.006)
    assert longest_silence < 0.05, longest_silence
    assert core.silent_for(t) < CONFIG["stale_reconnect"]
    if profile == "morphogear":  # the acknowledged goal is the one sent 0.3 s before
        assert core.joint_positions["front_shoulder"] == pytest.approx(0.002 * 84, abs=0.0021)


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_a_silent_firmware_is_silent_from_its_last_answer(profile):
    core = BridgeCore(profile, CONFIG)
    sim = Stm32Sim(profile)
    for frame in core.startup(0.0):
        sim.receive(frame, 0.0)
    run(core, sim, 0.0, 2.0)
    sim.faults.silent = True
    core.set_goals(dict(stance_pose(), front_shoulder=0.1), 2.0)
    run(core, sim, 2.0, 4.5)
    assert core.silent_for(4.5) == pytest.approx(2.5, abs=0.05)
    assert core.stats.replies_missing >= 1  # the goal frame, unanswered for 10 timeouts
