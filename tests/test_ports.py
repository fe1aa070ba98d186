"""What `up --port`, `doctor --port` and the bridge accept as the serial port, and the lock
that keeps two bridges off one port (issue 21, item 5)."""
from __future__ import annotations

import os
import pty
import subprocess
import sys
import time

import pytest

from firmware_bridge.ports import port_problem
from firmware_bridge.transport import Transport, TransportError
from morphoarms_ros.cli import main as morphoarms


def test_port_problems_are_one_sentence(tmp_path):
    regular = tmp_path / "file"
    regular.write_text("")
    cases = {str(regular): "is a regular file, not a serial device",
             str(tmp_path): "is a folder, not a serial device",
             "bogus://x": "pyserial has no bogus:// handler",
             "": "the serial port is empty",
             str(tmp_path / "absent"): "does not exist",
             "/dev/null": None if os.access("/dev/null", os.W_OK) else "permission"}
    for port, expected in cases.items():
        problem = port_problem(port)
        if expected is None:
            assert problem is None
        else:
            assert expected in problem and "\n" not in problem, (port, problem)
    assert port_problem("loop://") is None and port_problem("socket://127.0.0.1:9") is None


@pytest.mark.parametrize("port", ["FILE", "DIR", "bogus://x", ""])
def test_up_refuses_a_port_that_is_no_serial_port(tmp_path, capsys, port):
    (tmp_path / "FILE").write_text("")
    (tmp_path / "DIR").mkdir()
    value = str(tmp_path / port) if port in ("FILE", "DIR") else port
    started = time.monotonic()
    assert morphoarms(["up", "--port", value]) == 2
    assert time.monotonic() - started < 30             # refused, not retried for ever
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("up: serial_bridge_node cannot start: "), err


@pytest.mark.parametrize("port, expected", [("FILE", "is a regular file"),
                                            ("DIR", "is a folder"),
                                            ("bogus://x", "no bogus:// handler"),
                                            ("", "the serial port is empty")])
def test_doctor_fails_a_port_that_is_no_serial_port(tmp_path, port, expected):
    (tmp_path / "FILE").write_text("")
    (tmp_path / "DIR").mkdir()
    from morphoarms_ros.commands.doctor import check_serial

    value = str(tmp_path / port) if port in ("FILE", "DIR") else port
    check = check_serial(value, explicit=True)
    assert not check.ok and not check.warning and expected in check.detail


def test_a_port_held_by_another_bridge_is_refused_and_says_so():
    master, slave = pty.openpty()
    name = os.ttyname(slave)
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time\n"
         "from firmware_bridge.transport import Transport\n"
         f"t = Transport({name!r}); t.open(); print('open', flush=True)\n"
         "sys.stdin.read()\n"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"     # the event, not a sleep
        second = Transport(name)
        with pytest.raises(TransportError) as caught:
            second.open()
        message = str(caught.value)
        assert f"the serial port {name} is held by pid {holder.pid}" in message
        assert "\n" not in message
        second.dispose()
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
        os.close(master)
        os.close(slave)
    # once it is released, the port opens
    master, slave = pty.openpty()
    with Transport(os.ttyname(slave)) as again:
        again.open()
        assert again.is_open
    os.close(master)
    os.close(slave)


def test_the_bridge_node_refuses_a_port_that_can_never_be_one(tmp_path):
    from helpers import console_script

    regular = tmp_path / "not-a-tty"
    regular.write_text("")
    for port in (str(regular), str(tmp_path), "bogus://x"):
        run = subprocess.run([console_script("serial_bridge_node"), "--ros-args", "-p",
                              f"port:={port}"], capture_output=True, text=True, timeout=120)
        assert run.returncode == 1, run.stdout + run.stderr
        err = [line for line in run.stderr.splitlines() if line.startswith("error:")]
        assert len(err) == 1 and "serial_bridge_node cannot start" in err[0], run.stderr
        assert "Traceback" not in run.stderr
