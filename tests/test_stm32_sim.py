"""The STM32 simulator: firmware answers, servo motion, watchdog, faults, the pty."""
from __future__ import annotations

import os
import time

import pytest

from firmware_bridge import morphogear, ticks
from firmware_bridge.stm32_sim import (ANGLE_LIMIT_ERROR, PtySimulator, SimFaults,
                                       Stm32Sim)
from firmware_bridge.transport import Transport, TransportError


def decode(profile, data):
    return (morphogear.Decoder() if profile == "morphogear" else ticks.Decoder()).feed(data)


def test_morphogear_answers_like_the_firmware():
    sim = Stm32Sim("morphogear")
    sim.receive(morphogear.encode_frame(morphogear.REBOOT), 0.0)
    sim.receive(morphogear.encode_frame(morphogear.TORQUE_ENABLE), 0.0)
    sim.receive(morphogear.encode_frame(morphogear.READ_TORQUES), 0.0)
    out = sim.output(0.0)
    assert out[:10] == bytes.fromhex("ffff0206f7ffff0205f8")
    frames = decode("morphogear", out)
    assert frames[2].cmd == morphogear.READ_TORQUES and len(frames[2].data) == 32
    assert sim.reboots == 1 and sim.torque_on


def test_servos_move_at_their_speed():
    sim = Stm32Sim("ticks")
    sim.receive(ticks.encode_speeds({1: 120}, 0) + ticks.encode_torque(True, 1), 0.0)
    sim.receive(ticks.encode_goal({1: 3000}, 2), 0.0)
    sim.step(0.5)
    # 120 units x 0.114 rpm x 6 deg/s per rpm = 82.08 deg/s -> 41.04 deg in 0.5 s = 467 ticks.
    assert sim.present()[0] == 2048 + 467
    sim.step(2.0)
    assert sim.present()[0] == 3000


def test_no_motion_without_torque():
    sim = Stm32Sim("morphogear")
    sim.receive(morphogear.encode_mx([200] * 12), 0.0)
    sim.step(5.0)
    assert sim.present()[:12] == [180] * 12


def test_ticks_watchdog_holds_then_turns_torque_off():
    sim = Stm32Sim("ticks")
    sim.receive(ticks.encode_watchdog(0.3, 1.0, 0) + ticks.encode_torque(True, 1)
                + ticks.encode_goal({2: 4000}, 2), 0.0)
    sim.step(0.2)
    moving = sim.present()[1]
    assert 2048 < moving < 4000
    sim.step(0.35)
    assert sim.flags & ticks.FLAG_WATCHDOG_HOLD
    held = sim.present()[1]
    sim.step(0.9)
    assert sim.present()[1] == held and sim.torque_on  # holding, not moving on
    sim.step(1.1)
    assert not sim.torque_on and sim.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF
    sim.output(1.1)
    sim.receive(ticks.encode_heartbeat(3), 1.2)
    status = ticks.parse_status(decode("ticks", sim.output(1.2))[0])
    assert status.flags & ticks.FLAG_WATCHDOG_TORQUE_OFF and not status.flags & ticks.FLAG_TORQUE_ON


def test_ticks_refuses_an_out_of_range_goal():
    sim = Stm32Sim("ticks")
    sim.receive(ticks.encode_goal({4: 1500}, 9), 0.0)  # id 4 is an AX-12A: 0..1023
    status = ticks.parse_status(decode("ticks", sim.output(0.0))[0])
    assert status.ack_seq == 9 and status.flags & ticks.FLAG_REJECTED
    assert status.errors[3] == ANGLE_LIMIT_ERROR
    assert sim.goals[3] == 512


def test_faults_delay_drop_silence():
    sim = Stm32Sim("ticks", faults=SimFaults(delay=0.05))
    sim.receive(ticks.encode_heartbeat(0), 0.0)
    assert sim.output(0.04) == b""
    assert len(decode("ticks", sim.output(0.05))) == 1
    sim.faults = SimFaults(drop=1.0)
    sim.receive(ticks.encode_heartbeat(1), 0.1)
    assert sim.output(0.2) == b"" and sim.counts.dropped == 1
    sim.faults = SimFaults(silent=True)
    sim.receive(ticks.encode_heartbeat(2), 0.3)
    assert sim.output(0.4) == b"" and sim.counts.silenced == 1


def test_pty_serves_vanishes_and_comes_back(tmp_path):
    link = str(tmp_path / "ttyMORPHO")
    with PtySimulator(Stm32Sim("morphogear"), link=link) as runner:
        first_device = runner.device
        assert os.path.realpath(link) == first_device
        with Transport(link, timeout=0.2) as transport:
            transport.open()
            transport.write(morphogear.encode_frame(morphogear.TORQUE_ENABLE))
            deadline = time.monotonic() + 2
            data = b""
            while len(data) < 5 and time.monotonic() < deadline:
                data += transport.read()
            assert data == bytes.fromhex("ffff0205f8")
            runner.vanish(0.3)
            assert not os.path.lexists(link)
            with pytest.raises(TransportError):
                for _ in range(10):
                    transport.read()
            assert not transport.is_open  # the port is released on failure
            deadline = time.monotonic() + 3
            while not os.path.lexists(link) and time.monotonic() < deadline:
                time.sleep(0.02)
            transport.open()
            transport.write(morphogear.encode_frame(morphogear.REBOOT))
            data = b""
            deadline = time.monotonic() + 2
            while len(data) < 5 and time.monotonic() < deadline:
                data += transport.read()
            assert data == bytes.fromhex("ffff0206f7")
    assert not os.path.lexists(link)


def test_the_frame_log_has_each_frame_read_with_its_time_and_command(tmp_path, monkeypatch):
    from firmware_bridge.stm32_sim import FRAME_LOG_ENV

    log = tmp_path / "frames.log"
    monkeypatch.setenv(FRAME_LOG_ENV, str(log))
    before = time.monotonic()
    with PtySimulator(Stm32Sim("morphogear"), link=str(tmp_path / "tty")) as runner:
        with Transport(runner.path, timeout=0.2) as transport:
            transport.open()
            transport.write(morphogear.encode_frame(morphogear.TORQUE_ENABLE)
                            + morphogear.encode_frame(morphogear.READ_TORQUES))
            deadline = time.monotonic() + 10
            while runner.sim.counts.received < 2 and time.monotonic() < deadline:
                time.sleep(0.01)
    lines = [line.split() for line in log.read_text().splitlines()]
    assert [int(cmd) for _, cmd in lines] == [morphogear.TORQUE_ENABLE, morphogear.READ_TORQUES]
    assert all(before <= float(t) <= time.monotonic() for t, _ in lines)


def test_the_frame_log_is_never_written_through_a_symlink(tmp_path):
    target = tmp_path / "users_file"
    target.write_text("keep me\n")
    (tmp_path / "log").symlink_to(target)
    with pytest.raises(OSError, match=r"frame log .*log \(\$MORPHOARMS_SIM_FRAME_LOG\) cannot be opened"):
        PtySimulator(Stm32Sim("morphogear"), frame_log=str(tmp_path / "log"))
    with pytest.raises(OSError, match="not a regular file|cannot be opened"):
        PtySimulator(Stm32Sim("morphogear"), frame_log=str(tmp_path))
    assert target.read_text() == "keep me\n"
