"""The station's web server: the page, its model, a live stream, and the buttons.

Built on aiohttp's low-level server (request parsing, chunked bodies, keep-alive and idle
timeouts), in a thread of its own with its own event loop, so the rclpy executor never
waits for a browser. The page loads ``/`` and ``/static/*`` from this package (nothing
from the internet), reads ``/api/model`` once, then receives :class:`StationState`
snapshots as server-sent events on ``/api/events``. Buttons POST JSON to
``/api/<action>``. What each defence answers is in docs/station.md ("Threat model"):

- every request: the ``Host`` must name this server (DNS rebinding), in every mode;
- every response: ``frame-ancestors 'none'`` and ``X-Frame-Options: DENY`` (clickjacking),
  ``default-src 'self'`` (nothing from elsewhere), ``nosniff``, ``no-store``;
- a POST: ``Sec-Fetch-Site`` same-origin (when the browser sends it), ``Origin`` this
  server (when sent), ``Content-Type: application/json`` (a no-cors or form request cannot
  send it), a body of at most ``MAX_BODY`` bytes read in full (chunked or not) before
  anything runs, a JSON object of the action's shape (else 400), and the token where one
  is required. A refused POST closes its connection, so nothing left unread is parsed as
  a request;
- connections: at most ``MAX_CONNECTIONS`` (the oldest idle one makes way), each closed
  after ``IDLE_TIMEOUT`` without a complete request;
- event streams: at most ``MAX_STREAMS``; a new viewer pushes out the oldest of the
  address that holds the most, so viewers never lock the operator out; a page that is
  pushed out reconnects by itself (``retry:``);
- refusals are counted by cause and logged at most once per ``LOG_EVERY`` s per cause.
"""
from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import json
import socket
import threading
import time
from pathlib import Path
from typing import Callable, Mapping
from urllib.parse import urlsplit

from aiohttp import web

from morphoarms_ros.station.access import TOKEN_HEADER, AccessPolicy, RefusalLog, allowed_hosts
from morphoarms_ros.station.state import StationState, json_safe
from morphoarms_ros.thread_faults import ThreadFaults

STATIC = Path(__file__).with_name("static")
FILES = {"/": ("index.html", "text/html; charset=utf-8"),
         "/static/station.js": ("station.js", "text/javascript; charset=utf-8"),
         "/static/station.css": ("station.css", "text/css; charset=utf-8")}
MAX_BODY = 4096
#: The stream sends at most this often (except at once for a command or a decision, see
#: StationState.urgent), and at least this often when nothing changes (the ages move on).
MIN_EVENT_INTERVAL = 1.0 / 30.0
MAX_EVENT_INTERVAL = 0.5
#: Open event streams at once; a new one pushes out the oldest of the busiest address.
MAX_STREAMS = 32
#: Open connections at once; a new one closes the oldest idle one. Never more than half
#: the process's file descriptors left over (rclpy and DDS hold some), so a low
#: ``ulimit -n`` makes the station close idle connections instead of failing to accept.
MAX_CONNECTIONS = 256
#: A connection that sends no complete request for this long is closed (also between
#: keep-alive requests).
IDLE_TIMEOUT = 10.0
#: A stream whose page does not take an event for this long is closed.
WRITE_TIMEOUT = 10.0
#: What an event stream tells the browser to wait before it reconnects (ms).
RETRY_MS = 1000
LOG_EVERY = 10.0
#: Button presses handled at once (each may wait for a service up to service_timeout).
ACTION_WORKERS = 4
#: Actions never refused as busy, with a thread of their own.
URGENT_ACTIONS = frozenset({"stop"})
HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; style-src 'self'; img-src 'self' data:; "
                               "frame-ancestors 'none'; form-action 'none'; base-uri 'none'",
}


class BadRequest(ValueError):
    """An action's body has the wrong shape: the page gets 400 with this message."""


#: An action takes the request's JSON object and returns (success, message); it raises
#: BadRequest for a body it cannot use.
Action = Callable[[dict], tuple[bool, str]]


def parse_json_object(raw: bytes) -> dict:
    """The body as a JSON object; BadRequest (never RecursionError or TypeError) otherwise."""
    if not raw.strip():
        return {}
    try:
        body = json.loads(raw.decode("utf-8"))
    except RecursionError:
        raise BadRequest("the request is not JSON this station reads: nested too deeply") from None
    except ValueError as exc:  # UnicodeDecodeError is a ValueError
        raise BadRequest(f"the request is not JSON: {str(exc)[:80]}") from None
    if not isinstance(body, dict):
        raise BadRequest("the request must be a JSON object")
    return body


class _Stream:
    def __init__(self, address: str, opened: float) -> None:
        self.address = address
        self.opened = opened
        self.payload: bytes | None = None
        self.ready = asyncio.Event()
        self.evicted = False


class StationServer:
    def __init__(self, state: StationState, model: Callable[[], dict],
                 actions: Mapping[str, Action], policy: AccessPolicy,
                 interface: str = "127.0.0.1", port: int = 8080,
                 log: Callable[[str], None] | None = None,
                 faults: ThreadFaults | None = None) -> None:
        self.state = state
        #: Unexpected exceptions in the request handler, the broadcast and the watcher:
        #: counted (the node's /diagnostics), answered 500 where a request is waiting.
        self.faults = faults or ThreadFaults("operator_station", log)
        self.policy = policy
        self._model = model
        self._actions = dict(actions)
        self._refusals = RefusalLog(log or (lambda line: None), LOG_EVERY)
        self._log = log or (lambda line: None)
        # Binding happens here, so a taken port fails at start with a clear OSError.
        try:
            family = socket.AF_INET6 if ":" in interface else socket.AF_INET
            self._sock = socket.create_server((interface, port), family=family, backlog=128)
        except OSError as exc:
            raise OSError(f"cannot serve the station on {interface}:{port}: "
                          f"{exc.strerror or exc}") from None
        self.interface = interface
        self.port = self._sock.getsockname()[1]
        self._hosts = allowed_hosts(interface, self.port)
        self.connection_limit = connection_limit()
        #: Connections whose request is being answered (the others are idle).
        self._busy: set = set()
        self._streams: list[_Stream] = []
        self.streams_evicted = 0
        self.connections_evicted = 0
        self._pool = concurrent.futures.ThreadPoolExecutor(ACTION_WORKERS, "station-action")
        # Stop has a thread of its own: four presses waiting for slow services never hold it up.
        self._stop_pool = concurrent.futures.ThreadPoolExecutor(1, "station-stop")
        self._actions_running = 0
        #: Actions that ran (whatever their answer): what a refused request must not change.
        self.actions_run = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._watcher: threading.Thread | None = None
        self._closing = threading.Event()
        self._started = threading.Event()
        self._start_error: BaseException | None = None

    # -- what the operator is told ------------------------------------------------------
    @property
    def url(self) -> str:
        return self.urls[0]

    @property
    def urls(self) -> list[str]:
        """Where the page can be opened: for a wildcard bind, this machine's addresses
        (the operator's laptop cannot use 127.0.0.1), loopback last."""
        from morphoarms_ros.station.access import interface_addresses

        if self.interface in ("0.0.0.0", "::", ""):
            names = [a for a in interface_addresses() if a != "127.0.0.1"] + ["127.0.0.1"]
        else:
            names = [self.interface]
        return [f"http://{'[' + n + ']' if ':' in n else n}:{self.port}/" for n in names]

    @property
    def requests_refused(self) -> int:
        return self._refusals.total

    @property
    def refusals(self) -> dict[str, int]:
        return dict(self._refusals.counts)

    @property
    def streams(self) -> int:
        return len(self._streams)

    # -- life ---------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, daemon=True, name="station-http")
        self._thread.start()
        self._started.wait(30)
        if self._start_error is not None:
            raise OSError(f"the station could not start: {self._start_error}")

    def close(self) -> None:
        self._closing.set()
        self.state.wake_all()
        loop = self._loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(loop.stop)
            except RuntimeError:
                pass
        if self._thread is not None:
            self._thread.join(timeout=10)
        if self._watcher is not None:
            self._watcher.join(timeout=5)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._stop_pool.shutdown(wait=False, cancel_futures=True)
        try:
            self._sock.close()
        except OSError:
            pass

    def _run(self) -> None:
        loop = self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        runner = None
        try:
            server = LimitedServer(self, self._handle, loop=loop, keepalive_timeout=IDLE_TIMEOUT,
                                    access_log=None, max_line_size=4096, max_field_size=4096,
                                    max_headers=64, lingering_time=0, handler_cancellation=True)
            runner = web.ServerRunner(server, handle_signals=False, shutdown_timeout=1.0)
            loop.run_until_complete(runner.setup())
            loop.run_until_complete(web.SockSite(runner, self._sock, backlog=128).start())
            self._changed = asyncio.Event()
            self._watcher = threading.Thread(target=self._watch, daemon=True, name="station-watch")
            self._watcher.start()
            broadcast = loop.create_task(self._broadcast())
        except BaseException as exc:  # noqa: BLE001 - reported to start()
            self._start_error = exc
            self._started.set()
            loop.close()
            return
        self._started.set()
        try:
            loop.run_forever()
        finally:
            broadcast.cancel()
            for stream in self._streams:
                stream.evicted = True
                stream.ready.set()
            try:
                loop.run_until_complete(asyncio.wait_for(runner.cleanup(), 5))
            except (asyncio.TimeoutError, Exception):  # noqa: BLE001 - closing anyway
                pass
            loop.close()

    # -- the stream ----------------------------------------------------------------------
    def _watch(self) -> None:
        """Turns the state's thread condition into a wake-up of the event loop."""
        seen = [-1]
        while not self._closing.is_set():
            if self.faults.guard("station watcher", self._watch_once, seen) is False:
                return

    def _watch_once(self, seen: list[int]) -> bool:
        version = self.state.wait_for_change(seen[0], MAX_EVENT_INTERVAL)
        if self._closing.is_set():
            return False
        seen[0] = version
        if not self._streams:
            return True  # nobody watches: the loop need not wake
        try:
            self._loop.call_soon_threadsafe(self._changed.set)
        except RuntimeError:
            return False
        return True

    async def _broadcast(self) -> None:
        """One snapshot per event for every viewer: the latest wins for a slow page."""
        last_sent = 0.0
        urgent_sent = -1
        while True:
            try:
                await asyncio.wait_for(self._changed.wait(), MAX_EVENT_INTERVAL)
            except asyncio.TimeoutError:
                pass
            self._changed.clear()
            pause = last_sent + MIN_EVENT_INTERVAL - time.monotonic()
            if pause > 0 and self.state.urgent == urgent_sent:
                await asyncio.sleep(pause)  # coalesce bursts (joint states at 50 Hz, two hands)
            urgent_sent = self.state.urgent
            if not self._streams:
                continue
            now = time.monotonic()
            if self.faults.guard("station broadcast", self._send_snapshot, now):
                last_sent = now

    def _send_snapshot(self, now: float) -> bool:
        data = json.dumps(json_safe(self.state.snapshot(now)), separators=(",", ":"),
                          allow_nan=False)
        payload = f"data: {data}\n\n".encode()
        for stream in self._streams:
            stream.payload = payload
            stream.ready.set()
        return True

    def _admit(self, address: str) -> _Stream:
        """A new viewer; when full, the oldest viewer of the address with the most makes way."""
        if len(self._streams) >= MAX_STREAMS:
            per_address = collections.Counter(s.address for s in self._streams)
            busiest = max(per_address.values())
            victim = next(s for s in self._streams if per_address[s.address] == busiest)
            victim.evicted = True
            victim.ready.set()
            self._streams.remove(victim)
            self.streams_evicted += 1
        stream = _Stream(address, time.monotonic())
        self._streams.append(stream)
        return stream

    async def _events(self, request):
        # The first event at once: the page must not wait for the next change. Made before
        # the stream opens, so that a failure is the request's (a 500, counted).
        data = json.dumps(json_safe(self.state.snapshot(time.monotonic())),
                          separators=(",", ":"), allow_nan=False)
        stream = self._admit(request.remote or "")
        response = web.StreamResponse(headers={**HEADERS, "Content-Type": "text/event-stream"})
        response.force_close()
        try:
            await response.prepare(request)
            await response.write(f"retry: {RETRY_MS}\ndata: {data}\n\n".encode())
            while not stream.evicted and not self._closing.is_set():
                await stream.ready.wait()
                stream.ready.clear()
                if stream.evicted:
                    break
                payload, stream.payload = stream.payload, None
                if payload is not None:
                    await asyncio.wait_for(response.write(payload), WRITE_TIMEOUT)
        except (ConnectionError, asyncio.TimeoutError, asyncio.CancelledError, RuntimeError):
            pass  # the page went away (or would not read): nothing to report
        finally:
            if stream in self._streams:
                self._streams.remove(stream)
        return response

    # -- requests ------------------------------------------------------------------------
    def _respond(self, status: int, data: dict, close: bool = False):
        response = web.Response(status=status, content_type="application/json",
                                text=json.dumps(json_safe(data), allow_nan=False), headers=HEADERS)
        if close:
            response.force_close()
        return response

    def _refuse(self, request, status: int, cause: str, message: str, close: bool = False):
        self._refusals.refuse(cause, f"refused {request.method} {request.path} from "
                                     f"{request.remote}: {message}", time.monotonic())
        return self._respond(status, {"ok": False, "message": message}, close)

    def host_allowed(self, request) -> bool:
        host = (request.headers.get("Host") or "").lower()
        if host in self._hosts:
            return True
        # A wildcard bind: the address the connection arrived at names this server too.
        sockname = request.transport.get_extra_info("sockname") if request.transport else None
        if sockname and self.interface in ("0.0.0.0", "::", ""):
            address = sockname[0]
            literal = f"[{address}]" if ":" in address else address
            return host == f"{literal}:{self.port}"
        return False

    async def _handle(self, request):
        # A connection being answered is never the one closed to make way for a new one.
        self._busy.add(request.protocol)
        try:
            return await self._answer(request)
        except (asyncio.CancelledError, web.HTTPException):
            raise
        except Exception as exc:  # noqa: BLE001 - one request must not cost the page
            self.faults.record("station request", exc)
            return self._respond(500, {"ok": False, "message": "the station failed on this request "
                                       f"({type(exc).__name__}); it goes on serving"}, close=True)
        finally:
            self._busy.discard(request.protocol)

    async def _answer(self, request):
        if not self.host_allowed(request):
            return self._refuse(request, 403, "host", "unknown Host header", close=True)
        if request.method == "GET" or request.method == "HEAD":
            return await self._get(request)
        if request.method == "POST":
            return await self._post(request)
        return self._refuse(request, 405, "method", f"{request.method} is not served here", close=True)

    async def _get(self, request):
        path = request.path
        if path in FILES:
            name, content_type = FILES[path]
            return web.Response(body=(STATIC / name).read_bytes(), headers={
                **HEADERS, "Content-Type": content_type})
        if path == "/api/model":
            # No "authorized" here: whether a token is right is asked by POST /api/token,
            # which is counted like every refusal.
            model = dict(self._model(), requires_token=self.policy.requires_token,
                         model_version=self.state.model_version)
            return self._respond(200, model)
        if path == "/api/state":
            return self._respond(200, self.state.snapshot(time.monotonic()))
        if path == "/api/events":
            refusal = self._foreign(request)
            if refusal:
                return self._refuse(request, 403, "cross-site", refusal, close=True)
            return await self._events(request)
        return self._respond(404, {"ok": False, "message": f"no such page: {path}"})

    def _foreign(self, request) -> str | None:
        """Why the request comes from another web page, or None."""
        site = request.headers.get("Sec-Fetch-Site")
        if site is not None and site not in ("same-origin", "none"):
            return f"a {site} page may not do this here"
        origin = request.headers.get("Origin")
        if origin is not None:
            parts = urlsplit(origin)
            if parts.scheme != "http" or parts.netloc.lower() != (request.headers.get("Host") or "").lower():
                return f"a page from {origin[:80]} may not press buttons here"
        return None

    async def _post(self, request):
        name = request.path[len("/api/"):] if request.path.startswith("/api/") else ""
        action = self._actions.get(name)
        if action is None and name != "token":
            return self._refuse(request, 404, "unknown", f"no such action: {request.path[:80]}", close=True)
        refusal = self._foreign(request)
        if refusal:
            return self._refuse(request, 403, "cross-site", refusal, close=True)
        if request.content_type != "application/json":
            return self._refuse(request, 415, "content-type", "send application/json", close=True)
        if request.content_length is not None and request.content_length > MAX_BODY:
            return self._refuse(request, 413, "too-large",
                                f"a request body must be at most {MAX_BODY} bytes", close=True)
        try:
            raw = await asyncio.wait_for(_read_body(request.content), IDLE_TIMEOUT)
            if raw is None:
                return self._refuse(request, 413, "too-large",
                                    f"a request body must be at most {MAX_BODY} bytes", close=True)
        except asyncio.TimeoutError:
            return self._refuse(request, 408, "slow-body", "the body did not arrive in time", close=True)
        except Exception as exc:  # noqa: BLE001 - aiohttp's payload errors (bad chunking, ...)
            return self._refuse(request, 400, "bad-body", f"unreadable body: {str(exc)[:80]}", close=True)
        authorized = self.policy.may_call(request.headers.get(TOKEN_HEADER))
        if name == "token":
            if not authorized:
                return self._refuse(request, 403, "token", "the token is not this station's")
            return self._respond(200, {"ok": True, "message": "token accepted"})
        if not authorized:
            return self._refuse(request, 403, "token",
                                "view-only: open the page with the station's token to press buttons")
        try:
            body = parse_json_object(raw)
        except BadRequest as exc:
            return self._refuse(request, 400, "bad-json", str(exc))
        urgent = name in URGENT_ACTIONS
        if self._actions_running >= ACTION_WORKERS and not urgent:
            return self._refuse(request, 503, "busy", "the station is still answering other "
                                                       "presses; try again")
        self._actions_running += 0 if urgent else 1
        self.actions_run += 1
        try:
            pool = self._stop_pool if urgent else self._pool
            ok, message = await asyncio.get_running_loop().run_in_executor(pool, action, body)
        except BadRequest as exc:
            return self._refuse(request, 400, "bad-json", str(exc))
        except Exception as exc:  # noqa: BLE001 - a bug behind a button must not kill the page
            return self._refuse(request, 500, "action-failed", f"{name} failed: {type(exc).__name__}: "
                                                                f"{str(exc)[:120]}")
        finally:
            self._actions_running -= 0 if urgent else 1
        self._log(f"{name}: {'done' if ok else 'failed'}: {message}")
        return self._respond(200 if ok else 409, {"ok": ok, "message": message})


def connection_limit() -> int:
    """MAX_CONNECTIONS, or fewer when the file-descriptor limit is low."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_NOFILE)[0]
    if soft == resource.RLIM_INFINITY:
        return MAX_CONNECTIONS
    return max(8, min(MAX_CONNECTIONS, (soft - 64) // 2))


async def _read_body(content) -> bytes | None:
    """The whole body (chunked or not), or None once it exceeds MAX_BODY."""
    chunks, size = [], 0
    while not content.at_eof():
        chunk = await content.read(MAX_BODY + 1 - size)
        if not chunk:
            break
        chunks.append(chunk)
        size += len(chunk)
        if size > MAX_BODY:
            return None
    return b"".join(chunks)


class LimitedServer(web.Server):
    """aiohttp's server with a bound on open connections: when full, the oldest idle
    connection (no request being answered) is closed to make way."""

    def __init__(self, station: StationServer, handler, **kwargs) -> None:
        super().__init__(handler, **kwargs)
        self._station = station
        self._opened: dict = {}

    def connection_made(self, handler, transport) -> None:
        super().connection_made(handler, transport)
        self._opened[handler] = time.monotonic()
        if len(self._opened) > self._station.connection_limit:
            # The oldest connection not being answered: a half-open one, an idle keep-alive
            # one, or one that has not sent its request yet (dict order is opening order).
            busy = self._station._busy
            victim = next((h for h in self._opened if h is not handler and h not in busy), handler)
            self._station.connections_evicted += 1
            victim.force_close()
            if victim.transport is not None:
                victim.transport.close()

    def connection_lost(self, handler, exc=None) -> None:
        self._opened.pop(handler, None)
        super().connection_lost(handler, exc)
