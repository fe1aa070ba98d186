"""The cores are ROS-free: importing them (and firmware_bridge) never loads rclpy."""
from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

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


# Run with rclpy and the interfaces made unimportable: the cores must still do their work.
_WITHOUT_ROS = """
import importlib.abc, sys

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('rclpy', 'morphoarms_msgs', 'rosidl_parser'):
            raise ImportError(f'{name} is blocked for this test')
        return None

sys.meta_path.insert(0, NoRos())
try:
    import rclpy  # noqa: F401
except ImportError:
    pass
else:
    sys.exit('the blocker did not block rclpy')

from firmware_bridge import morphogear
from firmware_bridge.joints import stance_pose
from firmware_bridge.link import BridgeConfig, default_params
from morphoarms_ros.cli import main
from morphoarms_ros.gait import GaitConfig, GaitEngine
from morphoarms_ros.session.core_replay import replay_core

engine = GaitEngine(GaitConfig.from_files())
assert engine.command('step_forward', 0.0).accepted
frames = morphogear.encode_goals(stance_pose(), BridgeConfig.from_params(default_params()).morphogear,
                                 GaitConfig.from_files().limits)
assert frames
result = replay_core(sys.argv[1], trace=False)
assert result.report.commands, 'no commands replayed'
assert main(['gait', 'step_left', '--json', '--rate', '10']) == 0
print('cores work without rclpy:', len(result.report.commands), 'commands')
"""


def test_cores_replay_and_cli_work_with_rclpy_unimportable():
    bag = Path(__file__).resolve().parent.parent / "data" / "demo_session" / "bag"
    result = subprocess.run([sys.executable, "-c", _WITHOUT_ROS, str(bag)], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "cores work without rclpy" in result.stdout


def test_rclpy_and_the_interfaces_are_importable_here():
    """rclpy is a hard dependency: the node tests import it at the top and fail, never
    skip, if set-up left it broken; this says so in one place."""
    import rclpy  # noqa: F401
    from morphoarms_msgs.msg import GestureCommand  # noqa: F401


def test_a_core_replay_does_not_import_scipy():
    """scipy.spatial takes most of a second to import and a core replay needs none of it
    (the mocap frame's set-up imports it when it runs): start-up is part of every replay."""
    bag = Path(__file__).resolve().parent.parent / "data" / "demo_session" / "bag"
    code = ("import sys\n"
            "from morphoarms_ros.cli import main\n"
            f"assert main(['replay', {str(bag)!r}, '--quiet']) == 0\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')[:3])\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1] == "[]"


def test_the_cli_parser_does_not_import_numpy_or_the_planner():
    """Every command a user types builds the whole parser first (``morphoarms --help``, a
    mistyped option): numpy and the gait planner are about half its start-up, and no
    parser needs them."""
    code = ("import sys\n"
            "from morphoarms_ros.cli import build_parser\n"
            "build_parser()\n"
            "from morphoarms_ros.gait import GAIT_TYPES\n"
            "assert GAIT_TYPES, 'the lazy gait package gave no gait types'\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'numpy'\n"
            "             or m in ('morphoarms_ros.gait.engine', 'morphoarms_ros.gait.trajectory'))[:3])\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1] == "[]"
