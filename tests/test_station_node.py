"""operator_station with real rclpy, real nodes behind its buttons, and real HTTP: the
topics reach /api/state and the event stream, the buttons call the services, and off
loopback (or with require_token) a request without the token is view-only."""
from __future__ import annotations

import json
import time
import urllib.error
import urllib.request

import pytest
import rclpy
from geometry_msgs.msg import Vector3
from morphoarms_msgs.msg import GestureCommand, HandState
from rclpy.parameter import Parameter

from morphoarms_ros import topics
from morphoarms_ros.nodes.gait_node import GaitNode
from morphoarms_ros.nodes.gesture_node import GestureNode
from morphoarms_ros.nodes.operator_station import OperatorStation
from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode
from morphoarms_ros.station.access import TOKEN_HEADER

from helpers import get_json, post_json, spinning, wait_for

pytestmark = pytest.mark.ros


TOKEN = "Jq7-Vd2xR9kLw4sT0bYp8nZc3Hf6Ma1E"  # 32 characters of base64url


def _station(context, **params) -> OperatorStation:
    overrides = {"port": 0, **params}
    return OperatorStation(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in overrides.items()])


@pytest.fixture
def robot(ros_context):
    """The real gait, gesture and bridge nodes (bridge on loop://), spinning with a station."""
    gait = GaitNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=0.1),
                                                               Parameter("mx_speed", value=0)])
    gestures = GestureNode(context=ros_context)
    bridge = SerialBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value="loop://"), Parameter("morphogear.startup_delay", value=0.05)])
    station = _station(ros_context)
    try:
        with spinning(ros_context, gait, gestures, bridge, station):
            yield station
    finally:
        for node in (station, bridge):
            node.close()


def test_topics_reach_the_page_state_and_the_event_stream(robot, ros_context):
    url = robot.server.url
    assert url.startswith("http://127.0.0.1:")
    assert wait_for(lambda: (get_json(url + "api/state")["gait"] or {}).get("mode") == "locomotion", 120)
    probe = rclpy.create_node("station_probe", context=ros_context)
    command_pub = probe.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    try:
        # The bridge (on loop://) reports its link; the gait its joints through /joint_commands
        # or the bridge's /joint_states.
        assert wait_for(lambda: get_json(url + "api/state")["link"] is not None, 120)
        assert get_json(url + "api/state")["link"]["profile"] == "morphogear"
        assert wait_for(lambda: len(get_json(url + "api/state")["joints"]["positions"]) == 16, 120)
        # A gesture command goes out on the event stream.
        stream = urllib.request.urlopen(url + "api/events", timeout=30)
        message = GestureCommand(hand=GestureCommand.RIGHT, command="step_forward")
        message.header.stamp = probe.get_clock().now().to_msg()
        deadline = time.monotonic() + 30
        seen = None
        while time.monotonic() < deadline and seen is None:
            command_pub.publish(message)
            line = stream.readline().decode()
            if line.startswith("data: "):
                recognised = json.loads(line[6:])["recognised"]
                seen = recognised[0] if recognised else None
        stream.close()
        assert seen is not None and seen["command"] == "step_forward" and seen["hand"] == "right"
        # The gait received it too, and its decision shows.
        assert wait_for(lambda: any(d["command"] == "step_forward" for d in
                                    get_json(url + "api/state")["decisions"]), 120)
    finally:
        probe.destroy_node()


def test_hand_states_reach_the_page_with_hold_progress(ros_context):
    station = _station(ros_context)
    probe = rclpy.create_node("station_hand_probe", context=ros_context)
    hand_pub = probe.create_publisher(HandState, topics.HAND_STATE["right"], 10)
    url = station.server.url
    try:
        with spinning(ros_context, station):
            def right_hand():
                hand_pub.publish(HandState(hand=HandState.RIGHT, calibrated=True, armed=True,
                                           firing=True, displacement=Vector3(x=0.2, y=0.01, z=0.0),
                                           candidate="+x"))
                return get_json(url + "api/state")["hands"]["right"]

            assert wait_for(lambda: right_hand()["displacement"][0] == pytest.approx(0.2), 120)
            hand = right_hand()
            assert hand["candidate"] == "+x" and hand["firing"] and not hand["lost"]
            assert wait_for(lambda: right_hand()["hold"] == 1.0, 120)  # held past hold_time
            assert get_json(url + "api/state")["hands"]["left"]["lost"]  # nothing heard of it
    finally:
        probe.destroy_node()
        station.close()


def test_the_joysticks_follow_the_gesture_nodes_live_threshold(ros_context):
    gestures = GestureNode(context=ros_context)
    station = _station(ros_context, gesture_poll_period=0.1)
    url = station.server.url
    try:
        with spinning(ros_context, gestures, station):
            first = get_json(url + "api/model")
            assert first["gestures"]["threshold"] == pytest.approx(0.15)
            gestures.set_parameters([Parameter("threshold", value=0.08),
                                     Parameter("release_ratio", value=0.25)])
            assert wait_for(lambda: get_json(url + "api/model")["gestures"]["threshold"] == pytest.approx(0.08), 120)
            model = get_json(url + "api/model")
            assert model["gestures"]["release"] == pytest.approx(0.02)
            assert model["model_version"] > first["model_version"]
            assert get_json(url + "api/state")["model_version"] == model["model_version"]
    finally:
        station.close()


def test_buttons_call_the_real_services(robot):
    url = robot.server.url
    assert wait_for(lambda: robot._set_mode.service_is_ready() and robot._torque.service_is_ready()
                    and robot._calibrate.service_is_ready(), 120)
    status, answer = post_json(url + "api/mode", {"mode": "manipulation"})
    assert status == 200 and answer["ok"], answer
    assert wait_for(lambda: (get_json(url + "api/state")["gait"] or {}).get("mode") == "manipulation", 120)
    # The bridge's own answer comes back: today's firmware cannot turn torque off.
    status, answer = post_json(url + "api/torque", {"on": False})
    assert status == 409 and "no torque-off command" in answer["message"], answer
    status, answer = post_json(url + "api/torque", {"on": True})
    assert status == 200 and answer["ok"] and "torque on" in answer["message"], answer
    # No hand pose was ever seen: the gesture node says why it cannot calibrate.
    status, answer = post_json(url + "api/calibrate", {"hand": "both"})
    assert status == 409 and not answer["ok"] and answer["message"], answer
    # Wrong requests get 400 and one sentence each.
    assert post_json(url + "api/mode", {"mode": "flying"})[0] == 400
    assert "unknown mode" in post_json(url + "api/mode", {"mode": "flying"})[1]["message"]
    assert "not a mode" in post_json(url + "api/mode", {"mode": "transition"})[1]["message"]
    assert "on: true or false" in post_json(url + "api/torque", {"on": "yes"})[1]["message"]
    assert post_json(url + "api/nothing", {})[0] == 404


def test_a_button_without_its_node_says_so(ros_context):
    station = _station(ros_context, service_timeout=0.5)
    try:
        with spinning(ros_context, station):
            status, answer = post_json(station.server.url + "api/torque", {"on": False})
            assert status == 409 and "/bridge/torque is not available after 0.5 s" in answer["message"]
    finally:
        station.close()


def test_a_button_pressed_before_its_node_is_discovered_waits_for_it(ros_context):
    """Pressed while the gait node does not exist yet: the press waits (within
    service_timeout) for the node to come up and be discovered, then gets its answer."""
    import threading

    station = _station(ros_context, service_timeout=60.0)
    answers = []
    try:
        with spinning(ros_context, station):
            press = threading.Thread(target=lambda: answers.append(
                post_json(station.server.url + "api/mode", {"mode": "locomotion"})))
            press.start()
            assert wait_for(lambda: station.server.actions_run == 1, 60)
            time.sleep(0.5)  # the press is in flight before the node exists
            assert not answers
            gait = GaitNode(context=ros_context)
            with spinning(ros_context, gait):
                press.join(120)
            status, answer = answers[0]
            assert status == 200 and answer["ok"] and "already in locomotion mode" in answer["message"], answer
    finally:
        station.close()


def test_a_press_waiting_for_an_answer_ends_when_the_station_shuts_down(ros_context):
    """A node that takes the request and never answers: on shutdown the press stops
    waiting at once (its service_timeout is 60 s) and says why."""
    import threading

    from morphoarms_msgs.srv import SetMode

    release = threading.Event()
    received = threading.Event()

    def never_answers(request, response):
        received.set()
        release.wait(120)
        return response

    server = rclpy.create_node("station_silent_gait", context=ros_context)
    server.create_service(SetMode, topics.SET_MODE, never_answers)
    station_context = rclpy.Context()
    rclpy.init(context=station_context)
    station = _station(station_context, service_timeout=60.0)
    answers = []
    try:
        with spinning(ros_context, server), spinning(station_context, station):
            try:
                press = threading.Thread(target=lambda: answers.append(
                    post_json(station.server.url + "api/mode", {"mode": "manipulation"})))
                press.start()
                assert received.wait(60)
                rclpy.shutdown(context=station_context)
                press.join(30)
            finally:
                release.set()  # the silent node answers now, before it is destroyed
        assert answers, "the press still waits for its answer after shutdown"
        status, answer = answers[0]
        assert status == 409 and answer["message"] == "switch mode: the station is shutting down", answer
    finally:
        station.close()
        station_context.try_shutdown()


def test_with_a_token_required_requests_without_it_are_view_only(ros_context, tmp_path):
    token_file = tmp_path / "token"
    token_file.write_text(TOKEN)
    token_file.chmod(0o600)
    station = _station(ros_context, require_token=True, token_file=str(token_file), service_timeout=0.5)
    try:
        with spinning(ros_context, station):
            url = station.server.url
            # Watching needs no token.
            assert get_json(url + "api/state")["version"] >= 0
            model = get_json(url + "api/model")
            assert model["requires_token"] and "authorized" not in model  # no token oracle
            for headers in ({}, {TOKEN_HEADER: TOKEN[:-1] + "X"}, {TOKEN_HEADER: ""}):
                status, answer = post_json(url + "api/torque", {"on": False}, headers)
                assert status == 403 and "view-only" in answer["message"]
            # With the token the request reaches the action (no bridge runs: it says so).
            status, answer = post_json(url + "api/torque", {"on": False}, {TOKEN_HEADER: TOKEN})
            assert status == 409 and "/bridge/torque is not available" in answer["message"]
            # Whether a token is right is asked by POST, and every wrong one is counted.
            assert post_json(url + "api/token", {}, {TOKEN_HEADER: TOKEN})[0] == 200
            assert post_json(url + "api/token", {}, {TOKEN_HEADER: "guess"})[0] == 403
            assert station.server.requests_refused == 4
            assert station.server.refusals == {"token": 4}
    finally:
        station.close()


def test_other_pages_and_hosts_cannot_press_buttons(ros_context):
    station = _station(ros_context)
    try:
        with spinning(ros_context, station):
            url = station.server.url
            host = url.split("/")[2]
            status, answer = post_json(url + "api/torque", {"on": False}, {"Origin": "http://evil.example"})
            assert status == 403 and "evil.example" in answer["message"]
            status, answer = post_json(url + "api/torque", {"on": False}, {"Origin": f"http://{host}"})
            assert status == 409  # allowed through; no bridge runs
            request = urllib.request.Request(url + "api/torque", data=b"on=0", method="POST",
                                             headers={"Content-Type": "application/x-www-form-urlencoded"})
            with pytest.raises(urllib.error.HTTPError) as error:
                urllib.request.urlopen(request, timeout=30)
            assert error.value.code == 415
            request = urllib.request.Request(url + "api/state", headers={"Host": "rebound.example:80"})
            with pytest.raises(urllib.error.HTTPError) as error:
                urllib.request.urlopen(request, timeout=30)
            assert error.value.code == 403
            # A browser's own word that another site sent it.
            status, answer = post_json(url + "api/torque", {"on": False}, {"Sec-Fetch-Site": "cross-site"})
            assert status == 403 and "cross-site" in answer["message"]
            status, answer = post_json(url + "api/torque", {"on": False},
                                   {"Sec-Fetch-Site": "same-site", "Origin": f"http://127.0.0.1:{int(host.split(':')[1]) + 1}"})
            assert status == 403
            headers = urllib.request.urlopen(url, timeout=30).headers
            assert "frame-ancestors 'none'" in headers["Content-Security-Policy"]
            assert headers["X-Frame-Options"] == "DENY"
            page = urllib.request.urlopen(url, timeout=30).read().decode()
            assert "/static/station.js" in page and "http" not in page.split("<body>")[1].replace(
                'xmlns="http', "")  # nothing loaded from elsewhere
    finally:
        station.close()


def test_a_new_viewer_pushes_out_the_oldest_instead_of_being_refused(ros_context, monkeypatch):
    from morphoarms_ros.station import server

    monkeypatch.setattr(server, "MAX_STREAMS", 2)
    station = _station(ros_context)
    try:
        with spinning(ros_context, station):
            url = station.server.url + "api/events"
            first, second = (urllib.request.urlopen(url, timeout=30) for _ in range(2))
            assert first.readline().startswith(b"retry: ")  # the browser reconnects by itself
            assert wait_for(lambda: station.server.streams == 2, 120)
            third = urllib.request.urlopen(url, timeout=30)
            assert third.status == 200
            assert third.readline().startswith(b"retry: ")
            # The oldest stream was ended to make way.
            assert wait_for(lambda: station.server.streams_evicted == 1, 120)
            while first.readline():
                pass  # ends: the server closed it
            assert station.server.streams == 2
            for stream in (second, third):
                stream.close()
    finally:
        station.close()


def test_a_non_loopback_interface_is_refused_without_allow_remote(ros_context):
    with pytest.raises(ValueError, match="allow_remote"):
        _station(ros_context, interface="0.0.0.0")


def test_morphoarms_station_passes_its_options_to_the_node():
    import argparse

    from morphoarms_ros.commands.station import node_arguments
    from morphoarms_ros.config import config_path

    args = argparse.Namespace(interface="127.0.0.1", port=0, allow_remote=False, token_file=None,
                              require_token=True)
    assert node_arguments(args) == ["operator_station", "--ros-args", "--params-file",
                                    str(config_path("station.yaml")),
                                    "-p", "operator_station:interface:=127.0.0.1",
                                    "-p", "operator_station:port:=0",
                                    "-p", "operator_station:require_token:=true"]


@pytest.mark.parametrize("args, message", [
    (["--interface", "0.0.0.0", "--port", "0"], "error: interface 0.0.0.0 is not loopback; the station "
                                                "binds elsewhere only with allow_remote:=true"),
    (["--port", "70000"], "station: --port must be 0 to 65535, not 70000"),
])
def test_morphoarms_station_refuses_in_one_sentence(args, message):
    import subprocess

    from helpers import VENV_BIN

    result = subprocess.run([str(VENV_BIN / "morphoarms"), "station", *args], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode != 0
    assert result.stderr.strip().startswith(message), result.stderr
    assert "Traceback" not in result.stderr


# -- the HTTP defences, byte by byte ---------------------------------------------------------
def _raw(port: int, data: bytes, timeout: float = 30.0) -> tuple[bytes, bool]:
    """Send ``data`` on one connection; (everything answered, whether the server closed it)."""
    import socket

    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        sock.sendall(data)
        answer = b""
        while True:
            try:
                chunk = sock.recv(65536)
            except TimeoutError:
                return answer, False
            if not chunk:
                return answer, True
            answer += chunk


def _request(port: int, method: str, path: str, body: bytes = b"", headers: dict | None = None) -> bytes:
    lines = [f"{method} {path} HTTP/1.1", f"Host: 127.0.0.1:{port}"]
    lines += [f"{k}: {v}" for k, v in (headers or {}).items()]
    if "Transfer-Encoding" not in (headers or {}):
        lines.append(f"Content-Length: {len(body)}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


def _status(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1])


def test_a_refused_post_cannot_smuggle_a_second_request_in_its_body(robot):
    port = robot.server.port
    inner = _request(port, "POST", "/api/mode", json.dumps({"mode": "manipulation"}).encode(),
                     {"Content-Type": "application/json"})
    before = robot.server.actions_run
    for headers in ({"Origin": "http://evil.example"}, {"Sec-Fetch-Site": "cross-site"},
                    {"Content-Type": "text/plain"}):
        headers = {"Content-Type": "application/json", **headers}
        answer, closed = _raw(port, _request(port, "POST", "/api/mode", inner, headers))
        # One answer, the refusal, and the connection closed: the body was never parsed
        # as a request.
        assert answer.count(b"HTTP/1.1 ") == 1 and _status(answer) in (403, 415), answer
        assert closed
    # The same, chunked: the chunk is neither run with {} nor parsed as the next request.
    chunked = _request(port, "POST", "/api/mode", f"{len(inner):x}\r\n".encode() + inner + b"\r\n0\r\n\r\n",
                       {"Content-Type": "application/json", "Transfer-Encoding": "chunked",
                        "Origin": "http://evil.example"})
    answer, closed = _raw(port, chunked)
    assert answer.count(b"HTTP/1.1 ") == 1 and _status(answer) == 403 and closed
    assert robot.server.actions_run == before
    # A chunked body from the page itself is read whole (not taken as {}).
    body = json.dumps({"mode": "flying"}).encode()
    answer, _ = _raw(port, _request(port, "POST", "/api/mode", f"{len(body):x}\r\n".encode() + body + b"\r\n0\r\n\r\n",
                                    {"Content-Type": "application/json", "Transfer-Encoding": "chunked",
                                     "Connection": "close"}))
    assert _status(answer) == 400 and b"unknown mode" in answer
    assert (get_json(robot.server.url + "api/state")["gait"] or {}).get("mode") != "manipulation"


@pytest.mark.parametrize("path, body", [
    ("/api/calibrate", b'{"hand": ["left"]}'),
    ("/api/calibrate", b'{"hand": {"a": 1}}'),
    ("/api/mode", b"[" * 2000 + b"]" * 2000),
    ("/api/mode", b'{"mode": 5}'),
    ("/api/mode", b'["manipulation"]'),
    ("/api/mode", b'"manipulation"'),
    ("/api/mode", b"\xff\xfe{}"),
    ("/api/mode", b'{"mode": "manipulation"'),
    ("/api/torque", b'{"on": null}'),
    ("/api/torque", b'{"on": 1}'),
    ("/api/gait_type", b'{"type": {}}'),
])
def test_bad_json_shapes_get_400(robot, path, body):
    answer, _ = _raw(robot.server.port, _request(robot.server.port, "POST", path, body, {
        "Content-Type": "application/json", "Connection": "close"}))
    assert _status(answer) == 400, answer
    message = json.loads(answer.split(b"\r\n\r\n", 1)[1])["message"]
    assert message and "Traceback" not in message


def test_half_open_connections_do_not_lock_the_page_out(ros_context):
    """500 connections that never finish a request: the oldest idle ones are closed to make
    way, and the page still answers (benchmarks/bench_station.py times it)."""
    import socket

    from morphoarms_ros.station import server

    station = _station(ros_context)
    sockets = []
    try:
        with spinning(ros_context, station):
            for _ in range(500):
                sock = socket.create_connection(("127.0.0.1", station.server.port), timeout=30)
                sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")  # never finished
                sockets.append(sock)
            state = get_json(station.server.url + "api/state")
            assert state["version"] >= 0
            assert station.server.connection_limit == server.MAX_CONNECTIONS  # ulimit -n is high here
            assert wait_for(lambda: station.server.connections_evicted >= 500 - server.MAX_CONNECTIONS, 120)
    finally:
        for sock in sockets:
            sock.close()
        station.close()


def test_a_connection_that_sends_no_request_is_closed(ros_context, monkeypatch):
    from morphoarms_ros.station import server

    monkeypatch.setattr(server, "IDLE_TIMEOUT", 0.5)
    station = _station(ros_context)
    try:
        with spinning(ros_context, station):
            answer, closed = _raw(station.server.port, b"GET / HTTP/1.1\r\nHost: 127.0.0.1", timeout=60)
            assert closed and answer == b""
    finally:
        station.close()


# -- Stop and the gait type -------------------------------------------------------------------
@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_stop_cancels_the_step_and_the_servos_hold_the_present_pose(ros_context, tmp_path, profile):
    """The Stop button, through the real gait node, bridge and a simulated STM32 of each
    profile: the step ends where it is, and the servos stay at that pose (not the stance)."""
    import threading

    from sensor_msgs.msg import JointState

    from firmware_bridge.joints import JOINT_NAMES
    from firmware_bridge.link import BridgeConfig
    from firmware_bridge.stm32_sim import PtySimulator, SimConfig, Stm32Sim

    link = str(tmp_path / "ttyMORPHO")
    runner = PtySimulator(Stm32Sim(profile, SimConfig(speed_scale=50)), link=link).start()
    gait = GaitNode(context=ros_context, parameter_overrides=[Parameter("idle_publish_rate", value=20.0)])
    bridge = SerialBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=link), Parameter("profile", value=profile),
        Parameter("morphogear.startup_delay", value=0.05)])
    station = _station(ros_context)
    probe = rclpy.create_node("station_stop_probe", context=ros_context)
    received: list[dict] = []
    lock = threading.Lock()

    def on_joints(msg):
        with lock:
            received.append(dict(zip(msg.name, msg.position)))

    probe.create_subscription(JointState, topics.JOINT_COMMANDS, on_joints, 50)
    command_pub = probe.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    config = BridgeConfig.from_params({"profile": profile})

    def on_the_wire(goal):
        if profile == "morphogear":
            return config.morphogear.mx_values(goal, config.limits) + config.morphogear.ax_values(goal, config.limits)
        by_id = config.ticks.goal_ticks(goal)
        return [by_id[i] for i in range(1, 17)]

    url = station.server.url
    try:
        with spinning(ros_context, gait, bridge, station, probe):
            assert wait_for(lambda: station._stop.service_is_ready(), 120)
            assert wait_for(lambda: (get_json(url + "api/state")["link"] or {}).get("state") == "connected", 120)
            assert wait_for(lambda: len(received) > 0, 120)
            stance = received[-1]
            command_pub.publish(GestureCommand(hand=GestureCommand.RIGHT, command="step_forward"))
            assert wait_for(lambda: ((get_json(url + "api/state")["gait"] or {}).get("progress") or 0) > 0.2, 120)
            status, answer = post_json(url + "api/stop", {})
            assert status == 200 and "stopped step_forward" in answer["message"], answer
            assert wait_for(lambda: not get_json(url + "api/state")["gait"]["busy"], 120)
            with lock:
                count = len(received)
            assert wait_for(lambda: len(received) >= count + 5, 120)
            with lock:
                held = received[count:]
            # Every goal after the stop is the same pose, and it is not the stance: the
            # limbs stay where the step had brought them.
            assert all(h == held[0] for h in held)
            assert max(abs(held[0][n] - stance[n]) for n in JOINT_NAMES) > 1e-3
            # The simulated servos reach that pose and stay there.
            assert wait_for(lambda: runner.sim.present() == on_the_wire(held[0]), 120), runner.sim.present()
            assert on_the_wire(held[0]) != on_the_wire(stance)
            with lock:
                count = len(received)
            assert wait_for(lambda: len(received) >= count + 5, 120)
            assert runner.sim.present() == on_the_wire(held[0])
            assert get_json(url + "api/state")["gait"]["mode"] == "locomotion"
            # Idle, Stop holds the resting pose and says so.
            status, answer = post_json(url + "api/stop", {})
            assert status == 200 and "nothing running" in answer["message"]
    finally:
        probe.destroy_node()
        for node in (station, bridge):
            node.close()
        runner.stop()


def test_the_gait_type_switch_sets_gait_nodes_parameter(ros_context):
    """The switch reads its choices from the parameter's descriptor; here it drives a
    parameter gait_node has today with choices (step.xi_formula), as it will drive gait.type."""
    gait = GaitNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=0.5)])
    station = _station(ros_context, gait_type_parameter="step.xi_formula", gesture_poll_period=0.1)
    probe = rclpy.create_node("station_gait_type_probe", context=ros_context)
    command_pub = probe.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    url = station.server.url
    try:
        with spinning(ros_context, gait, station, probe):
            assert wait_for(lambda: get_json(url + "api/state")["gait_types"].get("value") == "paper", 120)
            types = get_json(url + "api/state")["gait_types"]
            assert types["parameter"] == "step.xi_formula"
            assert types["choices"] == ["paper", "corrected", "straight"]
            status, answer = post_json(url + "api/gait_type", {"type": "straight"})
            assert status == 200 and "now straight" in answer["message"], answer
            assert gait.get_parameter("step.xi_formula").value == "straight"
            assert post_json(url + "api/gait_type", {"type": "flying"})[0] == 400
            # Refused while a primitive runs, with the reason.
            command_pub.publish(GestureCommand(hand=GestureCommand.RIGHT, command="step_forward"))
            assert wait_for(lambda: (get_json(url + "api/state")["gait"] or {}).get("busy"), 120)
            status, answer = post_json(url + "api/gait_type", {"type": "paper"})
            assert status == 409 and "while step_forward runs" in answer["message"], answer
            assert gait.get_parameter("step.xi_formula").value == "straight"
    finally:
        probe.destroy_node()
        station.close()


def test_without_the_parameter_there_is_no_gait_type_switch(ros_context):
    gait = GaitNode(context=ros_context)
    station = _station(ros_context, gesture_poll_period=0.1)  # gait.type: not in this gait_node
    try:
        with spinning(ros_context, gait, station):
            assert wait_for(lambda: station._gait_describe.service_is_ready(), 120)
            status, answer = post_json(station.server.url + "api/gait_type", {"type": "paper"})
            assert status == 409 and "does not offer gait.type" in answer["message"]
            assert get_json(station.server.url + "api/state")["gait_types"] == {}
    finally:
        station.close()


def test_a_wildcard_station_prints_addresses_the_laptop_can_use_and_checks_the_host(ros_context):
    from morphoarms_ros.station.access import interface_addresses

    station = _station(ros_context, interface="0.0.0.0", allow_remote=True)
    port = station.server.port
    try:
        with spinning(ros_context, station):
            others = [a for a in interface_addresses() if a != "127.0.0.1"]
            urls = station.server.urls
            assert urls[-1] == f"http://127.0.0.1:{port}/"
            if others:  # a machine with a network interface: that address comes first
                assert urls[0] == f"http://{others[0]}:{port}/"
            # In remote mode too, the Host must name this station.
            for host, status in ((f"127.0.0.1:{port}", 200), (f"rebound.example:{port}", 403),
                                 *((f"{a}:{port}", 200) for a in others)):
                answer, _ = _raw(port, _request(port, "GET", "/api/model", headers={"Connection": "close"})
                                 .replace(f"Host: 127.0.0.1:{port}".encode(), f"Host: {host}".encode()))
                assert _status(answer) == status, (host, answer[:200])
    finally:
        station.close()


def test_with_96_file_descriptors_idle_connections_do_not_stop_the_station():
    """The issue's probe: ``ulimit -n 96`` and 76 idle connections stopped the old server.
    The server alone in a process with that limit keeps answering."""
    import resource
    import socket
    import subprocess
    import sys

    child = (
        "import sys, time\n"
        "from morphoarms_ros.gestures import load_gesture_config\n"
        "from morphoarms_ros.station.access import AccessPolicy\n"
        "from morphoarms_ros.station.server import StationServer\n"
        "from morphoarms_ros.station.state import StationState\n"
        "server = StationServer(StationState(load_gesture_config('gestures.yaml')), lambda: {}, {},\n"
        "                       AccessPolicy(None), '127.0.0.1', 0)\n"
        "server.start()\n"
        "print(server.port, server.connection_limit, flush=True)\n"
        "sys.stdin.read()\n"
        "print(server.connections_evicted, flush=True)\n")
    proc = subprocess.Popen([sys.executable, "-c", child], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_NOFILE, (96, 96)))
    sockets = []
    try:
        port, limit = (int(v) for v in proc.stdout.readline().split())
        assert limit == 16  # (96 - 64) / 2: idle connections are closed before accept fails
        for _ in range(76):
            sock = socket.create_connection(("127.0.0.1", port), timeout=30)
            sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
            sockets.append(sock)
        for _ in range(3):
            answer, closed = _raw(port, _request(port, "GET", "/api/state", headers={"Connection": "close"}))
            assert _status(answer) == 200 and closed
        proc.stdin.close()
        assert int(proc.stdout.readline()) >= 76 - limit
    finally:
        for sock in sockets:
            sock.close()
        proc.kill()
        proc.wait()


def test_viewers_from_a_crowded_address_make_way_for_another_address():
    """Off loopback, a machine that opens many streams pushes out only its own."""
    from morphoarms_ros.gestures import load_gesture_config
    from morphoarms_ros.station import server
    from morphoarms_ros.station.access import AccessPolicy
    from morphoarms_ros.station.state import StationState

    station = server.StationServer(StationState(load_gesture_config()), lambda: {}, {},
                                   AccessPolicy(None), "127.0.0.1", 0)
    try:
        crowd = [station._admit("192.0.2.66") for _ in range(server.MAX_STREAMS)]
        operator = station._admit("192.0.2.10")
        assert crowd[0].evicted and not crowd[1].evicted
        for _ in range(3 * server.MAX_STREAMS):
            station._admit("192.0.2.66")
        assert not operator.evicted and station.streams == server.MAX_STREAMS
        assert station.streams_evicted == 1 + 3 * server.MAX_STREAMS
    finally:
        station.close()


def test_an_action_that_fails_is_a_500_with_its_reason_not_a_dead_page():
    from morphoarms_ros.gestures import load_gesture_config
    from morphoarms_ros.station import server
    from morphoarms_ros.station.access import AccessPolicy
    from morphoarms_ros.station.state import StationState

    def broken(body):
        return {}["missing"]

    lines = []
    station = server.StationServer(StationState(load_gesture_config()), lambda: {}, {"broken": broken},
                                   AccessPolicy(None), "127.0.0.1", 0, log=lines.append)
    station.start()
    try:
        status, answer = post_json(station.url + "api/broken", {})
        assert status == 500 and answer["message"] == "broken failed: KeyError: 'missing'"
        assert get_json(station.url + "api/state")["version"] >= 0  # still serving
        assert station.refusals == {"action-failed": 1} and len(lines) == 1
    finally:
        station.close()


def test_stop_gets_through_while_every_other_press_waits():
    """Four presses wait for a service that does not answer; a fifth is refused as busy,
    and Stop still runs at once."""
    import threading

    from morphoarms_ros.gestures import load_gesture_config
    from morphoarms_ros.station import server
    from morphoarms_ros.station.access import AccessPolicy
    from morphoarms_ros.station.state import StationState

    release = threading.Event()
    waiting = threading.Semaphore(0)

    def slow(body):
        waiting.release()
        release.wait(60)
        return True, "late"

    station = server.StationServer(StationState(load_gesture_config()), lambda: {},
                                   {"mode": slow, "stop": lambda body: (True, "stopped")},
                                   AccessPolicy(None), "127.0.0.1", 0)
    station.start()
    presses = [threading.Thread(target=post_json, args=(station.url + "api/mode", {"mode": "x"}))
               for _ in range(server.ACTION_WORKERS)]
    try:
        for press in presses:
            press.start()
        for _ in presses:
            assert waiting.acquire(timeout=60)
        assert post_json(station.url + "api/mode", {"mode": "x"})[0] == 503
        assert post_json(station.url + "api/stop", {}) == (200, {"ok": True, "message": "stopped"})
    finally:
        release.set()
        for press in presses:
            press.join(timeout=60)
        station.close()
