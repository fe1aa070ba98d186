"""Helpers for tests that run real nodes and processes."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

REPO = Path(__file__).resolve().parent.parent
#: The hang guard (pytest-timeout) of a test whose work itself takes minutes on a loaded
#: 2-core machine: a colcon build, a paper-length physics or lockstep replay. Every other
#: test has pyproject.toml's 300 s. A guard, not a timing goal: such a test waits on its
#: process, and only a hang should reach it.
LONG_WORK_TIMEOUT = 1200

VENV_BIN = Path(sys.executable).parent


#: Every wait_for deadline is multiplied by this (MORPHOARMS_TEST_SLACK, default 3): a
#: deadline only bounds how long an event may take, so a passing test is not slowed, and a
#: loaded machine (load average 10 on two cores) does not turn "later" into "never".
SLACK = max(1.0, float(os.environ.get("MORPHOARMS_TEST_SLACK", "3")))


def wait_for(predicate: Callable[[], bool], timeout: float = 10.0, interval: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` x SLACK seconds pass; returns its
    last value. Tests wait for events with this, never for a fixed time."""
    deadline = time.monotonic() + timeout * SLACK
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())


@contextmanager
def spinning(context, *nodes) -> Iterator[object]:
    """Spin ``nodes`` in a background thread; on exit shut the executor down and join.
    The spinning stops quietly when the block shuts the context down (as Ctrl-C does)."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=context)
    for node in nodes:
        executor.add_node(node)

    def spin() -> None:
        try:
            executor.spin()
        except ExternalShutdownException:
            pass

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        yield executor
    finally:
        executor.shutdown()
        thread.join(timeout=5)
        for node in nodes:
            node.destroy_node()


def on_spin_thread(executor, function: Callable, *args, timeout: float = 10.0, **kwargs):
    """Call ``function(*args, **kwargs)`` on the thread that spins ``executor`` (as
    :func:`spinning` runs it) and return its value.

    rclpy's ActionClient files a goal's or a result's future only after the request has
    gone out (ros2/rclpy#1123). Called from the test's own thread, the spinning thread can
    take the server's answer in between and drop it ("Ignoring unexpected goal response"):
    the future never completes. On the spinning thread nothing else runs in between.
    """
    task = executor.create_task(function, *args, **kwargs)
    if not wait_for(task.done, timeout=timeout):
        raise TimeoutError(f"the executor did not run {function.__name__}")
    return task.result()


def get_json(url: str) -> dict:
    """GET ``url`` and return its JSON body."""
    import json
    import urllib.request

    with urllib.request.urlopen(url, timeout=30) as response:
        return json.load(response)


def post_json(url: str, body: dict, headers: dict | None = None) -> tuple[int, dict]:
    """POST ``body`` as JSON (as the station's page does); (status, JSON answer), refusals too."""
    import json
    import urllib.error
    import urllib.request

    request = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                     headers={"Content-Type": "application/json", **(headers or {})})
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, json.load(response)
    except urllib.error.HTTPError as error:
        return error.code, json.load(error)


@contextmanager
def process(args: list[str], **kwargs) -> Iterator[subprocess.Popen]:
    """Run a process for the block; SIGINT it afterwards, then kill it if it lingers."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", **kwargs.pop("env", {}))
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kwargs)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def console_script(name: str) -> str:
    """Path of one of this project's console scripts in the running venv."""
    return str(VENV_BIN / name)


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that was free a moment ago (for a server a test starts)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def write_garbled_session(folder: Path) -> Path:
    """A 4 s bag with one step_forward, a 0.2 s occlusion of the left hand and one truncated
    message (the 8th): the bad-input session both replay modes must count and report."""
    from morphoarms_ros.hand_scripts import gesture_trajectory
    from morphoarms_ros.session.bags import BagWriter, SessionBag
    from morphoarms_ros.session.scripted import write_hand_bag

    frames = gesture_trajectory([(1.5, "right", "step_forward")], rate=50, duration=4,
                                dropouts=[(2.5, 2.7, "left")])
    clean = write_hand_bag(folder / "clean", frames)
    garbled = folder / "garbled"
    with SessionBag(clean) as bag, BagWriter(garbled) as writer:
        for hand in ("left", "right"):
            writer.add_topic(f"/hand/{hand}/pose", "geometry_msgs/msg/PoseStamped")
        for index, message in enumerate(bag.messages()):
            raw = message.raw[:20] if index == 7 else message.raw  # one truncated message
            writer.write(message.topic, message.log_time_ns, raw)
    return garbled
