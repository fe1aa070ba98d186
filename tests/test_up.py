"""``morphoarms up`` and the launch file: one table of nodes, the console scripts and the
params files agree; up starts everything, restarts a node that dies, stops in order
(bridge last) and exits 0; a node that cannot start ends up with that node's error."""
from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import tomllib
from pathlib import Path

import pytest
import yaml

from morphoarms_ros.bringup.supervisor import error_sentence
from morphoarms_ros.bringup.table import NODES, SIM_NAME, Options, plan
from morphoarms_ros.commands.up import physics_available
from morphoarms_ros.config import config_dir
from morphoarms_ros.node_runtime import (DEFAULT_EXECUTOR, EXECUTOR_ENV, EXECUTORS, executor_kind,
                                         executor_refusal)

from helpers import REPO, VENV_BIN, get_json, post_json, wait_for
from up_helpers import Output, config_copy, free_ports_config, start_up, stop, up_children

SCRIPTS = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
#: Console scripts of nodes that ``up`` does not start, each with the reason.
NOT_STARTED_BY_UP: dict[str, str] = {}


def _launch_file():
    spec = importlib.util.spec_from_file_location("morphoarms_launch", REPO / "launch/morphoarms.launch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- the table ---------------------------------------------------------------------------
def test_every_node_in_the_table_has_its_console_script_and_params_files():
    for entry in NODES:
        assert entry.executable in SCRIPTS, f"{entry.executable} is not a console script"
        module = SCRIPTS[entry.executable].split(":")[0]
        assert importlib.util.find_spec(module) is not None
        for name in entry.params_files:
            document = yaml.safe_load((config_dir() / name).read_text())
            assert entry.name in document or "/**" in document, f"{name} has nothing for {entry.name}"
        # Each node's own file names it (so a params file cannot go to the wrong node).
        if entry.params_files:
            assert any(entry.name in yaml.safe_load((config_dir() / n).read_text())
                       for n in entry.params_files)
        else:  # only the twin, whose few parameters up sets (profile, link)
            assert entry.name == "twin_node"


def test_every_node_script_is_started_by_up():
    nodes = {name for name, target in SCRIPTS.items() if ".nodes." in target}
    assert nodes - set(NOT_STARTED_BY_UP) == {entry.executable for entry in NODES}


def test_the_plan_starts_the_simulator_first_and_stops_the_bridge_after_its_feeders(tmp_path):
    link = str(tmp_path / "tty")
    launches = plan(Options(sim=True, station=True, profile="ticks", sim_link=link))
    names = [launch.name for launch in launches]
    assert names == [SIM_NAME, "serial_bridge_node", "gait_node", "gesture_node",
                     "mocap_relay_node", "tf_publisher_node", "operator_station"]
    stop_order = names[::-1]
    assert stop_order.index("serial_bridge_node") == len(names) - 2  # then only the simulator
    sim, bridge = launches[0], launches[1]
    assert sim.argv() == ["morphoarms", "stm32-sim", "--profile", "ticks", "--link", link]
    argv = bridge.argv(Path("/bin"))
    assert argv[:2] == ["/bin/serial_bridge_node", "--ros-args"]
    assert argv[2:6] == ["--params-file", str(config_dir() / "robot.yaml"),
                         "--params-file", str(config_dir() / "bridge.yaml")]
    assert argv[6:] == ["-p", "serial_bridge_node:profile:=ticks",
                        "-p", f"serial_bridge_node:port:={link}"]
    # Without --station and --sim: the four robot nodes, nothing overridden.
    plain = plan(Options())
    assert [launch.name for launch in plain] == names[1:6]
    assert all(not launch.overrides for launch in plain)


def test_with_physics_the_twin_node_is_the_simulator(tmp_path):
    link = str(tmp_path / "tty")
    launches = plan(Options(sim=True, physics=True, sim_link=link, profile="ticks"))
    assert [launch.name for launch in launches] == ["twin_node", "serial_bridge_node", "gait_node",
                                                   "gesture_node", "mocap_relay_node",
                                                   "tf_publisher_node"]
    assert launches[0].argv() == ["twin_node", "--ros-args", "-p", "twin_node:profile:=ticks",
                                  "-p", f"twin_node:link:={link}"]
    assert launches[1].overrides == {"profile": "ticks", "port": link}


def test_the_simulator_speaks_the_configured_profile_by_default(tmp_path):
    profile = yaml.safe_load((config_dir() / "bridge.yaml").read_text())["serial_bridge_node"][
        "ros__parameters"]["profile"]
    sim = plan(Options(sim=True, sim_link=str(tmp_path / "t")))[0]
    assert sim.arguments[:3] == ("stm32-sim", "--profile", profile)


@pytest.mark.parametrize("options, message", [
    (Options(physics=True), "--physics needs --sim"),
    (Options(sim=True, port="/dev/x", sim_link="/tmp/x"), "exclude each other"),
    (Options(profile="serial"), "unknown profile"),
])
def test_combinations_that_cannot_run_are_refused(options, message):
    with pytest.raises(ValueError, match=message):
        plan(options)


@pytest.mark.parametrize("kwargs", [
    {}, {"station": True}, {"sim": True, "profile": "ticks"}, {"port": "loop://", "profile": "morphogear"},
    {"sim": True, "physics": True, "station": True},
])
def test_the_launch_file_starts_what_up_starts(kwargs, tmp_path):
    launch_file = _launch_file()
    link = str(tmp_path / "tty")
    options = Options(sim_link=link if kwargs.get("sim") else None,
                      description_file=launch_file.DESCRIPTION_AS_PARAMETER, **kwargs)
    assert launch_file.processes(sim_link=link, **kwargs) == plan(options)
    assert set(launch_file.ARGUMENTS) >= {"sim", "physics", "profile", "port", "station",
                                          "tf_publisher", "relay_port", "station_interface",
                                          "station_port", "station_token_file", "respawn",
                                          "respawn_delay"}


# -- who puts the robot on /tf -------------------------------------------------------------
def test_auto_uses_robot_state_publisher_where_installed_and_keeps_the_body_frames(tmp_path):
    rsp = tmp_path / "lib/robot_state_publisher/robot_state_publisher"
    description = str(tmp_path / "robot_description.yaml")
    found = plan(Options(description_file=description), find_rsp=lambda: rsp)
    by_name = {launch.name: launch for launch in found}
    names = [launch.name for launch in found]
    assert names.index("robot_state_publisher") == names.index("tf_publisher_node") - 1
    assert by_name["robot_state_publisher"].argv() == [str(rsp), "--ros-args", "--params-file",
                                                        description]
    assert by_name["tf_publisher_node"].overrides == {"robot_state": False}
    builtin = plan(Options(tf_publisher="builtin"), find_rsp=lambda: rsp)
    assert "robot_state_publisher" not in [launch.name for launch in builtin]
    assert {launch.name: launch for launch in builtin}["tf_publisher_node"].overrides == {}
    absent = plan(Options(), find_rsp=lambda: None)
    assert [launch.name for launch in absent] == [launch.name for launch in builtin]
    with pytest.raises(ValueError, match="robot_state_publisher is not installed"):
        plan(Options(tf_publisher="robot_state_publisher"), find_rsp=lambda: None)
    with pytest.raises(ValueError, match="unknown TF publisher"):
        plan(Options(tf_publisher="tf2"))


def test_up_with_foxglove_serves_the_graph_last_started_first_stopped(tmp_path):
    from morphoarms_ros.bringup.table import FOXGLOVE_NAME

    launches = plan(Options(foxglove_port=8766), find_rsp=lambda: None)
    assert launches[-1].name == FOXGLOVE_NAME
    assert launches[-1].argv(Path("/bin")) == ["/bin/morphoarms", "foxglove", "--port", "8766"]
    assert FOXGLOVE_NAME not in [launch.name for launch in plan(Options(), find_rsp=lambda: None)]
    with pytest.raises(ValueError, match="--foxglove port must be 0 to 65535"):
        plan(Options(foxglove_port=70000))


@pytest.mark.ros
@pytest.mark.slow
def test_up_sim_with_foxglove_shows_the_robot_to_a_viewer(tmp_path):
    """What a new user does: ``morphoarms up --sim --foxglove``, then a Foxglove viewer
    connects and gets the URDF and the joints' transforms."""
    import json
    import struct
    import socket

    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String
    from websockets.sync.client import connect

    with socket.socket() as probe:  # a free TCP port for the server
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    proc = start_up("--sim", "--foxglove", str(port),
                    env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path))}, cwd=tmp_path)
    out = Output(proc)
    try:
        assert out.wait_for(r"\[up *\] running: .*morphoarms_foxglove"), out.text()
        with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
            channels = {}
            while "/robot_description" not in channels or "/tf" not in channels:
                message = json.loads(ws.recv(timeout=60))
                if message["op"] == "advertise":
                    channels.update({c["topic"]: c for c in message["channels"]})
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": channels["/robot_description"]["id"]},
                {"id": 2, "channelId": channels["/tf"]["id"]}]}))
            got = {}
            while len(got) < 2:
                frame = ws.recv(timeout=60)
                if isinstance(frame, bytes) and frame[0] == 0x01:
                    got[struct.unpack_from("<I", frame, 1)[0]] = bytes(frame[13:])
        assert deserialize_message(got[1], String).data.startswith("<?xml")
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 0, out.text()
    text = out.text()
    assert re.findall(r"stopping (\w+)", text)[0] == "morphoarms_foxglove", text


def test_robot_state_publisher_is_found_in_an_ament_prefix(tmp_path, monkeypatch):
    from morphoarms_ros.bringup.table import find_robot_state_publisher

    exe = tmp_path / "ros/lib/robot_state_publisher/robot_state_publisher"
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'empty'}:{tmp_path / 'ros'}")
    assert find_robot_state_publisher() is None
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\n")
    assert find_robot_state_publisher() is None  # not executable
    exe.chmod(0o755)
    assert find_robot_state_publisher() == exe


def test_up_refuses_robot_state_publisher_where_it_is_not_installed(tmp_path):
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "up", "--tf-publisher", "robot_state_publisher"],
                            capture_output=True, text=True, timeout=60, cwd=tmp_path,
                            env=dict(os.environ, AMENT_PREFIX_PATH=str(tmp_path)))
    assert result.returncode == 2
    assert result.stderr.startswith("up: robot_state_publisher is not installed") and \
        "--tf-publisher builtin" in result.stderr and "Traceback" not in result.stderr


def test_robot_state_publisher_gets_the_description_as_a_params_file():
    import yaml as pyyaml

    from morphoarms_ros.bringup.table import robot_description_params
    from morphoarms_ros.description.tf_tree import default_urdf

    document = pyyaml.safe_load(robot_description_params(default_urdf()))
    assert document["robot_state_publisher"]["ros__parameters"]["robot_description"] == default_urdf()


def test_the_launch_arguments_reach_the_nodes_and_wrong_ones_are_one_sentence():
    launch_file = _launch_file()
    assert launch_file.node_parameters({"relay_port": "51002", "station_port": "0",
                                        "station_interface": "0.0.0.0",
                                        "station_allow_remote": "true",
                                        "station_token_file": "/etc/token"}) == {
        "mocap_relay_node": {"port": 51002},
        "operator_station": {"port": 0, "interface": "0.0.0.0", "allow_remote": True,
                             "token_file": "/etc/token"}}
    assert launch_file.node_parameters({name: d for name, (d, _) in launch_file.ARGUMENTS.items()}) == {}
    with pytest.raises(ValueError, match="relay_port:=x is not a port number"):
        launch_file.node_parameters({"relay_port": "x"})
    with pytest.raises(ValueError, match="outside"):
        launch_file.node_parameters({"station_port": "70000"})
    # up's first restart comes after the supervisor's backoff_min: launch's respawn too.
    from morphoarms_ros.bringup.supervisor import Policy

    assert float(launch_file.ARGUMENTS["respawn_delay"][0]) == Policy().backoff_min
    assert launch_file.respawn_delay("2") == 2.0
    with pytest.raises(ValueError, match="respawn_delay"):
        launch_file.respawn_delay("soon")


def test_physics_without_mujoco_is_a_clear_error_in_the_launch_file(monkeypatch):
    import importlib.util as util

    launch_file = _launch_file()
    launch_file.check_physics(False)
    real = util.find_spec
    monkeypatch.setattr(util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a))
    with pytest.raises(RuntimeError, match="physics:=true needs MuJoCo"):
        launch_file.check_physics(True)


def test_error_sentence_names_the_cause():
    assert error_sentence(["[INFO] starting", "error: parameter time_scale = 0.0 is out of range"], 1) \
        == "parameter time_scale = 0.0 is out of range"
    assert error_sentence(["Traceback (most recent call last):", "  File x", "RCLError: bad file"], 1) \
        == "RCLError: bad file"
    assert error_sentence([], 3) == "it exited with code 3"
    # A killed node's last line is not why it ended: the signal is.
    assert error_sentence(["error: an old complaint"], -9) == "killed by SIGKILL"
    assert error_sentence([], -15) == "killed by SIGTERM"


# -- the command -------------------------------------------------------------------------
def test_a_missing_serial_port_is_one_sentence(tmp_path):
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "up", "--port", str(tmp_path / "ttyNONE")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip() == (f"up: serial_bridge_node cannot start: the serial port "
                                     f"{tmp_path / 'ttyNONE'} does not exist")
    assert "Traceback" not in result.stdout + result.stderr


def test_without_port_the_configured_serial_port_is_checked_too(tmp_path):
    folder = config_copy(tmp_path, {})
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "up", "--station"], capture_output=True,
                            text=True, timeout=120, env=dict(os.environ, MORPHOARMS_CONFIG_DIR=str(folder)))
    assert result.returncode == 2
    assert result.stderr.strip().startswith("up: serial_bridge_node cannot start: the serial port "
                                            "/dev/serial/by-id/"), result.stderr
    assert result.stdout == ""  # nothing started


@pytest.mark.parametrize("kind, option, message", [
    ("tcp", "--station-port", "operator_station cannot start: TCP port {port} on 127.0.0.1 is taken"),
    ("udp", "--relay-port", "mocap_relay_node cannot start: UDP port {port} on 127.0.0.1 is taken"),
])
def test_a_taken_port_is_found_before_anything_starts(tmp_path, kind, option, message):
    import socket

    folder = free_ports_config(tmp_path)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM if kind == "tcp" else socket.SOCK_DGRAM) as holder:
        holder.bind(("127.0.0.1", 0))
        if kind == "tcp":
            holder.listen()
        port = holder.getsockname()[1]
        result = subprocess.run([str(VENV_BIN / "morphoarms"), "up", "--sim", "--station", option, str(port)],
                                capture_output=True, text=True, timeout=120,
                                env=dict(os.environ, MORPHOARMS_CONFIG_DIR=str(folder)))
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip().startswith("up: " + message.format(port=port)), result.stderr
    assert result.stdout == ""  # nothing started


def test_the_station_and_relay_options_reach_their_nodes(tmp_path):
    launches = plan(Options(station=True, relay_port=51002, station_interface="0.0.0.0", station_port=0,
                            station_token_file="/etc/morphoarms/token", station_allow_remote=True))
    overrides = {launch.name: dict(launch.overrides) for launch in launches}
    assert overrides["mocap_relay_node"] == {"port": 51002}
    assert overrides["operator_station"] == {"interface": "0.0.0.0", "port": 0,
                                             "token_file": "/etc/morphoarms/token", "allow_remote": True}
    assert overrides["gait_node"] == {}


def test_physics_is_refused_clearly_when_absent_or_without_sim():
    result = subprocess.run([str(VENV_BIN / "morphoarms"), "up", "--physics"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    expected = "--physics needs --sim" if physics_available() else "does not have"
    assert expected in result.stderr and len(result.stderr.strip().splitlines()) == 1


@pytest.mark.ros
@pytest.mark.slow
def test_a_node_with_bad_params_ends_up_with_its_error(tmp_path):
    folder = config_copy(tmp_path, {"gait.yaml": ("time_scale: 1.0", "time_scale: 0.0")})
    proc = start_up("--sim", env={"MORPHOARMS_CONFIG_DIR": str(folder)})
    out = Output(proc)
    try:
        assert proc.wait(timeout=240) == 1
    finally:
        if proc.poll() is None:
            proc.kill()
    text = out.text()
    last = text.strip().splitlines()[-1]
    assert last.startswith("[up") and "error: gait_node could not start:" in last, text
    assert "time_scale" in last, text
    # What had started was stopped again, bridge before the simulator.
    assert text.index("stopping serial_bridge_node") < text.index("stopping stm32_sim"), text
    assert not (tmp_path / "ttyMORPHO").exists()


@pytest.mark.ros
@pytest.mark.slow
def test_up_restarts_a_dead_node_and_stops_everything_in_order(tmp_path):
    runs = tmp_path / "runs"  # where up makes its run folder (the simulator's pty link)
    runs.mkdir()
    proc = start_up("--sim", "--station", env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path)),
                                               "TMPDIR": str(runs)}, cwd=tmp_path)
    out = Output(proc)
    try:
        assert out.wait_for(r"\[up *\] running: "), out.text()
        assert [p.name.startswith("morphoarms-up-") for p in runs.iterdir()] == [True]
        children = up_children(proc.pid)
        assert set(children) == {entry.name for entry in NODES} - {"twin_node"}, children
        os.kill(children["gait_node"], signal.SIGKILL)
        assert out.wait_for(r"gait_node was killed by SIGKILL; restarting in 0\.5 s "
                            r"\(restart 1 of 5 within 60 s\)"), out.text()
        assert out.wait_for(r"gait_node is up again"), out.text()
        # The terminal or SSH session closes: the same ordered stop as Ctrl-C or SIGTERM
        # (the browser test stops up with Ctrl-C).
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(timeout=120) == 0, out.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = out.text()
    stops = re.findall(r"stopping (\w+)", text)
    assert stops == ["operator_station", "tf_publisher_node", "mocap_relay_node", "gesture_node",
                     "gait_node", "serial_bridge_node", "stm32_sim"], text
    assert text.strip().endswith("all stopped"), text
    assert "Traceback" not in text, text
    assert list(runs.iterdir()) == []  # the run folder is gone
    # Every log line is prefixed by its process.
    assert all(re.match(r"\[[\w ]+\] ", line) for line in text.splitlines()), text


@pytest.mark.ros
@pytest.mark.slow
def test_up_with_physics_shows_the_twin_on_the_station(tmp_path):
    proc = start_up("--sim", "--physics", "--station",
                     env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path))}, cwd=tmp_path)
    out = Output(proc)
    try:
        assert out.wait_for(r"\[up *\] running: "), out.text()
        url = re.search(r"station on (http://\S+/)", out.wait_for(r"station on http://")).group(1)

        def state():
            return get_json(url + "api/state")

        assert wait_for(lambda: (state()["body"] or {}).get("source") == "twin"
                        and state()["ball"] is not None, 120), out.text()
        # /bridge_status comes at 1 Hz, independently of the twin's poses: wait for it too.
        assert wait_for(lambda: (state()["link"] or {}).get("state") == "connected", 60), state()
        assert get_json(url + "api/model")["scene"]["box"]["xy"] is not None
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 0, out.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    stops = re.findall(r"stopping (\w+)", out.text())
    assert stops[-2:] == ["serial_bridge_node", "twin_node"], out.text()


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_the_twin_holds_the_pose_the_stations_stop_left(tmp_path, ros_context, profile):
    """Stop on the station during the mode switch, on each profile, with the physics twin
    behind the simulated STM32: the goals hold, and the twin's joints reach them and stay."""
    import math
    import threading

    import rclpy
    from sensor_msgs.msg import JointState

    from morphoarms_ros import topics

    from helpers import spinning

    if not physics_available():
        pytest.fail("the physics twin is not installed (make setup installs mujoco)")
    latest: dict[str, list] = {"goals": [], "twin": []}
    counts = {"goals": 0, "twin": 0}
    lock = threading.Lock()
    probe = rclpy.create_node("stop_twin_probe", context=ros_context)
    for key, topic in (("goals", topics.JOINT_COMMANDS), ("twin", topics.TWIN_JOINT_TORQUES)):
        probe.create_subscription(JointState, topic, lambda msg, key=key: _keep(latest, counts, lock, key, msg), 50)
    proc = start_up("--sim", "--physics", "--station", "--profile", profile,
                    env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path))}, cwd=tmp_path)
    out = Output(proc)

    try:
        with spinning(ros_context, probe):
            assert out.wait_for(r"\[up *\] running: "), out.text()
            url = re.search(r"station on (http://\S+/)", out.wait_for(r"station on http://")).group(1)

            def gait():
                return get_json(url + "api/state")["gait"] or {}

            assert wait_for(lambda: gait().get("mode") == "locomotion" and latest["twin"] and latest["goals"],
                            120), out.text()
            with lock:
                start = dict(latest["goals"][-1])
            status, answer = post_json(url + "api/mode", {"mode": "manipulation"})
            assert answer["ok"], (status, answer, out.text())
            assert wait_for(lambda: gait().get("progress", 0) > 0.3, 120)
            status, answer = post_json(url + "api/stop", {})
            assert answer["ok"] and "stopped switch_mode" in answer["message"], (status, answer, out.text())
            assert wait_for(lambda: not gait().get("busy"), 60)
            count = counts["goals"]
            assert wait_for(lambda: counts["goals"] >= count + 2, 60)
            with lock:
                held = latest["goals"][-1]
            moved = max(abs(held[n] - start[n]) for n in held)
            assert moved > math.radians(5), "the switch had not moved the limbs before Stop"

            def twin_at_held():
                with lock:
                    twin = latest["twin"][-1]
                return all(abs(twin[n] - held[n]) < math.radians(3) for n in held
                           if n in twin and not n.endswith("gripper"))

            assert wait_for(twin_at_held, 120), (held, latest["twin"][-1])
            count = counts["twin"]
            assert wait_for(lambda: counts["twin"] >= count + 20, 60)
            assert twin_at_held()  # and it stays there
            with lock:
                assert latest["goals"][-1] == held
            assert gait()["mode"] == "locomotion"  # a stopped switch has not switched
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=120) == 0, out.text()
    finally:
        probe.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _keep(latest: dict, counts: dict, lock, key: str, msg) -> None:
    with lock:
        latest[key].append(dict(zip(msg.name, msg.position)))
        del latest[key][:-200]
        counts[key] += 1


def _free_port(kind: int) -> int:
    import socket

    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.ros
@pytest.mark.slow
def test_two_up_runs_side_by_side_on_their_own_ports_and_domains(tmp_path):
    import socket

    base = int(os.environ.get("ROS_DOMAIN_ID", "0"))
    runs = []
    for k in range(2):
        domain = str((base + 37 + k) % 100 + 1)
        relay, station = _free_port(socket.SOCK_DGRAM), _free_port(socket.SOCK_STREAM)
        proc = start_up("--sim", "--station", "--relay-port", str(relay), "--station-port", str(station),
                        env={"ROS_DOMAIN_ID": domain}, cwd=tmp_path)
        runs.append((proc, Output(proc), station))
    try:
        for proc, out, station in runs:
            assert out.wait_for(r"\[up *\] running: "), out.text()
            assert out.wait_for(rf"127\.0\.0\.1:{station}"), out.text()
        for proc, out, _ in runs:
            assert proc.poll() is None, out.text()  # neither took the other's port or pty
        for proc, out, _ in runs:
            proc.send_signal(signal.SIGINT)
        for proc, out, _ in runs:
            assert proc.wait(timeout=120) == 0, out.text()
            assert "Traceback" not in out.text() and out.text().strip().endswith("all stopped")
    finally:
        for proc, _, _ in runs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def test_the_nodes_spin_on_the_events_executor_unless_told_otherwise(monkeypatch):
    """The default is the EventsExecutor (docs/benchmarks.md: half the CPU, the latency
    aim met); $MORPHOARMS_EXECUTOR=single chooses the SingleThreadedExecutor, and a name
    that is neither is refused in one sentence."""
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_kind() == DEFAULT_EXECUTOR == "events" and executor_refusal() is None
    monkeypatch.setenv(EXECUTOR_ENV, "single")
    assert executor_kind() == "single" and executor_refusal() is None
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    assert executor_refusal() == ("$MORPHOARMS_EXECUTOR is 'multi'; choose events or single "
                                  "(or leave it unset)")


@pytest.mark.ros
@pytest.mark.parametrize("executor", EXECUTORS)
def test_up_executor_runs_every_node_on_it_and_the_robot_walks(executor, tmp_path, ros_context):
    """`up --executor X`: each node gets $MORPHOARMS_EXECUTOR=X, and the robot side still
    does its job: a step_forward command moves the joint goals, and the bridge sends them
    to the simulator (its frame counter in /bridge_status goes up), and an Execute goal
    finishes (its execute callback awaits the primitive's end, which the EventsExecutor
    of rclpy 7.1.6 must resume)."""
    import rclpy
    from morphoarms_msgs.action import Execute
    from morphoarms_msgs.msg import BridgeStatus, GaitStatus, GestureCommand
    from rclpy.action import ActionClient
    from sensor_msgs.msg import JointState

    from helpers import on_spin_thread, spinning
    from morphoarms_ros import topics

    proc = start_up("--sim", "--executor", executor,
                    env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path))}, cwd=tmp_path)
    out = Output(proc)
    listener = rclpy.create_node(f"{executor}_executor_check", context=ros_context)
    goals: list[JointState] = []
    status: list[BridgeStatus] = []
    listener.create_subscription(JointState, topics.JOINT_COMMANDS, goals.append, 10)
    listener.create_subscription(BridgeStatus, topics.BRIDGE_STATUS, status.append, 10)
    gait: list[GaitStatus] = []
    listener.create_subscription(GaitStatus, topics.GAIT_STATUS, gait.append, 10)
    command = listener.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    execute = ActionClient(listener, Execute, topics.EXECUTE)
    try:
        assert out.wait_for(r"\[up *\] running: "), out.text()
        for name, pid in up_children(proc.pid).items():
            environ = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
            assert f"MORPHOARMS_EXECUTOR={executor}".encode() in environ, name
        with spinning(ros_context, listener) as spinner:
            assert wait_for(lambda: command.get_subscription_count() > 0, timeout=60)
            assert wait_for(lambda: bool(status), timeout=60), out.text()
            sent = status[-1].frames_sent
            moving = len(goals)
            command.publish(GestureCommand(hand=GestureCommand.RIGHT, command="step_forward"))
            assert wait_for(lambda: len(goals) > moving + 10, timeout=60), out.text()
            assert wait_for(lambda: status[-1].frames_sent > sent + 10, timeout=60), out.text()
            # an action's execute callback awaits the primitive's end: that resumes too
            assert wait_for(lambda: gait and not gait[-1].busy and gait[-1].last_command == "step_forward",
                            timeout=120), out.text()
            # a goal sent before the client has discovered the server is lost (the CI run
            # beside two hogs saw it): wait for the server as wait_for_server would
            assert wait_for(execute.server_is_ready, timeout=60), out.text()
            goal = on_spin_thread(spinner, execute.send_goal_async,
                                  Execute.Goal(command="step_left"))
            assert wait_for(goal.done, timeout=60), out.text()
            result = on_spin_thread(spinner, goal.result().get_result_async)
            assert wait_for(result.done, timeout=120), out.text()
            assert result.result().result.accepted and result.result().result.finished
    finally:
        listener.destroy_node()
        stop(proc)
    assert proc.returncode == 0, out.text()
