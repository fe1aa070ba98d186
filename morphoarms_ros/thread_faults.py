"""Unexpected exceptions in a node's own threads (issue 21, item 1).

A thread that dies while its process lives is the worst failure a node can have: nothing
restarts it and nothing says so. Every thread of every node therefore runs its units of
work (one datagram, one serial turn, one tracker frame) through :meth:`ThreadFaults.guard`:
an exception it did not expect is counted, logged with its traceback (at most once a
second), reported in /diagnostics (:meth:`ThreadFaults.values`, :meth:`ThreadFaults.level`)
and the thread goes on serving. A thread that fails over and over (``limit`` faults in
``window`` seconds: something is broken for good, not one bad input) ends the process
with exit status :data:`FATAL_EXIT`, so that `morphoarms up` (or systemd) restarts it.
Pure: no rclpy (the node passes its logger's ``error``).
"""
from __future__ import annotations

import os
import threading
import time
import traceback
from collections import deque
from typing import Callable, TypeVar

#: The exit status of a node whose thread could not keep serving (EX_SOFTWARE).
FATAL_EXIT = 70

T = TypeVar("T")


class ThreadFaults:
    def __init__(self, node: str, log: Callable[[str], None] | None = None,
                 limit: int = 200, window: float = 10.0,
                 clock: Callable[[], float] = time.monotonic,
                 exit: Callable[[int], None] = os._exit):
        self.node = node
        self._log = log or (lambda text: None)
        self._limit, self._window = limit, window
        self._clock, self._exit = clock, exit
        self._lock = threading.Lock()
        self._recent: deque[float] = deque()
        self._logged_at = -1e9
        self.count = 0
        self.last = ""
        self._reported = 0

    def record(self, where: str, exc: BaseException) -> None:
        """Count an unexpected exception of the thread ``where``; end the process if the
        thread keeps failing."""
        now = self._clock()
        with self._lock:
            self.count += 1
            self.last = f"{where}: {type(exc).__name__}: {exc}"[:300]
            self._recent.append(now)
            while self._recent and now - self._recent[0] > self._window:
                self._recent.popleft()
            fatal = len(self._recent) >= self._limit
            log_now = fatal or now - self._logged_at >= 1.0
            if log_now:
                self._logged_at = now
        if log_now:
            text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            self._log(f"unexpected error in the {where} thread (counted, it goes on serving; "
                      f"{self.count} so far): {self.last}\n{text.rstrip()}")
        if fatal:
            self._log(f"the {where} thread failed {self._limit} times in {self._window:g} s: "
                      f"{self.node} exits with status {FATAL_EXIT} so that it is restarted")
            self._exit(FATAL_EXIT)

    def guard(self, where: str, work: Callable[..., T], *args) -> T | None:
        """``work(*args)``, or None after recording what it raised (never raises, but for
        KeyboardInterrupt and SystemExit)."""
        try:
            return work(*args)
        except Exception as exc:  # noqa: BLE001 - the thread must outlive any one bug
            self.record(where, exc)
            return None

    def values(self) -> dict[str, object]:
        """For the node's /diagnostics: how many so far, and the last one."""
        with self._lock:
            return {"thread_faults": self.count, "last_thread_fault": self.last or "none"}

    def new_since_report(self) -> int:
        """Faults since the last call (a diagnostics period)."""
        with self._lock:
            new, self._reported = self.count - self._reported, self.count
            return new
