"""``morphoarms frames`` and ``morphoarms stm32-sim``; the node's console script stops cleanly."""
from __future__ import annotations

import json
import signal
import time

import pytest

from firmware_bridge import ticks
from firmware_bridge.stm32_sim import PtySimulator, Stm32Sim
from firmware_bridge.joints import stance_pose
from firmware_bridge.transport import Transport
from helpers import console_script, process, wait_for
from morphoarms_ros.cli import main

STANCE_JSON = json.dumps(stance_pose())


def test_encode_morphogear_prints_mx_then_ax(capsys):
    assert main(["frames", "encode", "--profile", "morphogear", "--joints", STANCE_JSON]) == 0
    assert capsys.readouterr().out.split() == [
        "ffff1a01f6009700f000e4009600ce00e4009300f000ee009400f7003f",
        "ffff0a0296009600960096009b"]


def test_encode_ticks(capsys):
    assert main(["frames", "encode", "--profile", "ticks", "--seq", "3", "--joints", STANCE_JSON]) == 0
    assert capsys.readouterr().out.split() == [
        "a55a100322ffff0008ab06550500020008ab06550500020008ab06550500020008ab0655050002aea9"]


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_missing_or_out_of_limit_joint_is_named(capsys, profile):
    goals = stance_pose()
    del goals["right_upper_arm"]
    assert main(["frames", "encode", "--profile", profile, "--joints", json.dumps(goals)]) != 0
    assert "right_upper_arm" in capsys.readouterr().err
    goals = dict(stance_pose(), back_forearm=1.7)
    assert main(["frames", "encode", "--profile", profile, "--joints", json.dumps(goals)]) != 0
    captured = capsys.readouterr()
    assert "back_forearm" in captured.err and captured.out == ""


def test_bad_json_is_an_error(capsys):
    assert main(["frames", "encode", "--profile", "ticks", "--joints", "[1, 2]"]) == 2
    assert main(["frames", "encode", "--profile", "ticks", "--joints", "{nope"]) == 2
    assert main(["frames", "encode", "--profile", "ticks", "--joints", '{"front_shoulder": "x"}']) == 2


def test_decode(capsys):
    assert main(["frames", "decode", "--profile", "morphogear",
                 "ffff1a01f6009700f000e4009600ce00e4009300f000ee009400f7003f"]) == 0
    out = capsys.readouterr().out
    assert "set_mx" in out and "front_upper_arm -30 deg" in out
    assert main(["frames", "decode", "--profile", "ticks", "a55a 1100 00cf b8"]) == 0
    assert "heartbeat seq 0" in capsys.readouterr().out
    assert main(["frames", "decode", "--profile", "ticks", "a55a110000cfb9"]) == 1
    assert "1 checksum errors" in capsys.readouterr().out


def test_stm32_sim_command_serves_a_pty(tmp_path):
    link = str(tmp_path / "ttySIM")
    with process([console_script("morphoarms"), "stm32-sim", "--profile", "ticks",
                  "--link", link]) as proc:
        assert proc.stdout.readline().strip() == link
        with Transport(link, timeout=0.1) as transport:
            transport.open()
            transport.write(ticks.encode_heartbeat(7))
            decoder = ticks.Decoder()
            frames = []
            assert wait_for(lambda: frames.extend(decoder.feed(transport.read())) or frames, 5)
            assert frames[0].cmd == ticks.STATUS and frames[0].seq == 7
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    assert "received 1 frames" in proc.stdout.read()


def read_until(proc, text: str, timeout: float = 20.0) -> list[str]:
    deadline = time.monotonic() + timeout
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if text in line or not line:
            break
    return lines


def test_node_console_script_stops_cleanly_on_ctrl_c(tmp_path):
    args = [console_script("serial_bridge_node"), "--ros-args", "-p",
            f"port:={tmp_path / 'nothing'}"]
    with process(args) as proc:
        lines = read_until(proc, "retrying")
        assert any("cannot open" in line for line in lines), lines
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    assert "Traceback" not in proc.stdout.read()


def test_connected_node_releases_the_port_on_ctrl_c(tmp_path):
    link = str(tmp_path / "ttyMORPHO")
    with PtySimulator(Stm32Sim("ticks"), link=link) as runner:
        args = [console_script("serial_bridge_node"), "--ros-args", "-p", "profile:=ticks",
                "-p", f"port:={link}"]
        with process(args) as proc:
            lines = read_until(proc, "link connected")
            assert any("link connected" in line for line in lines), lines
            assert wait_for(lambda: runner.sim.counts.received >= 4, 5)
            proc.send_signal(signal.SIGINT)
            assert proc.wait(timeout=10) == 0
        output = proc.stdout.read()
        assert "Traceback" not in output, output
        # The port is free again: another client opens it and is answered.
        received = runner.sim.counts.received
        with Transport(link, timeout=0.1) as transport:
            transport.open()
            transport.write(ticks.encode_heartbeat(1))
            assert wait_for(lambda: runner.sim.counts.received > received, 5)
