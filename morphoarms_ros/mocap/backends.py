"""Trackers through libmotioncapture (PyPI ``motioncapture``), run in a worker process.

Why a process and not a thread: ``motioncapture.connect`` holds the GIL while it blocks
(the Vicon and OptiTrack clients wait for their server without a timeout; measured with
motioncapture 1.1), which would freeze the whole node, executor included. So a worker
(``python -m morphoarms_ros.mocap.worker``) connects and loops on ``waitForNextFrame``;
:class:`MotioncaptureLink` starts it, reads its frames in a thread of its own, reports the
connection state, kills a worker that does not connect within ``connect_timeout`` and
retries with exponential backoff. Stopping kills the worker, so nothing can hang.

The worker writes records on a pipe: a 5-byte header (kind, payload length), then:
``S`` started, about to connect (the connect timeout counts from here, not from the
process start, which takes seconds on a loaded machine), ``C`` connected (text), ``E``
error (text), ``F`` a frame (uint16 count, then per body uint8 name length, name,
7 float64: x, y, z in metres, qx, qy, qz, qw).
"""
from __future__ import annotations

import os
import re
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Mapping

from firmware_bridge.params import ParamSpec
from morphoarms_ros.mocap.samples import TrackedObject, TrackerFrame

#: The backends motioncapture 1.1's PyPI wheel really has (found by trying each; see
#: docs/gestures.md), with what each needs. The wheel also knows the names
#: optitrack_closed_source, nokov, fzmotion and motionanalysis only to refuse them
#: ("Unknown motion capture type"): they are not built in.
MOTIONCAPTURE_BACKENDS: dict[str, str] = {
    "mock": "libmotioncapture's mock: fixed rigid bodies (motioncapture.mock_rigid_bodies) "
            "at motioncapture.mock_frequency",
    "vicon": "Vicon DataStream (Nexus, Tracker): motioncapture.hostname is the host running "
             "it, host[:port], port 801 by default",
    "optitrack": "OptiTrack Motive's NatNet stream (open-source client, NatNet 3 or later): "
                 "hostname, command_port (1510); unicast or multicast as Motive says",
    "qualisys": "Qualisys QTM real-time protocol: hostname, qualisys_port (22222)",
    "vrpn": "a VRPN server: hostname host[:port] (3883 by default); bodies are VRPN tracker names",
}
NOT_IN_WHEEL = ("optitrack_closed_source", "nokov", "fzmotion", "motionanalysis")

MOTIONCAPTURE_PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("motioncapture.hostname", "127.0.0.1", "Host of the tracker software "
              "(vicon, optitrack, qualisys, vrpn); vicon and vrpn take host:port."),
    ParamSpec("motioncapture.command_port", 1510, "optitrack: Motive's NatNet command port.",
              (1, 65535)),
    ParamSpec("motioncapture.interface_ip", "0.0.0.0", "optitrack: local interface that joins "
              "Motive's multicast group (when Motive streams multicast)."),
    ParamSpec("motioncapture.qualisys_port", 22222, "qualisys: QTM's base port.", (1, 65535)),
    ParamSpec("motioncapture.mock_rigid_bodies",
              "left_glove(0.3,0.2,1.0,1,0,0,0);right_glove(0.3,-0.2,1.0,1,0,0,0)",
              "mock: name(x,y,z,qw,qx,qy,qz);... in metres, libmotioncapture's format."),
    ParamSpec("motioncapture.mock_frequency", 100, "mock: frames per second.", (1, 1000)),
    ParamSpec("motioncapture.connect_timeout", 5.0, "A backend not connected after this long "
              "(s) is reported and retried.", (0.1, 120.0)),
    ParamSpec("motioncapture.retry_min", 0.5, "First wait before a reconnect (s); doubles on "
              "each failure up to retry_max.", (0.01, 60.0)),
    ParamSpec("motioncapture.retry_max", 10.0, "Longest wait between reconnects (s).",
              (0.01, 600.0)),
)


def check_source(source: str) -> str:
    """``source`` if the relay can read it, else ValueError in one sentence."""
    if source in ("vicon_udp", "json") or source in MOTIONCAPTURE_BACKENDS:
        return source
    known = ", ".join(("vicon_udp", "json") + tuple(MOTIONCAPTURE_BACKENDS))
    if source in NOT_IN_WHEEL:
        raise ValueError(f"source {source!r} is not built into the motioncapture wheel from "
                         f"PyPI; the relay reads {known}")
    raise ValueError(f"source must be one of {known}, not {source!r}")


def check_motioncapture_installed(source: str) -> None:
    """ValueError in one sentence when a motioncapture source lacks its package."""
    import importlib.util

    if importlib.util.find_spec("motioncapture") is None:
        raise ValueError(f"source {source!r} needs the motioncapture package "
                         f"(pip install motioncapture==1.1; make setup installs it)")


def backend_options(source: str, params: Mapping[str, object]) -> dict[str, str]:
    """The ``motioncapture.connect`` configuration for ``source`` from the relay's flat
    parameters (libmotioncapture takes every value as a string)."""
    p = {spec.name: spec.default for spec in MOTIONCAPTURE_PARAMETERS}
    p.update({k: v for k, v in params.items() if k.startswith("motioncapture.")})
    if source == "mock":
        check_mock_bodies(str(p["motioncapture.mock_rigid_bodies"]))
        return {"rigid_bodies": str(p["motioncapture.mock_rigid_bodies"]),
                "frequency": str(int(p["motioncapture.mock_frequency"]))}  # type: ignore[call-overload]
    hostname = str(p["motioncapture.hostname"]).strip()
    if not hostname or any(c.isspace() for c in hostname):
        raise ValueError(f"motioncapture.hostname must be a host name or address, not {hostname!r}")
    options = {"hostname": hostname}
    if source == "optitrack":
        options.update(interface_ip=str(p["motioncapture.interface_ip"]),
                       port_command=str(int(p["motioncapture.command_port"])))  # type: ignore[call-overload]
    elif source == "qualisys":
        options["port"] = str(int(p["motioncapture.qualisys_port"]))  # type: ignore[call-overload]
    return options


_NUMBER = r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*"
_MOCK_BODY = re.compile(r"[^();,]+\(" + ",".join([_NUMBER] * 7) + r"\)")


def check_mock_bodies(text: str) -> None:
    """ValueError unless ``text`` is ``name(x,y,z,qw,qx,qy,qz);...`` (libmotioncapture's mock
    silently stops at the first entry it cannot read)."""
    entries = [entry for entry in text.split(";") if entry.strip()]
    bad = [entry for entry in entries if not _MOCK_BODY.fullmatch(entry.strip())]
    if not entries or bad:
        raise ValueError(f"motioncapture.mock_rigid_bodies: expected name(x,y,z,qw,qx,qy,qz);... "
                         f"(metres), not {bad[0] if bad else text!r}")


# ------------------------------------------------------------------- worker records

_RECORD = struct.Struct("<cI")
_WORKER_START_TIMEOUT = 60.0
_COUNT = struct.Struct("<H")
_POSE = struct.Struct("<7d")


def encode_record(kind: bytes, payload: bytes) -> bytes:
    return _RECORD.pack(kind, len(payload)) + payload


def encode_frame(bodies: Mapping[str, tuple]) -> bytes:
    """{name: (x, y, z, qx, qy, qz, qw)} -> an ``F`` record."""
    parts = [_COUNT.pack(len(bodies))]
    for name, pose in bodies.items():
        raw = name.encode("utf-8")[:255]
        parts.append(bytes([len(raw)]) + raw + _POSE.pack(*pose))
    return encode_record(b"F", b"".join(parts))


def decode_frame(payload: bytes) -> TrackerFrame:
    """An ``F`` payload -> TrackerFrame (metres; a zero quaternion is an occluded body)."""
    (count,), offset, objects = _COUNT.unpack_from(payload), _COUNT.size, []
    for _ in range(count):
        length = payload[offset]
        name = payload[offset + 1:offset + 1 + length].decode("utf-8", "replace")
        offset += 1 + length
        x, y, z, qx, qy, qz, qw = _POSE.unpack_from(payload, offset)
        offset += _POSE.size
        occluded = qx == qy == qz == qw == 0.0
        objects.append(TrackedObject(name, (x, y, z), None if occluded else (qx, qy, qz, qw),
                                     occluded=occluded))
    return TrackerFrame(frame_number=None, objects=tuple(objects))


class RecordReader:
    """Splits a byte stream into (kind, payload) records."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[tuple[bytes, bytes]]:
        self._buffer += data
        records = []
        while len(self._buffer) >= _RECORD.size:
            kind, length = _RECORD.unpack_from(self._buffer)
            end = _RECORD.size + length
            if len(self._buffer) < end:
                break
            records.append((kind, bytes(self._buffer[_RECORD.size:end])))
            del self._buffer[:end]
        return records


# ---------------------------------------------------------------------- the link

@dataclass(frozen=True)
class LinkState:
    """What the link is doing, for diagnostics: ``connected``; ``message`` one line (why
    not connected, or from where); ``attempts`` connects tried; ``connects`` succeeded."""
    connected: bool
    message: str
    attempts: int = 0
    connects: int = 0


class MotioncaptureLink:
    """Runs a motioncapture backend in a worker process and hands each frame to
    ``on_frame(frame)`` from a thread of its own; ``on_state(LinkState)`` on each change.

    ``start()`` returns at once; ``stop()`` kills the worker and joins the thread, within
    about a second whatever the backend is doing."""

    def __init__(self, source: str, options: Mapping[str, str],
                 on_frame: Callable[[TrackerFrame], None],
                 on_state: Callable[[LinkState], None] = lambda state: None,
                 connect_timeout: float = 5.0, retry_min: float = 0.5, retry_max: float = 10.0,
                 python: str = sys.executable) -> None:
        if source not in MOTIONCAPTURE_BACKENDS:
            check_source(source)
            raise ValueError(f"{source!r} is not a motioncapture backend")
        self.source = source
        self.options = dict(options)
        self._on_frame = on_frame
        self._on_state = on_state
        self._connect_timeout = connect_timeout
        self._retry = (retry_min, max(retry_min, retry_max))
        self._python = python
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._worker: subprocess.Popen | None = None
        self._thread: threading.Thread | None = None
        self._state = LinkState(False, f"{source}: not started")
        self.frames = 0
        #: unexpected exceptions of the reading thread (each ends that worker; it restarts)
        self.faults = 0

    @property
    def state(self) -> LinkState:
        with self._lock:
            return self._state

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name=f"mocap_{self.source}", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 2.0) -> None:
        """Kill the worker and join the thread (idempotent)."""
        self._stop.set()
        with self._lock:
            worker = self._worker
        if worker is not None and worker.poll() is None:
            _kill_group(worker)  # the reading thread sees the end and cleans up
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=timeout)

    def _set_state(self, connected: bool, message: str, attempts: int, connects: int) -> None:
        state = LinkState(connected, message, attempts, connects)
        with self._lock:
            changed = (state.connected, state.message) != (self._state.connected, self._state.message)
            self._state = state
        if changed:
            self._on_state(state)

    def _run(self) -> None:
        attempts = connects = 0
        wait = self._retry[0]
        target = self.options.get("hostname", "")
        where = f"{self.source}" + (f" at {target}" if target else "")
        while not self._stop.is_set():
            attempts += 1
            try:
                connected, reason = self._session(where, attempts, connects)
            except Exception as exc:  # noqa: BLE001 - the link thread must outlive any bug
                self.faults += 1
                self._kill()
                connected, reason = False, f"unexpected error {type(exc).__name__}: {exc}"
            if self._stop.is_set():
                break
            if connected:
                connects += 1
                wait = self._retry[0]
            self._set_state(False, f"{where}: {reason}; retrying in {wait:.1f} s", attempts, connects)
            if self._stop.wait(wait):
                break
            wait = min(wait * 2, self._retry[1])
        self._kill()

    def _session(self, where: str, attempts: int, connects: int) -> tuple[bool, str]:
        """One worker's life: (did it connect, why it ended)."""
        try:
            worker = self._spawn()
        except OSError as exc:
            return False, f"cannot start the worker: {exc}"
        reader = RecordReader()
        stderr_tail: list[str] = []
        connected = False
        # Until the worker says it is connecting, only a generous start-up limit applies.
        deadline = time.monotonic() + max(self._connect_timeout, _WORKER_START_TIMEOUT)
        limit = f"the worker did not start within {_WORKER_START_TIMEOUT:g} s"
        streams = [worker.stdout, worker.stderr]
        try:
            while not self._stop.is_set():
                timeout = 0.2 if connected else max(0.0, min(0.2, deadline - time.monotonic()))
                if not connected and time.monotonic() >= deadline:
                    return False, limit
                try:
                    ready, _, _ = select.select(streams, [], [], timeout)
                except (ValueError, OSError):
                    return connected, "stopped"
                for stream in ready:
                    data = os.read(stream.fileno(), 65536)
                    if not data:
                        streams.remove(stream)
                        if stream is worker.stdout:
                            worker.wait(timeout=1.0)
                            detail = stderr_tail[-1] if stderr_tail else f"exit code {worker.returncode}"
                            return connected, f"worker ended ({detail})"
                        continue
                    if stream is worker.stderr:
                        stderr_tail = (stderr_tail + data.decode("utf-8", "replace").splitlines())[-5:]
                        continue
                    for kind, payload in reader.feed(data):
                        if kind == b"F":
                            self.frames += 1
                            self._on_frame(decode_frame(payload))
                        elif kind == b"S":
                            deadline = time.monotonic() + self._connect_timeout
                            limit = f"not connected within {self._connect_timeout:g} s"
                        elif kind == b"C":
                            connected = True
                            self._set_state(True, f"{where}: connected", attempts, connects + 1)
                        elif kind == b"E":
                            return connected, payload.decode("utf-8", "replace")
            return connected, "stopped"
        finally:
            self._kill()

    def _spawn(self) -> subprocess.Popen:
        args = [self._python, "-m", "morphoarms_ros.mocap.worker", self.source]
        args += [f"{key}={value}" for key, value in self.options.items()]
        worker = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, start_new_session=True)
        with self._lock:
            self._worker = worker
        if self._stop.is_set():
            self._kill()
        return worker

    def _kill(self) -> None:
        with self._lock:
            worker, self._worker = self._worker, None
        if worker is None:
            return
        if worker.poll() is None:
            _kill_group(worker)
        try:
            worker.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            pass
        for stream in (worker.stdin, worker.stdout, worker.stderr):
            if stream is not None:
                try:
                    stream.close()
                except OSError:
                    pass


def _kill_group(worker: subprocess.Popen) -> None:
    try:
        os.killpg(worker.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
