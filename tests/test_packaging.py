"""What the packaging promises: the CLI, the console scripts, and cores free of rclpy."""
from __future__ import annotations

import subprocess
import sys
import tomllib

from helpers import REPO, console_script

import morphoarms_ros


def test_version_matches_pyproject():
    version = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    result = subprocess.run([console_script("morphoarms"), "--version"], capture_output=True, text=True)
    assert result.returncode == 0
    assert result.stdout.strip() == f"morphoarms {version}" == f"morphoarms {morphoarms_ros.__version__}"


def test_every_console_script_is_installed():
    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert {"morphoarms", "mocap_relay_node", "gesture_node", "gait_node", "serial_bridge_node"} <= set(scripts)
    for name in scripts:
        assert (REPO / ".venv/bin" / name).exists() or __import__("shutil").which(name), name


def test_cli_help_lists_subcommands_without_importing_rclpy():
    code = ("import sys, contextlib, io; from morphoarms_ros.cli import build_parser; "
            "h = build_parser().format_help(); "
            "print('RCLPY' if 'rclpy' in sys.modules else 'CLEAN'); print(h)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.splitlines()[0] == "CLEAN", result.stdout
    assert "doctor" in result.stdout


def test_unknown_subcommand_is_a_clear_error():
    result = subprocess.run([console_script("morphoarms"), "fly"], capture_output=True, text=True)
    assert result.returncode == 2
    assert "invalid choice: 'fly'" in result.stderr
    assert "Traceback" not in result.stderr
