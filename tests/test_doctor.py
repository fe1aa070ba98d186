"""`morphoarms doctor` passes on a working machine and explains what to fix otherwise."""
from __future__ import annotations

import os
import subprocess

import pytest

from helpers import console_script

pytestmark = pytest.mark.ros


def _doctor(*args, **env):
    return subprocess.run([console_script("morphoarms"), "doctor", *args],
                          env=dict(os.environ, **env), capture_output=True, text=True, timeout=60)


def test_doctor_passes_here():
    result = _doctor("--port", "loop://")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "[  ok] two processes discover each other over DDS" in result.stdout
    assert "FAIL" not in result.stdout
    assert result.stdout.strip().endswith("doctor: all checks passed")


def test_doctor_fails_helpfully_when_discovery_is_off():
    result = _doctor("--timeout", "2", ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")
    assert result.returncode == 1
    lines = result.stdout.splitlines()
    failing = [i for i, line in enumerate(lines) if line.startswith("[FAIL] two processes discover")]
    assert failing, result.stdout
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF" in lines[failing[0]]
    assert "fix: set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in lines[failing[0] + 1]


def test_doctor_fails_on_a_missing_serial_device_that_was_asked_for(tmp_path):
    result = _doctor("--port", str(tmp_path / "ttyUSB_gone"))
    assert result.returncode == 1
    assert "[FAIL] serial device" in result.stdout and "not present" in result.stdout
    assert "fix: plug in" in result.stdout
