"""The station's pure parts: the snapshot, the binding sheet, who may press buttons, and the
kinematic tree the page draws (checked against morphoarms_ros.kinematics)."""
from __future__ import annotations

import math
import os
import random

import pytest

from firmware_bridge.joints import LIMBS, joint_name
from morphoarms_ros.config import load_node_params
from morphoarms_ros.gestures import Bindings, GestureConfig, load_gesture_config
from morphoarms_ros.kinematics import LimbGeometry, forward_kinematics
from morphoarms_ros.station.access import (MIN_TOKEN_BITS, RefusalLog, access_policy, allowed_hosts,
                                           is_loopback, read_token_file, token_bits)
from morphoarms_ros.station.params import STATION_PARAMETERS
from morphoarms_ros.station.robot_model import (ModelError, forward_positions, kinematic_urdf,
                                                parse_urdf, robot_urdf)
from morphoarms_ros.station.state import StationState, binding_sheet, gesture_view_config, yaw_of


def test_station_yaml_equals_the_declared_defaults():
    params = load_node_params("station.yaml", "operator_station")
    assert params == {spec.name: spec.default for spec in STATION_PARAMETERS}


# -- binding sheet ---------------------------------------------------------------------
def _screen(sheet, mode, hand, command):
    return next(b["screen"] for b in sheet[mode][hand] if b["command"] == command)


def test_binding_sheet_is_drawn_as_the_operator_moves():
    bindings = Bindings.load("bindings.yaml")
    mirrored = binding_sheet(bindings, mirror=True)
    # With mirroring, step_left (+y) is reached by moving the hand to the operator's right.
    assert _screen(mirrored, "locomotion", "right", "step_left") == [1.0, 0.0, 0.0]
    assert _screen(mirrored, "locomotion", "right", "step_forward") == [0.0, 1.0, 0.0]
    assert _screen(mirrored, "locomotion", "left", "switch_mode") == [0.0, 0.0, 1.0]
    plain = binding_sheet(bindings, mirror=False)
    assert _screen(plain, "locomotion", "right", "step_left") == [-1.0, 0.0, 0.0]
    # Every binding of both modes is on the sheet, once.
    for mode in ("locomotion", "manipulation"):
        for hand in ("left", "right"):
            from morphoarms_ros.vocabulary import Mode
            expected = set(bindings.table[(Mode.parse(mode), hand)].values())
            assert {b["command"] for b in mirrored[mode][hand]} == expected


def test_view_config_carries_the_joystick_geometry():
    config = load_gesture_config()
    view = gesture_view_config(config)
    assert view["threshold"] == config.threshold
    assert view["release"] == pytest.approx(config.release_ratio * config.threshold)
    assert view["mirror"] is config.mirror


# -- state -------------------------------------------------------------------------------
def _state() -> StationState:
    return StationState(GestureConfig(hold_time=0.2))


def test_joint_commands_show_only_while_no_joint_states_arrive():
    state = _state()
    names = ["front_shoulder", "front_upper_arm"]
    assert state.on_joints("joint_commands", names, [0.1, -0.5], [], 1.0, now=10.0)
    assert state.snapshot(10.0)["joints"]["source"] == "joint_commands"
    assert state.on_joints("joint_states", names, [0.2, -0.4], [0.0, 1.5], 2.0, now=10.1)
    assert not state.on_joints("joint_commands", names, [0.3, -0.3], [], 3.0, now=10.5)
    snap = state.snapshot(10.5)
    assert snap["joints"] == {"positions": {"front_shoulder": 0.2, "front_upper_arm": -0.4},
                              "stamp": 2.0, "source": "joint_states", "age": pytest.approx(0.4)}
    # The bridge went away: commands take over after FRESH_FOR.
    assert state.on_joints("joint_commands", names, [0.3, -0.3], [], 4.0, now=12.0)
    # A message with a NaN or mismatched lengths is not drawn.
    assert not state.on_joints("joint_states", names, [float("nan"), 0.0], [], 5.0, now=12.1)
    assert not state.on_joints("joint_states", names, [0.0], [], 5.0, now=12.2)
    assert state.joints_refused == 2


def test_hold_progress_runs_from_the_start_of_firing():
    state = _state()
    state.on_hand("right", True, True, False, False, (0.05, 0.0, 0.0), "", now=1.0)
    assert state.snapshot(1.0)["hands"]["right"]["hold"] == 0.0
    state.on_hand("right", True, True, True, False, (0.2, 0.0, 0.0), "+x", now=2.0)
    state.on_hand("right", True, True, True, False, (0.21, 0.0, 0.0), "+x", now=2.05)
    assert state.snapshot(2.1)["hands"]["right"]["hold"] == pytest.approx(0.5)
    assert state.snapshot(3.0)["hands"]["right"]["hold"] == 1.0
    state.on_hand("right", True, False, False, False, (0.0, 0.0, 0.0), "", now=3.1)
    hand = state.snapshot(3.1)["hands"]["right"]
    assert hand["hold"] == 0.0 and hand["armed"] is False


def test_each_gait_decision_is_kept_once_with_its_reason():
    state = _state()
    state.on_gait_status(0, False, "", 0.0, "", True, "", 0, 0, now=0.0)
    state.on_gait_status(0, True, "step_forward", 0.1, "step_forward", True, "", 1, 0, now=1.0)
    state.on_gait_status(0, True, "step_forward", 0.5, "step_forward", True, "", 1, 0, now=2.0)
    state.on_gait_status(0, True, "step_forward", 0.6, "step_left", False, "busy", 1, 1, now=2.1)
    state.on_gait_status(7, False, "", 0.0, "step_left", False, "busy", 1, 1, now=3.0)
    snap = state.snapshot(3.0)
    assert [(d["command"], d["accepted"], d["reason"]) for d in snap["decisions"]] == [
        ("step_left", False, "busy"), ("step_forward", True, "")]
    assert snap["gait"]["mode"] == "unknown (7)"


def test_commands_and_decisions_are_urgent_and_joints_are_not():
    state = _state()
    state.on_joints("joint_states", ["front_shoulder"], [0.1], [], 0.0, now=0.0)
    state.on_hand("left", True, True, False, False, (0.0, 0.0, 0.0), "", now=0.0)
    assert state.urgent == 0
    state.on_gesture_command("right", "step_forward", 0, 1.0, now=1.0)
    state.on_gait_status(0, True, "step_forward", 0.0, "step_forward", True, "", 1, 0, now=1.0)
    state.on_gait_status(0, True, "step_forward", 0.5, "step_forward", True, "", 1, 0, now=2.0)
    assert state.urgent == 2  # the progress update is not a new decision


def test_link_rate_comes_from_the_frame_counter():
    state = _state()
    state.on_bridge_status(2, "/dev/x", "ticks", 100, 100, 1, 2, 0, 0, 0, 0.002, now=1.0)
    state.on_bridge_status(2, "/dev/x", "ticks", 150, 150, 1, 2, 0, 0, 0, 0.002, now=2.0)
    state.on_joints("joint_states", ["front_upper_arm", "front_forearm"], [-0.5, -1.0], [2.5, 0.1],
                    0.0, now=2.0)
    link = state.snapshot(2.0)["link"]
    assert link["frames_per_s"] == pytest.approx(50.0)
    assert link["errors"] == 3 and link["state"] == "connected"
    assert link["round_trip_ms"] == pytest.approx(2.0)
    assert link["upper_arm_loads"] == {"front_upper_arm": 2.5}


def test_the_twin_body_wins_while_fresh():
    state = _state()
    state.on_body_pose("kinematic", (1.0, 0.0, 0.2), 0.0, now=0.0)
    state.on_body_pose("twin", (2.0, 1.0, 0.2), 0.5, now=0.5)
    assert state.snapshot(1.0)["body"]["source"] == "twin"
    assert state.snapshot(2.0)["body"]["source"] == "kinematic"
    assert yaw_of(0.0, 0.0, math.sin(0.4), math.cos(0.4)) == pytest.approx(0.8)


def test_nothing_non_finite_reaches_the_page():
    import json

    from morphoarms_ros.station.state import json_safe

    state = _state()
    assert not state.on_body_pose("twin", (float("nan"), 0.0, 0.0), 0.0, now=0.0)
    assert not state.on_ball((0.0, float("inf"), 0.0), now=0.0)
    assert state.snapshot(0.0)["body"] is None and state.snapshot(0.0)["ball"] is None
    # A NaN effort or round trip from a bridge becomes null, so every event parses.
    state.on_bridge_status(2, "/dev/x", "ticks", 1, 1, 0, 0, 0, 0, 0, float("nan"), now=1.0)
    state.on_joints("joint_states", ["front_upper_arm"], [0.1], [float("nan")], 0.0, now=1.0)
    text = json.dumps(json_safe(state.snapshot(1.0)), allow_nan=False)
    link = json.loads(text)["link"]
    assert link["upper_arm_loads"] == {"front_upper_arm": None} and link["round_trip_ms"] is None
    assert json_safe({"a": [1.0, float("-inf"), "x", (2, float("nan"))]}) == {"a": [1.0, None, "x", [2, None]]}


def test_readers_wake_on_a_change():
    import threading

    state = _state()
    seen = state.version
    threading.Timer(0.05, lambda: state.on_gesture_command("left", "switch_mode", 0, 1.0, 1.0)).start()
    assert state.wait_for_change(seen, timeout=30.0) != seen
    assert state.snapshot(1.0)["recognised"][0]["command"] == "switch_mode"


# -- access ------------------------------------------------------------------------------
def test_loopback_needs_no_token_unless_asked():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.0.2.7")
    assert access_policy("127.0.0.1", False).may_call(None)
    forced = access_policy("127.0.0.1", False, require_token=True)
    assert forced.generated and not forced.may_call(None) and forced.may_call(forced.token)


def test_another_interface_needs_allow_remote_and_then_a_token():
    with pytest.raises(ValueError, match="allow_remote"):
        access_policy("0.0.0.0", allow_remote=False)
    policy = access_policy("0.0.0.0", allow_remote=True)
    assert policy.requires_token and policy.generated and len(policy.token) >= 16
    assert not policy.may_call(None) and not policy.may_call("")
    assert not policy.may_call(policy.token[:-1] + "x") and not policy.may_call("é" * 5)
    assert policy.may_call(policy.token)


def test_token_file_must_be_private(tmp_path):
    path = tmp_path / "token"
    strong = "Jq7-Vd2xR9kLw4sT0bYp8nZc3Hf6Ma1E"  # 32 characters of base64url: 192 bits
    path.write_text(strong + "\n")
    os.chmod(path, 0o644)
    with pytest.raises(ValueError, match="chmod 600"):
        read_token_file(path)
    os.chmod(path, 0o600)
    policy = access_policy("0.0.0.0", True, token_file=str(path))
    assert policy.token == strong and not policy.generated
    path.write_text("short")
    with pytest.raises(ValueError, match="at least 16"):
        read_token_file(path)
    with pytest.raises(ValueError, match="cannot read"):
        read_token_file(tmp_path / "missing")


@pytest.mark.parametrize("weak", ["a" * 16, "a" * 64, "ab" * 20, "0123456789" * 3,
                                  "abc" * 10, "password-password-password"])
def test_a_weak_token_file_is_refused(tmp_path, weak):
    path = tmp_path / "token"
    path.write_text(weak)
    path.chmod(0o600)
    with pytest.raises(ValueError, match="too easy to guess"):
        read_token_file(path)


def test_random_tokens_of_128_bits_pass_the_estimate():
    import secrets

    for _ in range(500):
        assert token_bits(secrets.token_hex(16)) >= MIN_TOKEN_BITS
        assert token_bits(secrets.token_urlsafe(22)) >= MIN_TOKEN_BITS
    assert token_bits("a" * 100) == 0.0
    generated = access_policy("127.0.0.1", False, require_token=True).token
    assert token_bits(generated) >= 2 * MIN_TOKEN_BITS


def test_hosts_name_this_station_only():
    loopback = allowed_hosts("127.0.0.1", 8080)
    assert {"127.0.0.1:8080", "localhost:8080", "[::1]:8080"} <= loopback
    assert "evil.example:8080" not in loopback and "127.0.0.1:8081" not in loopback
    import socket

    wildcard = allowed_hosts("0.0.0.0", 8080)
    assert f"{socket.gethostname().lower()}:8080" in wildcard and "0.0.0.0:8080" not in wildcard
    assert "rebound.example:8080" not in wildcard


def test_refusals_are_counted_and_logged_at_most_once_per_period():
    lines = []
    log = RefusalLog(lines.append, every=10.0)
    for i in range(1000):
        log.refuse("cross-site", f"refused {i}", now=i * 0.01)  # 1000 in 10 s
    log.refuse("token", "refused token", now=5.0)
    log.refuse("cross-site", "refused late", now=10.5)
    assert log.counts == {"cross-site": 1001, "token": 1} and log.total == 1002
    assert lines == ["refused 0", "refused token",
                     "refused late (999 more refused as cross-site since the last line)"]


# -- truthfulness ------------------------------------------------------------------------
def test_before_anything_arrives_the_page_waits_for_the_robot():
    snap = _state().snapshot(0.0)
    assert snap["waiting"] and snap["gait"] is None and snap["link"] is None
    assert snap["joints"]["source"] == "" and snap["joints"]["age"] is None
    assert all(h["stale"] and h["age"] is None for h in snap["hands"].values())


def test_every_panel_goes_stale_past_its_threshold():
    from morphoarms_ros.station.state import STALE_AFTER

    state = _state()
    state.on_gait_status(0, False, "", 0.0, "", True, "", 0, 0, now=10.0)
    state.on_bridge_status(2, "/dev/x", "ticks", 1, 1, 0, 0, 0, 0, 0, 0.001, now=10.0)
    state.on_hand("left", True, True, False, False, (0.0, 0.0, 0.0), "", now=10.0)
    fresh = state.snapshot(10.5)
    assert not fresh["waiting"] and not fresh["gait"]["stale"] and not fresh["link"]["stale"]
    assert not fresh["hands"]["left"]["stale"] and fresh["hands"]["right"]["stale"]
    late = state.snapshot(10.0 + max(STALE_AFTER.values()) + 0.1)
    assert late["gait"]["stale"] and late["link"]["stale"] and late["hands"]["left"]["stale"]
    assert late["link"]["age"] == pytest.approx(max(STALE_AFTER.values()) + 0.1)
    # The link still says "connected": the age is what tells it is not live.
    assert late["link"]["state"] == "connected"


def test_link_state_changes_are_counted():
    state = _state()
    for i, link_state in enumerate([2, 3, 2, 3, 2, 2]):
        state.on_bridge_status(link_state, "/dev/x", "morphogear", i, i, 0, 0, 0, 0, 0, -1.0, now=float(i))
    assert state.snapshot(6.0)["link"]["changes"] == 4


def test_gestures_while_switching_mode_are_shown_as_ignored():
    state = StationState(GestureConfig(threshold=0.15, release_ratio=0.5))
    state.on_gait_status(2, True, "switch_mode", 0.2, "switch_mode", True, "", 1, 0, now=0.0)
    for t, x in ((0.1, 0.05), (0.2, 0.2), (0.3, 0.21), (0.4, 0.0), (0.5, -0.2)):
        state.on_hand("right", True, True, False, False, (x, 0.0, 0.0), "", now=t)
    ignored = state.snapshot(0.5)["ignored"]
    assert [(i["hand"], i["direction"], i["reason"]) for i in ignored] == [
        ("right", "-x", "switching mode"), ("right", "+x", "switching mode")]
    state.on_gait_status(0, False, "", 0.0, "switch_mode", True, "", 1, 0, now=1.0)
    state.on_hand("right", True, True, False, False, (0.0, 0.0, 0.0), "", now=1.1)
    state.on_hand("right", True, True, False, False, (0.2, 0.0, 0.0), "", now=1.2)
    assert len(state.snapshot(1.2)["ignored"]) == 2  # in locomotion a push is not ignored


def test_torque_state_follows_the_link_and_the_stations_requests():
    state = _state()
    assert state.snapshot(0.0)["link"] is None
    state.on_bridge_status(1, "/dev/x", "morphogear", 0, 0, 0, 0, 0, 0, 0, -1.0, now=0.0)
    assert state.snapshot(0.0)["link"]["torque"]["state"] == "unknown"
    assert not state.snapshot(0.0)["link"]["torque_off"]  # morphogear has no torque-off
    state.on_bridge_status(2, "/dev/x", "ticks", 0, 0, 0, 0, 0, 0, 0, -1.0, now=1.0)
    assert state.snapshot(1.0)["link"]["torque"]["state"] == "on"
    assert state.snapshot(1.0)["link"]["torque_off"]
    state.on_torque_request(False, accepted=True)
    assert state.snapshot(1.0)["link"]["torque"]["state"] == "off"
    state.on_bridge_status(2, "/dev/x", "ticks", 0, 0, 0, 0, 0, 0, 0, -1.0, now=2.0)
    assert state.snapshot(2.0)["link"]["torque"]["state"] == "off"  # no reconnect: still off
    state.on_bridge_status(2, "/dev/x", "ticks", 0, 0, 0, 0, 0, 1, 0, -1.0, now=3.0)
    assert state.snapshot(3.0)["link"]["torque"]["state"] == "on"  # a reconnect runs start-up


# -- the robot model ---------------------------------------------------------------------
def test_the_drawn_chain_equals_the_gaits_forward_kinematics():
    geometry = LimbGeometry()
    tree = parse_urdf(kinematic_urdf(geometry))
    rng = random.Random(1)
    for _ in range(50):
        angles = {joint_name(limb, k): rng.uniform(-1.2, 1.2) for limb in LIMBS
                  for k in ("shoulder", "upper_arm", "forearm")}
        frames = forward_positions(tree, angles)
        for limb in LIMBS:
            tip = forward_kinematics(limb, tuple(angles[joint_name(limb, k)] for k in
                                                 ("shoulder", "upper_arm", "forearm")), geometry)
            assert frames[f"{limb}_tip"] == pytest.approx(tuple(tip), abs=1e-9)


def test_the_served_urdf_draws_the_feet_where_the_gait_puts_them():
    """The URDF the page gets (the twin's description) through the page's kinematics."""
    from morphoarms_ros.gait import GaitConfig

    text, source = robot_urdf()
    tree = parse_urdf(text)
    tips = {joint["child"] for joint in tree["joints"]}
    if not all(f"{limb}_tip" in tips for limb in LIMBS):
        pytest.fail(f"the URDF from {source} has no <limb>_tip links to compare")
    geometry = GaitConfig.from_files().geometry
    rng = random.Random(2)
    for _ in range(20):
        angles = {joint_name(limb, k): rng.uniform(-0.5, 0.5) for limb in LIMBS
                  for k in ("shoulder", "upper_arm", "forearm", "gripper")}
        frames = forward_positions(tree, angles)
        for limb in LIMBS:
            tip = forward_kinematics(limb, tuple(angles[joint_name(limb, k)] for k in
                                                 ("shoulder", "upper_arm", "forearm")), geometry)
            # 1e-6 m: the URDF writes its angles with a few significant digits.
            assert frames[f"{limb}_tip"] == pytest.approx(tuple(tip), abs=1e-6)


def test_the_base_pose_moves_and_turns_the_drawing():
    tree = parse_urdf(kinematic_urdf())
    frames = forward_positions(tree, {}, base=(1.0, 2.0, 0.3, math.pi / 2))
    # The front shoulder (0.15 m ahead of the centre) is now 0.15 m to the world's +y.
    assert frames["front_shoulder_link"] == pytest.approx((1.0, 2.15, 0.3), abs=1e-12)


def test_the_served_urdf_parses():
    text, source = robot_urdf()
    tree = parse_urdf(text)
    names = {j["name"] for j in tree["joints"]}
    assert {joint_name(limb, k) for limb in LIMBS for k in ("shoulder", "upper_arm", "forearm")} <= names
    assert source


def test_the_page_gets_the_descriptions_solid_shapes():
    text, source = robot_urdf()
    tree = parse_urdf(text)
    import xml.etree.ElementTree as ET

    visuals = ET.fromstring(text).findall("link/visual")
    assert len(tree["shapes"]) == len(visuals) > 0, source
    links = {tree["root"]} | {j["child"] for j in tree["joints"]}
    sizes = {"box": 3, "cylinder": 2, "sphere": 1}
    for shape in tree["shapes"]:
        assert shape["link"] in links and len(shape["size"]) == sizes[shape["type"]]
        assert all(v > 0 for v in shape["size"])
    with pytest.raises(ModelError, match="box size"):
        parse_urdf("<robot><link name='a'><visual><geometry><box size='1 2'/></geometry></visual></link></robot>")


@pytest.mark.parametrize("text, message", [
    ("<robot", "not valid XML"),
    ("<model/>", "not <robot>"),
    ("<robot><link name='a'/><link name='b'/></robot>", "exactly one root"),
    ("<robot><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='b'/><origin xyz='0 0 nan'/></joint></robot>", "finite"),
])
def test_a_urdf_the_page_cannot_draw_is_named(text, message):
    with pytest.raises(ModelError, match=message):
        parse_urdf(text)
