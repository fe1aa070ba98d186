"""Runs a plan's processes: prefixed logs, readiness, restarts with backoff, ordered stop.

ROS-free: whether a process is ready is a callback (``up`` asks the ROS graph for nodes
and checks the simulator's pty link), so the supervision logic is the same whatever runs.
Children get a process group of their own, so a Ctrl-C in the terminal reaches only this
supervisor, which then stops them one by one in reverse start order.
"""
from __future__ import annotations

import collections
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence, TextIO

from morphoarms_ros.bringup.table import Launch


@dataclass(frozen=True)
class Policy:
    start_timeout: float = 60.0    # a loaded 2-core machine starts a node in 0.5 to 5 s
    #: A node may die this many times within ``restart_window`` seconds and be restarted;
    #: one more death in the window ends the run (a long run's crashes do not add up).
    max_restarts: int = 5
    restart_window: float = 60.0
    backoff_min: float = 0.5
    backoff_max: float = 8.0
    stop_timeout: float = 10.0


class StartError(RuntimeError):
    """A process could not start; the message is one sentence naming it."""


@dataclass
class Child:
    launch: Launch
    proc: subprocess.Popen | None = None
    recent: collections.deque = field(default_factory=lambda: collections.deque(maxlen=40))
    restarts: int = 0
    #: When it died, within the restart window.
    deaths: collections.deque = field(default_factory=collections.deque)
    restart_at: float | None = None
    ready: bool = False
    reader: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self.launch.name

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None


def error_sentence(lines: Sequence[str], returncode: int | None) -> str:
    """The one line that says why a process ended: the signal that killed it, else its last
    ``error:`` line, else its last line that names an error, else its exit code."""
    if returncode is not None and returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"killed by {name}"
    text = [line.strip() for line in lines if line.strip()]
    for line in reversed(text):
        if line.lower().startswith("error:"):
            return line[6:].strip()
    for line in reversed(text):
        if "error" in line.lower() or "exception" in line.lower():
            return line
    return f"it exited with code {returncode}" + (f" after printing {text[-1]!r}" if text else "")


def _die_with_parent() -> None:
    """In the child: get SIGTERM when the supervisor itself dies (Linux), so a killed ``up``
    leaves no nodes behind."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


class Supervisor:
    def __init__(self, launches: Sequence[Launch], is_ready: Callable[[Launch], bool],
                 bin_dir: Path | None = None, policy: Policy = Policy(),
                 env: dict[str, str] | None = None, out: TextIO | None = None,
                 before_start: Callable[[Launch], None] | None = None) -> None:
        self.children = [Child(launch) for launch in launches]
        self._is_ready = is_ready
        self._bin_dir = bin_dir
        self.policy = policy
        self._env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1",
                         RCUTILS_COLORIZED_OUTPUT="0")
        self._out = out or sys.stdout
        self._print_lock = threading.Lock()
        self._width = max((len(c.name) for c in self.children), default=4)
        self._before_start = before_start

    # -- output -------------------------------------------------------------------
    def say(self, line: str, name: str = "up") -> None:
        with self._print_lock:
            if self._out is None:
                return
            try:
                self._out.write(f"[{name.ljust(self._width)}] {line}\n")
                self._out.flush()
            except (OSError, ValueError):
                # The terminal went away (a hang-up): the ordered stop goes on without it.
                self._out = None

    def _read(self, child: Child, stream) -> None:
        # Bytes that are no UTF-8 arrive replaced (errors="replace" in _spawn): a decoding
        # error here would end the reader, and the child would then block on a full pipe.
        for line in stream:
            line = line.rstrip("\n")
            child.recent.append(line)
            self.say(line, child.name)
        stream.close()

    # -- processes ----------------------------------------------------------------
    def _spawn(self, child: Child) -> None:
        if self._before_start:
            self._before_start(child.launch)
        child.recent.clear()
        child.ready = False
        try:
            child.proc = subprocess.Popen(
                child.launch.argv(self._bin_dir), env=self._env, stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace",
                bufsize=1,
                start_new_session=True, preexec_fn=_die_with_parent)
        except OSError as exc:
            raise StartError(f"{child.name} could not start: {exc}") from None
        child.reader = threading.Thread(target=self._read, args=(child, child.proc.stdout),
                                        daemon=True, name=f"log-{child.name}")
        child.reader.start()

    def _why_ended(self, child: Child) -> str:
        if child.reader is not None:
            child.reader.join(timeout=2.0)  # the last lines of a process that just ended
        return error_sentence(list(child.recent), child.proc.returncode if child.proc else None)

    def _wait_ready(self, child: Child, stop: threading.Event) -> bool:
        deadline = time.monotonic() + self.policy.start_timeout
        while not stop.is_set():
            if child.proc.poll() is not None:
                raise StartError(f"{child.name} could not start: {self._why_ended(child)}")
            if self._is_ready(child.launch):
                child.ready = True
                return True
            if time.monotonic() > deadline:
                raise StartError(f"{child.name} did not come up within "
                                 f"{self.policy.start_timeout:.0f} s")
            stop.wait(0.05)
        return False

    def _on_death(self, child: Child, now: float) -> None:
        code = child.proc.returncode
        why = self._why_ended(child)
        window = self.policy.restart_window
        while child.deaths and now - child.deaths[0] > window:
            child.deaths.popleft()
        child.deaths.append(now)
        if len(child.deaths) > self.policy.max_restarts:
            raise StartError(f"{child.name} died {len(child.deaths)} times within {window:g} s "
                             f"(last: {why}); giving up")
        child.restarts += 1
        recent = len(child.deaths)
        delay = min(self.policy.backoff_max, self.policy.backoff_min * 2 ** (recent - 1))
        how = f"was {why}" if code is not None and code < 0 else f"exited with code {code} ({why})"
        self.say(f"{child.name} {how}; restarting in {delay:.1f} s "
                 f"(restart {recent} of {self.policy.max_restarts} within {window:g} s)")
        child.proc = None
        child.restart_at = now + delay

    def _stop_one(self, child: Child) -> bool:
        """SIGINT, then SIGTERM, then SIGKILL; True when it ended on the first request."""
        proc = child.proc
        if proc is None or proc.poll() is not None:
            return True
        self.say(f"stopping {child.name}")
        for sig, wait in ((signal.SIGINT, self.policy.stop_timeout), (signal.SIGTERM, 3.0),
                          (signal.SIGKILL, 3.0)):
            try:
                proc.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=wait)
                break
            except subprocess.TimeoutExpired:
                self.say(f"{child.name} did not stop on {signal.Signals(sig).name}")
        if child.reader is not None:
            child.reader.join(timeout=2.0)
        return sig == signal.SIGINT

    def stop_all(self) -> list[str]:
        """Stop every child in reverse start order; returns the names that had to be forced."""
        forced = []
        for child in reversed(self.children):
            if not self._stop_one(child):
                forced.append(child.name)
        return forced

    # -- the run ------------------------------------------------------------------
    def run(self, stop: threading.Event, on_ready: Callable[[], None] | None = None) -> int:
        """Start everything in order, supervise until ``stop`` is set, stop in reverse.
        Returns 0 after a requested stop, 1 when something could not start or kept dying."""
        failure = None
        try:
            for child in self.children:
                if stop.is_set():
                    break
                self._spawn(child)
                if not self._wait_ready(child, stop):
                    break
                self.say(f"{child.name} is up")
            if not stop.is_set():
                if on_ready:
                    on_ready()
                self._supervise(stop)
        except StartError as exc:
            failure = str(exc)
        finally:
            forced = self.stop_all()
        if failure:
            self.say(f"error: {failure}")
            return 1
        if forced:
            self.say(f"error: {', '.join(forced)} did not stop on SIGINT and had to be ended")
            return 1
        self.say("all stopped")
        return 0

    def _supervise(self, stop: threading.Event) -> None:
        while not stop.wait(0.1):
            now = time.monotonic()
            for child in self.children:
                if child.restart_at is not None:
                    if now >= child.restart_at:
                        child.restart_at = None
                        self._spawn(child)
                        self.say(f"{child.name} restarted")
                elif child.proc is not None and child.proc.poll() is not None:
                    self._on_death(child, now)
                elif not child.ready and self._is_ready(child.launch):
                    child.ready = True
                    self.say(f"{child.name} is up again")
