"""The supervisor behind ``morphoarms up`` with plain processes (no ROS): readiness, a start
failure in one sentence, restarts with doubling backoff up to the limit, ordered stop."""
from __future__ import annotations

import io
import sys
import threading

from morphoarms_ros.bringup.supervisor import Policy, Supervisor
from morphoarms_ros.bringup.table import Launch

FAST = Policy(start_timeout=60.0, max_restarts=2, backoff_min=0.01, backoff_max=0.02, stop_timeout=10.0)


def _python(name: str, code: str) -> Launch:
    return Launch(name, "morphoarms", sys.executable, arguments=("-c", code))


def _ready_when(tmp_path):
    """A process is ready once it has created the file named after it."""
    return lambda launch: (tmp_path / launch.name).exists()


# Takes SIGINT (exits 0 on it), then creates its marker file and prints a line, then
# waits. The handler comes first: ready must mean ready to be stopped (on a loaded machine
# the supervisor's SIGINT once came between the marker and the handler).
SERVE = ("import pathlib, signal, sys, time; signal.signal(signal.SIGINT, lambda *a: sys.exit(0))\n"
         "pathlib.Path(sys.argv[1]).touch(); print('serving', flush=True)\n"
         "while True: time.sleep(0.05)")


def _serving(name, tmp_path) -> Launch:
    return Launch(name, "morphoarms", sys.executable, arguments=("-c", SERVE, str(tmp_path / name)))


def test_a_process_that_cannot_start_ends_the_run_with_its_error(tmp_path):
    out = io.StringIO()
    supervisor = Supervisor([_serving("first", tmp_path),
                             _python("second", "import sys; print('error: the port is taken', file=sys.stderr); sys.exit(1)"),
                             _serving("third", tmp_path)],
                            _ready_when(tmp_path), policy=FAST, out=out)
    assert supervisor.run(threading.Event()) == 1
    text = out.getvalue()
    assert text.strip().splitlines()[-1].endswith("error: second could not start: the port is taken")
    assert "[first ] serving" in text and "third" not in text.replace("[third", "")
    assert "stopping first" in text


def test_a_process_that_keeps_dying_is_restarted_with_backoff_then_given_up(tmp_path):
    out = io.StringIO()
    # Ready at once, then dies a moment later, every time.
    dying = Launch("dying", "morphoarms", sys.executable, arguments=(
        "-c", "import pathlib, sys, time; pathlib.Path(sys.argv[1]).touch(); time.sleep(0.2); "
              "print('error: lost the device', flush=True); sys.exit(3)", str(tmp_path / "dying")))
    supervisor = Supervisor([_serving("steady", tmp_path), dying], _ready_when(tmp_path),
                            policy=FAST, out=out)
    assert supervisor.run(threading.Event()) == 1
    text = out.getvalue()
    assert ("dying exited with code 3 (lost the device); restarting in 0.0 s "
            "(restart 1 of 2 within 60 s)") in text
    assert "(restart 2 of 2 within 60 s)" in text
    assert text.strip().splitlines()[-1].endswith(
        "error: dying died 3 times within 60 s (last: lost the device); giving up")
    assert "stopping steady" in text  # what still ran was stopped


def _dead_child(supervisor, code: str):
    """The supervisor's only child, run once to its end (``code`` decides how it ends)."""
    import subprocess

    child = supervisor.children[0]
    child.proc = subprocess.Popen([sys.executable, "-c", code])
    child.proc.wait()
    return child


def test_the_restart_budget_is_a_window_not_a_lifetime():
    import pytest

    from morphoarms_ros.bringup.supervisor import StartError

    policy = Policy(max_restarts=2, restart_window=60.0, backoff_min=0.01, backoff_max=0.02)
    # Deaths 70 s apart: each finds the window empty, however many there are.
    supervisor = Supervisor([_python("flaky", "")], lambda launch: True, policy=policy, out=io.StringIO())
    for i in range(10):
        supervisor._on_death(_dead_child(supervisor, "import sys; sys.exit(2)"), now=70.0 * i)
    assert supervisor.children[0].restarts == 10
    # Three deaths within 60 s: the third is one too many.
    supervisor = Supervisor([_python("flaky", "")], lambda launch: True, policy=policy, out=io.StringIO())
    supervisor._on_death(_dead_child(supervisor, "import sys; sys.exit(2)"), now=0.0)
    supervisor._on_death(_dead_child(supervisor, "import sys; sys.exit(2)"), now=30.0)
    with pytest.raises(StartError, match="died 3 times within 60 s"):
        supervisor._on_death(_dead_child(supervisor, "import sys; sys.exit(2)"), now=59.0)


def test_a_killed_process_is_reported_by_its_signal():
    out = io.StringIO()
    supervisor = Supervisor([_python("victim", "")], lambda launch: True, policy=FAST, out=out)
    child = _dead_child(supervisor, "import os, signal; print('error: an old complaint', flush=True); "
                                    "os.kill(os.getpid(), signal.SIGKILL)")
    supervisor._on_death(child, now=0.0)
    assert "victim was killed by SIGKILL; restarting" in out.getvalue()


def test_a_requested_stop_ends_everything_in_reverse_order(tmp_path):
    out = io.StringIO()
    stop = threading.Event()
    names = ["a", "b", "c"]
    supervisor = Supervisor([_serving(n, tmp_path) for n in names], _ready_when(tmp_path),
                            policy=FAST, out=out)
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("code", supervisor.run(
        stop, on_ready=lambda: (supervisor.say("ready"), stop.set()))))
    thread.start()
    thread.join(timeout=120)
    assert result["code"] == 0
    text = out.getvalue()
    assert [line.split("stopping ")[1] for line in text.splitlines() if "stopping " in line] == ["c", "b", "a"]
    assert text.strip().endswith("all stopped")
    assert all(not child.running() for child in supervisor.children)


def test_a_process_that_ignores_sigint_is_ended_and_reported(tmp_path):
    out = io.StringIO()
    stubborn = Launch("stubborn", "morphoarms", sys.executable, arguments=(
        "-c", "import pathlib, signal, sys, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
              "pathlib.Path(sys.argv[1]).touch()\nwhile True: time.sleep(0.05)", str(tmp_path / "stubborn")))
    policy = Policy(start_timeout=60.0, max_restarts=0, backoff_min=0.01, backoff_max=0.01, stop_timeout=0.5)
    stop = threading.Event()
    supervisor = Supervisor([stubborn], _ready_when(tmp_path), policy=policy, out=out)
    assert supervisor.run(stop, on_ready=stop.set) == 1
    text = out.getvalue()
    assert "stubborn did not stop on SIGINT" in text
    assert text.strip().endswith("error: stubborn did not stop on SIGINT and had to be ended")


def test_a_child_that_prints_bytes_of_no_utf8_is_relayed_and_never_blocks(tmp_path):
    """A reader that died on a decoding error left the child blocked on a full pipe (64 KB)."""
    out = io.StringIO()
    noisy = Launch("noisy", "morphoarms", sys.executable, arguments=(
        "-c", "import pathlib, signal, sys, time; signal.signal(signal.SIGINT, lambda *a: sys.exit(0))\n"
              "for i in range(2000): sys.stdout.buffer.write(b'frame \\xff\\xfe ' + b'x' * 60 + b'\\n')\n"
              "sys.stdout.flush(); print('after the noise', flush=True); pathlib.Path(sys.argv[1]).touch()\n"
              "while True: time.sleep(0.05)", str(tmp_path / "noisy")))
    stop = threading.Event()
    supervisor = Supervisor([noisy], _ready_when(tmp_path), policy=FAST, out=out)
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("code", supervisor.run(
        stop, on_ready=lambda: stop.set())))
    thread.start()
    thread.join(timeout=120)
    assert result["code"] == 0
    text = out.getvalue()
    assert "after the noise" in text and "frame \ufffd\ufffd" in text
