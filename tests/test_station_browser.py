"""The station in a real browser (Debian's chromium through Selenium) while
``morphoarms up --sim --station`` runs and a scripted operator (``morphoarms mocap-sim``)
moves its hands: the page shows the right joystick crossing its threshold, a command
refused as busy, the mode change after switch_mode, the 3D robot at /joint_states within
1 degree, and buttons that answer (with a confirmation for the one that moves). Every
wait is for a condition on the page, with a generous timeout; the screenshot is kept in
out/test-artifacts/."""
from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import threading

import pytest
import rclpy
from sensor_msgs.msg import JointState

from morphoarms_ros import topics
from morphoarms_ros.gait import GaitConfig
from morphoarms_ros.hand_scripts import gesture_trajectory, save_trajectory
from morphoarms_ros.station.robot_model import forward_positions

from helpers import REPO, VENV_BIN
from up_helpers import Output, free_ports_config, station_browser

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ARTIFACTS = REPO / "out" / "test-artifacts"
#: How long the step runs (the default gait's), so that switch_mode comes after it.
STEP_S = GaitConfig.from_files()["duration.step"]
TIMEOUT = 120.0  # per condition: a loaded 2-core machine starts six processes slowly
TIME_SCALE = 0.5


def _wait(browser, script: str, timeout: float = TIMEOUT):
    """Wait until ``script`` (a JavaScript expression) is truthy on the page; its value. A
    probe that a starved renderer answers too late is asked again, within ``timeout``."""
    from selenium.common.exceptions import TimeoutException
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(browser, timeout, poll_frequency=0.05,
                         ignored_exceptions=(TimeoutException,)).until(
        lambda b: b.execute_script(f"return {script};"), message=f"page never showed: {script}")


def _click(browser, element_id: str) -> None:
    """Click a button once the page has enabled and shown it (the page enables its buttons
    as the state arrives, so a click straight after a load may land on a disabled one)."""
    _wait(browser, f"(e => e && !e.disabled && e.getClientRects().length > 0)"
                   f"(document.getElementById('{element_id}'))")
    browser.find_element("id", element_id).click()


def _text(browser, selector: str) -> str:
    """The text of an element now (the page redraws its panels, so no element handles)."""
    return browser.execute_script(
        "const e = document.querySelector(arguments[0]); return e ? e.textContent : null;", selector)


class JointRecorder:
    """Keeps /joint_states by stamp, to compare with what the page drew."""

    def __init__(self, context) -> None:
        from helpers import spinning

        self.by_stamp: dict[int, dict[str, float]] = {}
        self._lock = threading.Lock()
        self.node = rclpy.create_node("station_browser_probe", context=context)
        self.node.create_subscription(JointState, topics.JOINT_STATES, self._on, 50)
        self._spin = spinning(context, self.node)
        self._spin.__enter__()

    def _on(self, msg: JointState) -> None:
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        with self._lock:
            self.by_stamp[stamp] = dict(zip(msg.name, msg.position))

    def at(self, stamp_s: float) -> dict[str, float] | None:
        with self._lock:
            for stamp, positions in self.by_stamp.items():
                if abs(stamp * 1e-9 - stamp_s) < 1e-6:
                    return positions
        return None

    def close(self) -> None:
        self._spin.__exit__(None, None, None)


@pytest.fixture(scope="module")
def robot_up(tmp_path_factory):
    """``morphoarms up --sim --station`` on free ports, gait 2x faster; yields (url, relay port)."""
    tmp = tmp_path_factory.mktemp("up")
    folder = free_ports_config(tmp, {"gait.yaml": ("time_scale: 1.0", f"time_scale: {TIME_SCALE}")})
    proc = subprocess.Popen([str(VENV_BIN / "morphoarms"), "up", "--sim", "--station"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp,
                            env=dict(os.environ, PYTHONUNBUFFERED="1", MORPHOARMS_CONFIG_DIR=str(folder)))
    out = Output(proc)
    try:
        assert out.wait_for(r"\[up *\] running: ", TIMEOUT), out.text()
        url = re.search(r"station on (http://\S+/)", out.wait_for(r"station on http://")).group(1)
        relay = int(re.search(r"listening for Vicon on [\d.]+:(\d+)",
                              out.wait_for(r"listening for Vicon on")).group(1))
        yield url, relay, tmp, out, proc
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=TIMEOUT) == 0, out.text()
        assert out.text().strip().endswith("all stopped")
        # Pages that came and went (and 500 probes elsewhere) leave no traceback in the log.
        assert "Traceback" not in out.text() and "BrokenPipe" not in out.text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_the_page_follows_a_scripted_operator(robot_up, ros_context):
    url, relay, tmp, up_output, _ = robot_up
    recorder = JointRecorder(ros_context)
    browser = station_browser()
    operator = None
    try:
        browser.get(url)
        _wait(browser, "window.station && window.station.events > 0")
        assert _text(browser, "#access") == "loopback"
        # The operator: calibrate (1 s at rest), a step, a rotation while it runs (busy), then
        # switch_mode once the step is over; then rest (the recalibration needs fresh samples).
        frames = gesture_trajectory([(2.0, "right", "step_forward"), (2.9, "left", "rotate_left"),
                                     (2.0 + STEP_S + 2.0, "left", "switch_mode")],
                                    duration=4 * TIMEOUT)
        trajectory = tmp / "operator.csv"
        save_trajectory(trajectory, frames)
        operator = subprocess.Popen([str(VENV_BIN / "morphoarms"), "mocap-sim", "--port", str(relay),
                                     "--trajectory", str(trajectory)],
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

        # The moving hand's joystick crosses its threshold circle.
        _wait(browser, "window.station.crossings.right >= 1")
        assert browser.execute_script(
            "return document.getElementById('joystick-right').dataset.crossings;") != "0"
        # The rotation during the step is refused, and the page says why.
        _wait(browser, "document.querySelector('#decisions li.rejected[data-reason=\"busy\"]')")
        assert _text(browser, '#decisions li.rejected[data-reason="busy"]') == "rotate_left: rejected, busy"
        assert "step_forward: accepted" in _text(browser, "#decisions")
        # switch_mode: transition, then manipulation, and the sheet shows manipulation's bindings.
        _wait(browser, "document.getElementById('mode').textContent === 'manipulation'")
        _wait(browser, "document.getElementById('sheet-mode').textContent === 'manipulation'")
        assert "arm_forward" in _text(browser, "#binding-sheet")

        # The 3D robot is drawn at the joint angles of a /joint_states message, within 1 deg,
        # and its link positions are the URDF's forward kinematics.
        def drawn_matches_joint_states():
            rendered = browser.execute_script("return window.station.rendered;")
            published = recorder.at(rendered["stamp"]) if rendered["stamp"] else None
            if not published or len(published) != 16:
                return None
            worst = max(abs(rendered["joints"][name] - value) for name, value in published.items())
            return rendered, worst

        from selenium.common.exceptions import TimeoutException
        from selenium.webdriver.support.ui import WebDriverWait
        rendered, worst = WebDriverWait(browser, TIMEOUT, 0.1,
                                        ignored_exceptions=(TimeoutException,)).until(
            lambda b: drawn_matches_joint_states(), message="the page never drew a /joint_states message")
        assert math.degrees(worst) < 1.0
        model = browser.execute_script("return window.station.model.robot;")
        expected = forward_positions(model, rendered["joints"], tuple(rendered["base"]))
        for link, position in rendered["frames"].items():
            assert position == pytest.approx(list(expected[link]), abs=1e-6), link
        assert _text(browser, "#joints-source").startswith("joints from /joint_states")
        assert _text(browser, "#link-state") == "connected"

        # A threshold changed on the running gesture node: the page redraws its joysticks.
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        client = recorder.node.create_client(SetParameters, "/gesture_node/set_parameters")
        assert client.wait_for_service(timeout_sec=TIMEOUT)
        future = client.call_async(SetParameters.Request(
            parameters=[Parameter("threshold", value=0.12).to_parameter_msg()]))
        _wait(browser, "window.station.model.gestures.threshold === 0.12")
        assert future.result().results[0].successful

        # Buttons: recalibration answers at once; the mode switch asks first.
        _click(browser, "btn-calibrate")
        _wait(browser, "document.getElementById('action-result').textContent.startsWith('calibrate: done')")
        _click(browser, "btn-mode")
        _wait(browser, "!document.getElementById('confirm').hidden")
        assert "Switch to locomotion?" in _text(browser, "#confirm-text")
        _click(browser, "confirm-no")
        _wait(browser, "document.getElementById('action-result').textContent === 'cancelled'")
        assert _text(browser, "#mode") == "manipulation"
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        assert browser.save_screenshot(str(ARTIFACTS / "station.png"))
        _click(browser, "btn-mode")
        _click(browser, "confirm-yes")
        _wait(browser, "document.getElementById('action-result').textContent.startsWith('mode: done')")
        _wait(browser, "document.getElementById('mode').textContent !== 'manipulation'")
    except Exception:
        # Keep what the page showed and what the nodes said, for the one who reads the failure.
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        browser.save_screenshot(str(ARTIFACTS / "station-failure.png"))
        print("\n".join(up_output.lines[-80:]))
        print(browser.execute_script("return JSON.stringify(window.station.snapshot);"))
        raise
    finally:
        if operator is not None and operator.poll() is None:
            operator.kill()
            operator.wait()
        browser.quit()
        recorder.close()
    assert (ARTIFACTS / "station.png").stat().st_size > 10_000


def _on_screen(browser, element_id: str) -> bool:
    """Whether the element is inside the window and is what a click at its centre hits."""
    return browser.execute_script("""
        const e = document.getElementById(arguments[0]), r = e.getBoundingClientRect();
        const inside = r.top >= 0 && r.left >= 0 && r.bottom <= innerHeight && r.right <= innerWidth && r.width > 0;
        return inside && document.elementFromPoint((r.left + r.right) / 2, (r.top + r.bottom) / 2) === e;""",
                                  element_id)


def test_stop_and_the_mode_switch_stay_on_screen_at_1366_by_768(robot_up):
    url = robot_up[0]
    browser = station_browser()
    try:
        browser.set_window_size(1366, 768)
        browser.get(url)
        _wait(browser, "window.station && window.station.events > 0 && window.station.snapshot.gait")
        for scroll in ("0", "document.body.scrollHeight / 2", "document.body.scrollHeight"):
            browser.execute_script(f"window.scrollTo(0, {scroll});")
            for button in ("btn-stop", "btn-mode"):
                assert _on_screen(browser, button), (button, scroll)
        where = browser.execute_script("return document.getElementById('btn-stop').getBoundingClientRect().top;")
        # Panels that grow (twelve decisions, long reasons) do not move the buttons.
        browser.execute_script("""document.getElementById('decisions').innerHTML =
            Array(40).fill('<li>step_forward: rejected, a long reason that wraps over the line</li>').join('');""")
        assert browser.execute_script(
            "return document.getElementById('btn-stop').getBoundingClientRect().top;") == where
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        assert browser.save_screenshot(str(ARTIFACTS / "station-1366x768.png"))
    finally:
        browser.quit()


def test_frozen_nodes_turn_their_panels_stale(robot_up):
    """SIGSTOP freezes a node without ending it (a hang): its panel turns stale, with the
    age, and comes back once the node runs again."""
    from up_helpers import up_children

    url, proc = robot_up[0], robot_up[4]
    children = up_children(proc.pid)
    browser = station_browser()
    try:
        browser.get(url)
        _wait(browser, "window.station && window.station.events > 0")
        for node, panel in (("serial_bridge_node", "link-panel"), ("gesture_node", "hands-panel")):
            _wait(browser, f"document.getElementById('{panel}').dataset.stale === 'false'")
            os.kill(children[node], signal.SIGSTOP)
            try:
                _wait(browser, f"document.getElementById('{panel}').dataset.stale === 'true'")
                age = _text(browser, f"#{panel} .age")
                assert age.startswith("stale: ") and age.endswith(" s ago"), age
                if node == "serial_bridge_node":
                    assert _text(browser, "#link-state").startswith("stale (")
                else:
                    for hand in ("left", "right"):
                        assert _text(browser, f"#hand-{hand}-status").startswith("stale: ")
            finally:
                os.kill(children[node], signal.SIGCONT)
            _wait(browser, f"document.getElementById('{panel}').dataset.stale === 'false'")
        assert _text(browser, "#connection") == "live"  # the station itself never stopped
    finally:
        browser.quit()


def test_without_the_token_the_page_is_view_only(tmp_path):
    """A station that asks for a token: without it the buttons are disabled and a forced
    request is refused; with the printed token they work."""
    proc = subprocess.Popen([str(VENV_BIN / "operator_station"), "--ros-args", "-p", "port:=0",
                             "-p", "require_token:=true"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    out = Output(proc)
    browser = None
    try:
        line = out.wait_for(r"open http://\S+\?token=", TIMEOUT)
        assert line, out.text()
        with_token = re.search(r"(http://\S+)", line).group(1)
        plain = with_token.split("?")[0]
        browser = station_browser()
        browser.get(plain)
        _wait(browser, "window.station && window.station.model")
        assert _text(browser, "#access") == "view-only (no token)"
        assert not browser.find_element("id", "btn-stop").is_enabled()
        assert not browser.find_element("id", "btn-mode").is_enabled()
        answer = browser.execute_script(
            "return fetch('/api/torque', {method: 'POST', headers: {'Content-Type': 'application/json'},"
            " body: JSON.stringify({on: false})}).then(r => r.status);")
        assert answer == 403
        browser.get(with_token)
        _wait(browser, "window.station && window.station.model")
        assert _text(browser, "#access") == "token accepted"
        assert "token" not in browser.current_url  # taken out of the address bar
        _click(browser, "btn-torque-on")
        _click(browser, "confirm-yes")
        # Authorised: the request reaches the service call, whose answer is shown (whether a
        # bridge runs in this domain or not), and is no longer refused as view-only.
        _wait(browser, "/^torque-on: (done|failed): /.test(document.getElementById('action-result').textContent)")
        assert "view-only" not in _text(browser, "#action-result")
    finally:
        if browser is not None:
            browser.quit()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0, out.text()
    assert out.text().count("?token=") == 1  # printed once
