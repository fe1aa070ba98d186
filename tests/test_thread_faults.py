"""Node threads outlive any one bad input (issue 21, item 1): every input path is fuzzed
(datagrams of each UDP source, tracker frames, serial bytes, parameter sets, the station's
HTTP requests), and afterwards the node must
still do its job, not only be alive; an unexpected exception is counted and reported in
/diagnostics; a thread that keeps failing ends its process non-zero."""
from __future__ import annotations

import json
import math
import random
import socket

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from hypothesis import HealthCheck, given, settings, strategies as st
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data

from firmware_bridge.joints import stance_pose
from firmware_bridge.link import BridgeConfig, BridgeCore
from firmware_bridge.stm32_sim import SimConfig, Stm32Sim
from helpers import spinning, wait_for
from morphoarms_ros import topics
from morphoarms_ros.mocap import build_vicon_datagram, json_line
from morphoarms_ros.mocap.relay import MocapRelay, RelayConfig
from morphoarms_ros.mocap.samples import TrackedObject, TrackerFrame
from morphoarms_ros.gestures import load_gesture_config
from morphoarms_ros.station.access import TOKEN_HEADER, access_policy
from morphoarms_ros.station.server import BadRequest, StationServer
from morphoarms_ros.station.state import StationState
from morphoarms_ros.thread_faults import FATAL_EXIT, ThreadFaults

GOOD_VICON = build_vicon_datagram(1, [("left_glove", (300.0, 200.0, 1000.0), (0.0, 0.0, 0.0)),
                                      ("right_glove", (300.0, -200.0, 1000.0), (0.0, 0.0, 0.0))])
GOOD_JSON = json_line("left_glove", (0.3, 0.2, 1.0)) + json_line("right_glove", (0.3, -0.2, 1.0))

#: Crafted datagrams under max_datagram_bytes that once reached past the parser.
CRAFTED_JSON = [b"[" * 2000, b'{"name": "left_glove", "translation": [1, 2, 3], "frame": '
                + b"9" * 500 + b"}", b'{"name": "left_glove", "translation": [1e999, 0, 0]}',
                b'{"name": "left_glove", "translation": [' + b"1" * 400 + b', 0, 0]}',
                b'{"name": "left_glove", "translation": [0, 0, 0], "quaternion": [1e308, 1e308, 0, 0]}',
                b'{"name": "left_glove", "translation": [0, 0, 0], "units": []}',
                b'{"name": "left_glove", "translation": [0, 0, 0], "rotation": [1e308, 1e308, 1e308]}',
                b'\xff\xfe', b"null", b"[]", b'"x"', b"{}" * 500]

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
        st.sampled_from(["name", "translation", "frame", "units", "quaternion", "rotation",
                         "occluded", "x"]), inner, max_size=5), max_leaves=12)


def _relay_still_works(relay: MocapRelay) -> None:
    assert {p.hand for p in relay.handle(GOOD_VICON, "127.0.0.1", 100.0)} == {"left", "right"}
    assert {p.hand for p in relay.handle(GOOD_JSON, "127.0.0.1", 100.1, json_format=True)} \
        == {"left", "right"}


# ------------------------------------------------------------------ the helper
def test_faults_are_counted_reported_and_fatal_only_when_they_keep_coming():
    logged, exits = [], []
    t = [0.0]
    faults = ThreadFaults("n", logged.append, limit=5, window=1.0, clock=lambda: t[0],
                          exit=exits.append)
    assert faults.guard("rx", lambda: 1 / 0) is None
    assert faults.guard("rx", lambda x: x + 1, 1) == 2
    assert faults.values() == {"thread_faults": 1,
                               "last_thread_fault": "rx: ZeroDivisionError: division by zero"}
    assert "Traceback" in logged[0] and "goes on serving" in logged[0]
    assert faults.new_since_report() == 1 and faults.new_since_report() == 0
    for _ in range(3):                       # spread out: never fatal
        t[0] += 2.0
        faults.guard("rx", lambda: 1 / 0)
    assert exits == []
    t[0] += 2.0
    for _ in range(5):                       # five within a second: the thread is broken
        faults.guard("rx", lambda: 1 / 0)
    assert exits == [FATAL_EXIT]


# ------------------------------------------------------------------ relay core fuzz
@pytest.mark.parametrize("payload", CRAFTED_JSON)
def test_crafted_json_datagrams_are_counted_not_raised(payload):
    relay = MocapRelay(RelayConfig())
    poses = relay.handle(payload, "127.0.0.1", 1.0, json_format=True)
    for pose in poses:                  # what is published is a pose, never garbage
        assert math.isclose(math.hypot(*pose.orientation), 1.0)
        assert all(math.isfinite(v) for v in pose.position)
    if not poses:
        assert relay.counters.malformed + relay.counters.non_finite \
            + relay.counters.occluded + relay.counters.out_of_workspace >= 1
    _relay_still_works(relay)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(json_values, min_size=1, max_size=3))
def test_fuzzed_json_lines_never_escape_the_relay(records):
    relay = MocapRelay(RelayConfig())
    data = b"\n".join(json.dumps(r, allow_nan=True).encode() for r in records)
    relay.handle(data[:2048], "127.0.0.1", 1.0, json_format=True)
    _relay_still_works(relay)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600), st.integers(0, len(GOOD_VICON)))
def test_fuzzed_vicon_datagrams_never_escape_the_relay(noise, cut):
    relay = MocapRelay(RelayConfig())
    relay.handle(noise, "127.0.0.1", 1.0)
    corrupted = bytearray(GOOD_VICON[:cut] + noise)
    relay.handle(bytes(corrupted), "127.0.0.1", 1.0)
    _relay_still_works(relay)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["left_glove", "right_glove", "other", ""]),
                          st.tuples(*[st.floats(allow_nan=True, allow_infinity=True)] * 3),
                          st.booleans()), max_size=4),
       st.one_of(st.none(), st.integers(-2 ** 70, 2 ** 70)))
def test_fuzzed_tracker_frames_never_escape_the_relay(objects, number):
    relay = MocapRelay(RelayConfig())
    frame = TrackerFrame(frame_number=number, objects=tuple(
        TrackedObject(name=n, translation=t, orientation=None, occluded=o) for n, t, o in objects))
    try:
        relay.handle_frame(frame, 1.0)
    except (ValueError, OverflowError) as exc:      # pragma: no cover - would be a bug
        pytest.fail(f"handle_frame raised {exc!r}")
    _relay_still_works(relay)


# ------------------------------------------------------------------ the relay node
@pytest.mark.ros
def test_the_relay_node_serves_on_after_fuzz_and_an_unexpected_error(ros_context,
                                                                    monkeypatch):
    from morphoarms_ros.nodes.mocap_relay_node import MocapRelayNode

    relay = MocapRelayNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=0), Parameter("json_port", value=0),
        Parameter("diagnostics_period", value=0.1)])
    listener = rclpy.create_node("fault_listener", context=ros_context)
    poses: list[PoseStamped] = []
    diagnostics: list[DiagnosticArray] = []
    listener.create_subscription(PoseStamped, topics.HAND_POSE["left"], poses.append,
                                 qos_profile_sensor_data)
    listener.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append, 10)
    # An input no parser anticipates: the core itself raises (standing in for any bug).
    real_handle = relay._relay.handle

    def buggy(data, *args, **kwargs):
        if data == b"BOOM":
            raise RuntimeError("a bug no test foresaw")
        return real_handle(data, *args, **kwargs)

    monkeypatch.setattr(relay._relay, "handle", buggy)
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vicon, js = ("127.0.0.1", relay.vicon_port), ("127.0.0.1", relay.json_port)
    rng = random.Random(21)
    try:
        with spinning(ros_context, relay, listener):
            assert wait_for(lambda: relay.pose_publisher("left").get_subscription_count() > 0)
            out.sendto(b"BOOM", vicon)
            for payload in CRAFTED_JSON:
                out.sendto(payload, js)
            for _ in range(200):
                out.sendto(rng.randbytes(rng.randrange(1, 300)), rng.choice((vicon, js)))
            assert wait_for(lambda: relay.faults.count == 1)
            # still doing its job: a good datagram on each port is published
            poses.clear()
            out.sendto(GOOD_VICON, vicon)
            assert wait_for(lambda: len(poses) >= 1)
            out.sendto(GOOD_JSON, js)
            assert wait_for(lambda: len(poses) >= 2)
            assert relay._thread.is_alive()

            def reported():
                for d in diagnostics:
                    values = {v.key: v.value for v in d.status[0].values}
                    if values.get("thread_faults") == "1":
                        return d.status[0]
                return None

            assert wait_for(lambda: reported() is not None)
            status = reported()
            assert status.level == DiagnosticStatus.ERROR
            assert "unexpected error" in status.message and "a bug no test foresaw" in status.message
    finally:
        out.close()
        relay.destroy_node()
        listener.destroy_node()


# ------------------------------------------------------------------ serial bytes
@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=200), max_size=8), st.sampled_from(["morphogear", "ticks"]))
def test_fuzzed_serial_bytes_never_escape_the_bridge_core(chunks, profile):
    config = BridgeConfig.from_params({"morphogear.startup_delay": 0.0})
    core = BridgeCore(profile, config)
    core.set_goals(stance_pose(), 0.0)
    t = 0.0
    for chunk in chunks:
        core.step(t, chunk)
        t += 0.01
    # still doing its job: against the simulator, frames are acknowledged
    sim = Stm32Sim(profile, SimConfig(speed_scale=50))
    acknowledged = core.stats.frames_acknowledged
    for step in range(300):
        out = core.step(t, sim.output(t))
        if out:
            sim.receive(out, t)
        t += 0.005
    assert core.stats.frames_acknowledged > acknowledged
    assert all(math.isfinite(v) for v in core.joint_positions.values())


# ------------------------------------------------------------------ parameter sets
@pytest.mark.ros
def test_fuzzed_parameter_sets_leave_the_relay_serving(ros_context):
    from morphoarms_ros.mocap.relay import RELAY_PARAMETERS
    from morphoarms_ros.nodes.mocap_relay_node import MocapRelayNode

    relay = MocapRelayNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=0), Parameter("json_port", value=-1)])
    listener = rclpy.create_node("param_fuzz_listener", context=ros_context)
    poses: list[PoseStamped] = []
    listener.create_subscription(PoseStamped, topics.HAND_POSE["left"], poses.append,
                                 qos_profile_sensor_data)
    rng = random.Random(21)
    values = [0, -1, 1, 10 ** 9, -(10 ** 9), 0.0, -1.5, 1e300, float("nan"), float("inf"),
              "", "x", "left_glove", "1,2", True, False, [1, 2], ["a"], [0.5]]
    names = [spec.name for spec in RELAY_PARAMETERS
             if spec.name not in ("port", "json_port", "interface", "source")]
    out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with spinning(ros_context, relay, listener):
            for _ in range(300):
                name = rng.choice(names)
                value = rng.choice(values)
                try:
                    relay.set_parameters([Parameter(name, value=value)])
                except Exception as exc:  # rclpy refuses a type change before the node sees it
                    assert "InvalidParameterTypeException" in type(exc).__name__ or \
                        "Parameter" in type(exc).__name__, exc
            # whatever was accepted, put the hands' names back and check it still relays
            relay.set_parameters([Parameter("left_object", value="left_glove"),
                                  Parameter("right_object", value="right_glove"),
                                  Parameter("allowed_senders", value=""),
                                  Parameter("workspace_radius", value=10.0),
                                  Parameter("max_datagram_bytes", value=2048),
                                  Parameter("axis_map", value="x,y,z")])
            assert wait_for(lambda: relay.pose_publisher("left").get_subscription_count() > 0)
            assert wait_for(lambda: out.sendto(GOOD_VICON, ("127.0.0.1", relay.vicon_port))
                            and bool(poses), timeout=10)
            assert relay._thread.is_alive()
    finally:
        out.close()
        relay.destroy_node()
        listener.destroy_node()


@settings(max_examples=150, deadline=None)
@given(st.lists(st.binary(max_size=120), max_size=8), st.sampled_from(["morphogear", "ticks"]))
def test_fuzzed_host_bytes_never_escape_the_stm32_simulator(chunks, profile):
    sim = Stm32Sim(profile, SimConfig(speed_scale=50))
    t = 0.0
    for chunk in chunks:
        sim.receive(chunk, t)
        sim.output(t)
        t += 0.01
    # still doing its job: a bridge starting up against it gets its frames acknowledged
    core = BridgeCore(profile, BridgeConfig.from_params({"morphogear.startup_delay": 0.0}))
    core.set_goals(stance_pose(), t)
    for frame in core.startup(t):
        sim.receive(frame, t)
    for _ in range(300):
        out = core.step(t, sim.output(t))
        if out:
            sim.receive(out, t)
        t += 0.005
    assert core.stats.frames_acknowledged > 0


def test_the_pty_simulator_serves_on_after_an_unexpected_error(monkeypatch):
    import os
    import select as select_module

    from firmware_bridge.stm32_sim import PtySimulator

    sim = Stm32Sim("morphogear", SimConfig(speed_scale=50))
    real_receive = sim.receive
    calls = {"n": 0}

    def buggy(data, now):
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("a bug no test foresaw")
        return real_receive(data, now)

    monkeypatch.setattr(sim, "receive", buggy)
    with PtySimulator(sim) as runner:
        fd = os.open(runner.device, os.O_RDWR | os.O_NOCTTY)
        try:
            import tty
            tty.setraw(fd)
            core = BridgeCore("morphogear", BridgeConfig.from_params(
                {"morphogear.startup_delay": 0.0}))
            core.set_goals(stance_pose(), 0.0)
            os.write(fd, b"\xff\xff\x02\x06\xf7")          # eaten by the bug
            assert wait_for(lambda: runner.faults.count == 1)
            import time as time_module
            start = time_module.monotonic()
            acknowledged = False
            for frame in core.startup(0.0):
                os.write(fd, frame)
            while time_module.monotonic() - start < 20 and not acknowledged:
                now = time_module.monotonic() - start
                ready, _, _ = select_module.select([fd], [], [], 0.01)
                reply = os.read(fd, 4096) if ready else b""
                out = core.step(now, reply)
                if out:
                    os.write(fd, out)
                acknowledged = core.stats.frames_acknowledged > 0
            assert acknowledged
            assert runner._thread.is_alive()
        finally:
            os.close(fd)


# -- the station: every request, and the threads that feed the page ----------------------


@pytest.fixture(scope="module")
def station():
    """A real StationServer (aiohttp on loopback) whose buttons record what they were sent."""
    pressed: list[tuple[str, dict]] = []

    def action(name):
        def run(body):
            if not isinstance(body.get("mode", ""), str):
                raise BadRequest("mode must be a string")
            pressed.append((name, body))
            return True, f"{name} done"
        return run

    server = StationServer(StationState(load_gesture_config()), lambda: {"robot": None},
                           {name: action(name) for name in ("calibrate", "mode", "stop")},
                           access_policy("127.0.0.1", False), port=0)
    server.pressed = pressed
    server.start()
    yield server
    server.close()


def _exchange(port: int, data: bytes, quiet: float | None = None) -> bytes:
    """``data`` on one connection; everything answered until the server closes it (or an
    event stream's first event). With
    ``quiet``: when nothing comes for that long (a request still waiting for its body),
    end the input, so that the server must answer or close."""
    with socket.create_connection(("127.0.0.1", port), timeout=quiet or 60) as sock:
        try:
            sock.sendall(data)
        except OSError:  # the server may close first, having refused what it read
            pass
        answer = b""
        while True:
            try:
                chunk = sock.recv(65536)
            except TimeoutError:
                if quiet is None:
                    return answer
                sock.settimeout(60)
                quiet = None
                try:
                    sock.shutdown(socket.SHUT_WR)
                except OSError:
                    return answer
                continue
            except ConnectionResetError:
                return answer
            if not chunk:
                return answer
            answer += chunk
            if b"text/event-stream" in answer and b"\ndata: " in answer:
                return answer  # a viewer's stream: it never ends by itself


def _statuses(answer: bytes) -> list[int]:
    return [int(line.split(b" ", 2)[1]) for line in answer.split(b"\r\n")
            if line.startswith((b"HTTP/1.1 ", b"HTTP/1.0 "))]


def _station_still_works(server: StationServer) -> None:
    port = server.port
    answer = _exchange(port, f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                             f"Connection: close\r\n\r\n".encode())
    assert _statuses(answer) == [200] and json.loads(answer.split(b"\r\n\r\n", 1)[1])
    before = len(server.pressed)
    body = b'{"mode": "manipulation"}'
    answer = _exchange(port, f"POST /api/mode HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                             f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n"
                             f"Connection: close\r\n\r\n".encode() + body)
    assert _statuses(answer) == [200], answer
    assert server.pressed[before:] == [("mode", {"mode": "manipulation"})]


def _mostly(usual, unusual):
    """``usual`` nine times in ten: most requests get past aiohttp's parser."""
    return st.integers(0, 9).flatmap(lambda pick: unusual if pick == 9 else usual)


header_names = st.sampled_from(["Content-Type", "Content-Length", "Transfer-Encoding", "Origin",
                                "Sec-Fetch-Site", TOKEN_HEADER, "Connection", "Expect",
                                "Upgrade", "Cookie", "Range", "Host"])
header_values = _mostly(
    st.sampled_from(["127.0.0.1:{port}", "localhost:{port}", "evil.example", "application/json",
                     "application/json; charset=utf-8", "text/plain", "chunked", "gzip", "-1",
                     "0", "99999999999999999999", "1e3", "close", "keep-alive", "100-continue",
                     "websocket", "same-origin", "cross-site", "none", "http://127.0.0.1:{port}",
                     "null", "bytes=0-1", "a" * 64]),
    st.one_of(st.text(max_size=40), st.integers(-10, 10**6).map(str)))
paths = _mostly(
    st.sampled_from(["/", "/api/state", "/api/model", "/api/events", "/api/mode", "/api/stop",
                     "/api/token", "/api/calibrate", "/api/torque", "/api/", "/api/../api/mode",
                     "//api/mode", "/api/mode?x=1", "/api/mode#x", "/%00", "/%ff%fe", "*",
                     "http://127.0.0.1/api/mode", "/" + "a" * 3000]),
    st.text(min_size=1, max_size=60).map(lambda t: "/" + t))
methods = _mostly(st.sampled_from(["GET", "HEAD", "POST"]),
                  st.one_of(st.sampled_from(["PUT", "DELETE", "OPTIONS", "TRACE", "CONNECT",
                                             "PRI", "get"]), st.text(max_size=8)))
bodies = st.one_of(json_values.map(lambda v: json.dumps(v, allow_nan=True).encode()),
                   st.binary(max_size=300),
                   st.builds(lambda chunk: f"{len(chunk):x}\r\n".encode() + chunk + b"\r\n0\r\n\r\n",
                             st.binary(max_size=80)))


@st.composite
def http_requests(draw, port: int):
    method, path = draw(methods), draw(paths)
    version = draw(_mostly(st.just("HTTP/1.1"), st.sampled_from(["HTTP/1.0", "HTTP/2.0", "HTTP/1.1 x", ""])))
    lines = [f"{method} {path} {version}".rstrip()]
    if draw(_mostly(st.just(True), st.just(False))):  # past the Host check, into the station
        lines.append(f"Host: 127.0.0.1:{port}")
    for name, value in draw(st.lists(st.tuples(header_names, header_values), max_size=6)):
        lines.append(f"{name}: {value.replace('{port}', str(port))}")
    body = draw(bodies)
    if draw(st.booleans()):
        lines.append(f"Content-Length: {len(body)}")
    head = "\r\n".join(lines) + draw(_mostly(st.just("\r\n\r\n"), st.sampled_from(["\n\n", "\r\n", ""])))
    return head.encode("utf-8", "surrogatepass") + body


@settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_fuzzed_requests_never_escape_the_station(station, data):
    raw = data.draw(_mostly(http_requests(station.port), st.binary(max_size=600)))
    answer = _exchange(station.port, raw, quiet=1.0)
    assert 500 not in _statuses(answer), (raw, answer)
    assert station.faults.count == 0, station.faults.last


def test_the_station_serves_on_after_fuzz_and_an_unexpected_error(station, monkeypatch):
    _station_still_works(station)
    state, port = station.state, station.port
    real_snapshot = state.snapshot
    failures = {"next": True, "calls": 0}

    def snapshot(now):
        failures["calls"] += 1
        if failures["next"]:
            failures["next"] = False
            raise RuntimeError("a bug in the snapshot")
        return real_snapshot(now)

    monkeypatch.setattr(state, "snapshot", snapshot)
    answer = _exchange(port, f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                             f"Connection: close\r\n\r\n".encode())
    assert _statuses(answer) == [500] and b"goes on serving" in answer
    assert station.faults.count == 1 and "a bug in the snapshot" in station.faults.last
    _station_still_works(station)

    # The broadcast outlives a snapshot that fails: the viewer gets the one after it.
    with socket.create_connection(("127.0.0.1", port), timeout=60) as sock:
        sock.sendall(f"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        received = b""
        while received.count(b"data: ") < 1:
            received += sock.recv(65536)
        failures["next"], calls = True, failures["calls"]
        state.on_ball((1.0, 2.0, 0.05), 1.0)      # a change: the broadcast makes a snapshot
        while received.count(b"data: ") < 2:
            chunk = sock.recv(65536)
            assert chunk, "the event stream closed"
            received += chunk
    assert station.faults.count == 2 and failures["calls"] >= calls + 2
    assert "station broadcast" in station.faults.last
    _station_still_works(station)
    station.faults.count = 0


@pytest.mark.ros
def test_the_station_node_reports_a_failed_request_in_diagnostics(ros_context, monkeypatch):
    from morphoarms_ros.nodes.operator_station import OperatorStation

    node = OperatorStation(context=ros_context, parameter_overrides=[
        Parameter("port", value=0), Parameter("diagnostics_period", value=0.1)])
    listener = rclpy.create_node("station_fault_listener", context=ros_context)
    diagnostics: list[DiagnosticArray] = []
    listener.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append, 10)
    real_model = node.server._model
    monkeypatch.setattr(node.server, "_model", lambda: 1 / 0)

    def reported():
        for d in diagnostics:
            status = d.status[0]
            if {v.key: v.value for v in status.values}.get("thread_faults") == "1":
                return status
        return None

    port = node.server.port
    try:
        with spinning(ros_context, node, listener):
            answer = _exchange(port, f"GET /api/model HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                                     f"Connection: close\r\n\r\n".encode())
            assert _statuses(answer) == [500]
            assert wait_for(lambda: reported() is not None)
            status = reported()
            assert status.level == DiagnosticStatus.ERROR and "ZeroDivisionError" in status.message
            monkeypatch.setattr(node.server, "_model", real_model)
            _station_still_works_over_http(port)
    finally:
        node.close()
        node.destroy_node()
        listener.destroy_node()


def _station_still_works_over_http(port: int) -> None:
    for path in ("/api/model", "/api/state"):
        answer = _exchange(port, f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
                                 f"Connection: close\r\n\r\n".encode())
        assert _statuses(answer) == [200], answer[:200]


def _fuzz_parameters(node, rng: random.Random, rounds: int) -> dict[str, object]:
    """``rounds`` random sets of the node's parameters (wrong types and ranges among them,
    and read-only ones: rclpy or the node refuses those); returns the writable ones' values
    before, to restore."""
    names = [name for name in sorted(node._parameters) if name != "use_sim_time"
             and not name.startswith("qos_overrides.")]
    assert names, f"{node.get_name()} has no parameter to fuzz"
    before = {name: node.get_parameter(name).value for name in names}
    values = [0, -1, 1, 2, 10 ** 9, -(10 ** 9), 0.0, 0.5, -1.5, 1e300, float("nan"),
              float("inf"), "", "x", "paper", "balanced", "/dev/zero", True, False, [1, 2],
              ["a"], [0.5]]
    for _ in range(rounds):
        name = rng.choice(names)
        value = rng.choice(values + [before[name]])
        try:
            node.set_parameters([Parameter(name, value=value)])
        except Exception as exc:  # rclpy refuses a type change before the node sees it
            assert "Parameter" in type(exc).__name__, exc
    return {name: value for name, value in before.items()
            if not node.describe_parameter(name).read_only}


@pytest.mark.ros
def test_fuzzed_parameter_sets_leave_gesture_gait_and_bridge_doing_their_job(ros_context):
    from morphoarms_msgs.msg import GestureCommand, HandState
    from sensor_msgs.msg import JointState

    from morphoarms_ros.nodes.gait_node import GaitNode
    from morphoarms_ros.nodes.gesture_node import GestureNode
    from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode

    gait = GaitNode(context=ros_context, parameter_overrides=[
        Parameter("time_scale", value=0.1), Parameter("mx_speed", value=0)])
    gestures = GestureNode(context=ros_context)
    bridge = SerialBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value="loop://"), Parameter("morphogear.startup_delay", value=0.05)])
    listener = rclpy.create_node("robot_param_fuzz_listener", context=ros_context)
    goals: list[JointState] = []
    states: list[HandState] = []
    listener.create_subscription(JointState, topics.JOINT_COMMANDS, goals.append, 10)
    listener.create_subscription(HandState, topics.HAND_STATE["left"], states.append, 10)
    command = listener.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    pose = listener.create_publisher(PoseStamped, topics.HAND_POSE["left"], qos_profile_sensor_data)
    rng = random.Random(21)
    try:
        with spinning(ros_context, gait, gestures, bridge, listener):
            for node in (gestures, gait, bridge):
                before = _fuzz_parameters(node, rng, 150)
                for name, value in before.items():   # each back as it was: all accepted
                    result = node.set_parameters([Parameter(name, value=value)])[0]
                    assert result.successful, (node.get_name(), name, result.reason)
            # the gesture node still turns a pose into a hand state
            assert wait_for(lambda: gestures.count_publishers(topics.HAND_POSE["left"]) > 0)
            assert wait_for(lambda: (pose.publish(PoseStamped()) or bool(states)), timeout=10)
            # the gait still walks on a command, and the bridge still sends its goals
            sent = bridge.core.stats.frames_sent
            assert wait_for(lambda: gait.count_publishers(topics.GESTURE_COMMANDS) > 0)
            command.publish(GestureCommand(command="step_forward"))
            assert wait_for(lambda: len(goals) >= 5, timeout=30)
            assert wait_for(lambda: bridge.core.stats.frames_sent > sent + 2, timeout=30)
            assert all(math.isfinite(v) for v in goals[-1].position)
    finally:
        for node in (bridge,):
            node.close()
        listener.destroy_node()


# ------------------------------------------------------------------ pose messages
@pytest.mark.ros
def test_gesture_node_serves_on_after_pose_bytes_of_no_pose_and_stamps_before_1970(ros_context):
    """Another publisher's serialized bytes reach gesture_node as they are (it reads poses
    from their CDR bytes): bytes of no PoseStamped, cut or noisy ones, and a stamp before
    1970 (which rclpy's Time refuses) are counted rejections or plain poses, never a dead
    executor; afterwards a pose still makes a hand state."""
    from rclpy.serialization import serialize_message

    from morphoarms_ros.nodes.gesture_node import GestureNode

    gestures = GestureNode(context=ros_context)
    listener = rclpy.create_node("pose_bytes_fuzzer", context=ros_context)
    out = listener.create_publisher(PoseStamped, topics.HAND_POSE["left"], qos_profile_sensor_data)
    good = PoseStamped()
    good.header.frame_id = "mocap"
    good.pose.position.x = 0.3
    raw = serialize_message(good)
    early = PoseStamped()
    early.header.stamp.sec = -5
    rng = random.Random(21)
    crafted = [b"", b"\x00\x01\x00\x00", b"\x00\x01\x00\x00" + b"\xff" * 20, raw[:-1], raw[:10],
               b"\x00\x00\x00\x00" + raw[4:], raw[:4] + b"\xff\xff\xff\x7f" + raw[8:],
               serialize_message(early)]
    crafted += [bytes(b ^ rng.randrange(256) if rng.random() < 0.1 else b for b in raw)
                for _ in range(100)]
    crafted += [rng.randbytes(rng.randrange(1, 120)) for _ in range(100)]
    try:
        with spinning(ros_context, gestures, listener) as executor:
            assert wait_for(lambda: out.get_subscription_count() > 0)
            for data in crafted:
                out.publish(data)
            # still recognising: a well-formed pose, newer than all, is a valid sample
            assert wait_for(lambda: gestures.rejected_poses > 0, timeout=30)
            counters = gestures._recognizer.counters
            valid = counters("left").valid_samples
            good.header.stamp.sec = 10 ** 6
            assert wait_for(lambda: out.publish(good) or counters("left").valid_samples > valid,
                            timeout=30)
            assert executor.context.ok()
    finally:
        listener.destroy_node()
