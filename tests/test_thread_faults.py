"""Node threads outlive any one bad input (issue 21, item 1): every input path is fuzzed
(datagrams of each UDP source, tracker frames, serial bytes), and afterwards the node must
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
