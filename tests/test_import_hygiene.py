"""The cores are ROS-free: importing them (and firmware_bridge) never loads rclpy."""
from __future__ import annotations

import pkgutil
import subprocess
import sys

import firmware_bridge
import morphoarms_ros

# Modules whose job is to talk to ROS; everything else must import without rclpy.
ROS_SIDE = ("morphoarms_ros.nodes", "morphoarms_ros.ros_params", "morphoarms_ros.session.recorder",
            "morphoarms_ros.session.ros_replay")


def _modules(package):
    yield package.__name__
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        yield info.name


def test_cores_and_cli_commands_import_without_rclpy():
    names = [name for package in (morphoarms_ros, firmware_bridge) for name in _modules(package)
             if not name.startswith(ROS_SIDE) and name != "morphoarms_ros.__main__"]
    assert "morphoarms_ros.kinematics" in names and "firmware_bridge.joints" in names
    code = ("import importlib, sys\n"
            f"for name in {names!r}:\n"
            "    importlib.import_module(name)\n"
            "    leaked = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_parser', 'morphoarms_msgs'))\n"
            "    if leaked:\n"
            "        print(name, 'imports', leaked[:3]); sys.exit(1)\n"
            "print('clean', len(sys.modules))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.startswith("clean")
