"""The station against other web pages and other viewers, in a real browser (Debian's
chromium through Selenium). The station runs here with the real gait node behind its
buttons; the other page is served from a second local origin (another port on
127.0.0.1), which is what any web site the operator visits can be to the browser. Every
wait is for a condition, never a fixed time; the timings are in benchmarks/bench_station.py."""
from __future__ import annotations

import http.server
import socket
import threading

import pytest
from rclpy.parameter import Parameter

from morphoarms_ros.nodes.gait_node import GaitNode
from morphoarms_ros.nodes.operator_station import OperatorStation

from helpers import spinning, wait_for
from test_station_browser import _click, _text, _wait
from up_helpers import station_browser

pytestmark = [pytest.mark.ros, pytest.mark.slow]
TIMEOUT = 120.0

#: The other site: it tries every way a page can press a button on another origin, then
#: says it is done in its title. Each attempt is one that worked on the http.server station.
EVIL_PAGE = """<!doctype html><html><head><title>working</title></head><body>
<iframe id="frame" src="{station}" width="800" height="600"></iframe>
<form id="form" method="POST" action="{station}api/mode" enctype="text/plain" target="sink">
  <input name='{{"mode": "manipulation", "x": "' value='"}}'></form>
<iframe name="sink"></iframe>
<script>
const station = "{station}";
const inner = "POST /api/mode HTTP/1.1\\r\\nHost: {host}\\r\\nContent-Type: application/json\\r\\n" +
              "Content-Length: 26\\r\\n\\r\\n" + JSON.stringify({{mode: "manipulation"}});
const attempts = [
  // a no-cors "simple" request: the browser sends it without asking
  fetch(station + "api/mode", {{method: "POST", mode: "no-cors", headers: {{"Content-Type": "text/plain"}},
                              body: JSON.stringify({{mode: "manipulation"}})}}),
  // the same, with a second request smuggled in its body
  fetch(station + "api/mode", {{method: "POST", mode: "no-cors", headers: {{"Content-Type": "text/plain"}},
                              body: inner}}),
  // application/json needs a CORS preflight, which the station never grants
  fetch(station + "api/mode", {{method: "POST", headers: {{"Content-Type": "application/json"}},
                              body: JSON.stringify({{mode: "manipulation"}})}}),
  // a viewer slot from another site
  new Promise((resolve) => {{ const e = new EventSource(station + "api/events");
                             e.onerror = () => {{ e.close(); resolve(); }}; e.onmessage = () => {{ e.close(); resolve("read"); }}; }}),
];
document.getElementById("form").submit();
Promise.allSettled(attempts).then((results) => {{
  window.results = results.map((r) => r.status + ":" + (r.value && r.value.type ? r.value.type : r.value || r.reason));
  document.title = "done";
}});
</script></body></html>"""


class _OtherSite:
    """A second origin on this machine: a plain HTTP server on another port."""

    def __init__(self, page: str) -> None:
        body = page.encode()

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802
                self.send_response(200)
                self.send_header("Content-Type", "text/html")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def station(ros_context):
    gait = GaitNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=0.1),
                                                               Parameter("max_joint_speed", value=20.0)])
    station = OperatorStation(context=ros_context, parameter_overrides=[Parameter("port", value=0)])
    try:
        with spinning(ros_context, gait, station):
            assert wait_for(lambda: station._set_mode.service_is_ready(), 120)
            assert wait_for(lambda: station.state.gait is not None, 120)
            yield station
    finally:
        station.close()


def test_a_page_from_another_origin_can_neither_press_nor_frame(station):
    url = station.server.url
    other = _OtherSite(EVIL_PAGE.format(station=url, host=url.split("/")[2]))
    browser = station_browser()
    try:
        browser.get(other.url)
        _wait(browser, "document.title === 'done'")
        results = browser.execute_script("return window.results;")
        # The no-cors requests come back opaque (the browser hides the 403), the preflighted
        # one and the viewer fail; none of them did anything.
        assert not any("read" in r for r in results), results
        assert station.server.actions_run == 0
        assert station.state.gait["mode"] == "locomotion"
        assert station.server.refusals.get("cross-site", 0) + station.server.refusals.get("content-type", 0) >= 3
        # The station is not drawn inside the other page's frame.
        browser.switch_to.frame(browser.find_element("id", "frame"))
        assert browser.find_elements("id", "btn-mode") == []
        browser.switch_to.default_content()
        # The station's own page presses the same button.
        browser.get(url)
        _click(browser, "btn-mode")
        _click(browser, "confirm-yes")
        _wait(browser, "document.getElementById('action-result').textContent.startsWith('mode: done')")
        assert station.server.actions_run == 1
    finally:
        browser.quit()
        other.close()


def _viewers(port: int, count: int) -> list[socket.socket]:
    sockets = []
    for _ in range(count):
        sock = socket.create_connection(("127.0.0.1", port), timeout=30)
        sock.sendall(f"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
        sockets.append(sock)
    return sockets


def test_two_hundred_viewers_do_not_lock_out_the_operator(station):
    from morphoarms_ros.station import server

    port = station.server.port
    crowd = _viewers(port, 200)
    browser = station_browser()
    try:
        assert wait_for(lambda: station.server.streams == server.MAX_STREAMS, 120)
        browser.get(station.server.url)
        _wait(browser, "window.station && window.station.events > 0")
        assert _text(browser, "#connection") == "live"
        # A second crowd arrives after the page and pushes it out: it comes back by itself.
        events = browser.execute_script("return window.station.events;")
        crowd += _viewers(port, 200)
        assert wait_for(lambda: station.server.streams_evicted >= 400 - server.MAX_STREAMS, 120)
        for sock in crowd:
            sock.close()
        _wait(browser, f"window.station.events > {events} + 5 && "
                       f"document.getElementById('connection').textContent === 'live'")
        assert browser.execute_script("return window.station.snapshot.gait.mode;") == "locomotion"
    finally:
        for sock in crowd:
            sock.close()
        browser.quit()


def test_half_open_connections_leave_the_page_answering(station):
    port = station.server.port
    sockets = []
    browser = station_browser()
    try:
        for _ in range(500):
            sock = socket.create_connection(("127.0.0.1", port), timeout=30)
            sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
            sockets.append(sock)
        browser.get(station.server.url)
        _wait(browser, "window.station && window.station.events > 0")
        _click(browser, "btn-calibrate")
        _wait(browser, "document.getElementById('action-result').textContent.startsWith('calibrate: failed')")
    finally:
        for sock in sockets:
            sock.close()
        browser.quit()
