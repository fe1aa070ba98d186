"""Shared by the tests of ``morphoarms up`` and the station (and benchmarks/bench_station.py):
running ``up``, reading its lines as they come, a config copy on free ports, a browser."""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import threading
from pathlib import Path

import pytest

from morphoarms_ros.bringup.table import NODES
from morphoarms_ros.config import config_dir

from helpers import VENV_BIN


def start_up(*args, env=None, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([str(VENV_BIN / "morphoarms"), "up", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1", **(env or {})), **kwargs)


def stop(proc: subprocess.Popen, timeout: float = 60) -> None:
    """Ctrl-C a process (``up`` stops its nodes in order on it); kill it after ``timeout``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


class Output:
    """Collects a process's lines in a thread; waits for a line matching a pattern."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc) -> None:
        for line in proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()

    def wait_for(self, pattern: str, timeout: float = 120.0) -> str | None:
        regex = re.compile(pattern)
        with self._changed:
            found = lambda: next((l for l in self.lines if regex.search(l)), None)  # noqa: E731
            self._changed.wait_for(lambda: found() is not None, timeout)
            return found()

    def text(self) -> str:
        self._thread.join(timeout=10)
        return "\n".join(self.lines)


def config_copy(tmp_path: Path, edits: dict[str, tuple[str, str]]) -> Path:
    """config/ copied with text replacements {file: (old, new)} (the repo's stays untouched)."""
    folder = tmp_path / "config"
    shutil.copytree(config_dir(), folder)
    for name, (old, new) in edits.items():
        text = (folder / name).read_text()
        assert old in text, f"{old!r} not in {name}"
        (folder / name).write_text(text.replace(old, new))
    return folder


def free_ports_config(tmp_path: Path, edits: dict | None = None) -> Path:
    """A config copy whose relay and station pick free ports (other runs may hold the defaults)."""
    return config_copy(tmp_path, {"station.yaml": ("port: 8080", "port: 0"),
                                   "mocap.yaml": ("port: 51001", "port: 0"), **(edits or {})})


def up_children(pid: int) -> dict[str, int]:
    """The direct children of ``pid`` by the node name in their command line."""
    found = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
            for entry in NODES:
                if any(part.endswith(entry.executable.encode()) for part in cmdline):
                    found[entry.name] = int(child)
    return found


#: How long one page load or one script may take before WebDriver gives up (a hang guard).
BROWSER_TIMEOUT = 180


def station_browser():
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if not (chromium and driver):
        pytest.fail("chromium and chromium-driver are not installed: run make setup "
                    "(it installs them with apt) or apt-get install chromium chromium-driver")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1500,1000",
                     "--disable-dev-shm-usage", "--no-first-run", "--disable-extensions"):
        options.add_argument(argument)
    browser = webdriver.Chrome(service=Service(driver), options=options)
    # A loaded 2-core machine can starve the renderer for longer than WebDriver's 30 s.
    browser.set_script_timeout(BROWSER_TIMEOUT)
    browser.set_page_load_timeout(BROWSER_TIMEOUT)
    return browser
