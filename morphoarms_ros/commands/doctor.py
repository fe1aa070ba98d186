"""``morphoarms doctor``: checks that this machine can run the suite, with a fix for each failure."""
from __future__ import annotations

import grp
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

DEFAULT_PORT = "/dev/serial/by-id/usb-Silicon_Labs_CP2102_USB_to_UART_Bridge_Controller_0001-if00-port0"

# The other process of the discovery check: publishes until it is stopped or 30 s pass.
_TALKER = """
import sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('morphoarms_doctor_talker')
pub = node.create_publisher(String, sys.argv[1], 10)
deadline = time.monotonic() + 30
try:
    while time.monotonic() < deadline:
        pub.publish(String(data='hello'))
        time.sleep(0.05)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


@dataclass
class Check:
    name: str
    ok: bool
    detail: str = ""
    fix: str = ""
    warning: bool = False  # a problem worth knowing that does not fail the doctor


def check_rclpy() -> Check:
    try:
        import rclpy  # noqa: F401
        from rclpy.node import Node  # noqa: F401
    except Exception as exc:  # ImportError, or a missing shared library (OSError)
        return Check("rclpy imports", False, f"{type(exc).__name__}: {exc}",
                     "run `make setup` (dev machine) or `source /opt/ros/jazzy/setup.bash` (robot)")
    from importlib.metadata import PackageNotFoundError, version
    try:
        where = f"rclpy {version('ros-jazzy-rclpy')} (PyPI wheels)"
    except PackageNotFoundError:
        where = f"rclpy from {Path(rclpy.__file__).parent}"
    return Check("rclpy imports", True, where)


def check_interfaces() -> Check:
    try:
        from morphoarms_msgs.action import Execute  # noqa: F401
        from morphoarms_msgs.msg import BridgeStatus, GaitStatus, GestureCommand, HandState  # noqa: F401
        from morphoarms_msgs.srv import CalibrateNeutral, SetMode  # noqa: F401
    except Exception as exc:
        return Check("morphoarms_msgs interfaces import", False, f"{type(exc).__name__}: {exc}",
                     "run `make setup` (it builds morphoarms_msgs with rosidl), or on the robot "
                     "`colcon build` then `source install/setup.bash`")
    return Check("morphoarms_msgs interfaces import", True,
                 "GestureCommand, GaitStatus, BridgeStatus, HandState, SetMode, CalibrateNeutral, Execute")


def check_viewer_interfaces() -> Check:
    """What RViz and Foxglove read: /tf (tf2_msgs) and the scene markers (visualization_msgs)."""
    try:
        from tf2_msgs.msg import TFMessage  # noqa: F401
        from visualization_msgs.msg import MarkerArray  # noqa: F401
    except Exception as exc:
        return Check("tf2_msgs and visualization_msgs import", False, f"{type(exc).__name__}: {exc}",
                     "run `make setup` (it builds tf2_msgs from third_party/ where the wheels lack "
                     "it), or on the robot `sudo apt install ros-jazzy-tf2-msgs "
                     "ros-jazzy-visualization-msgs`")
    return Check("tf2_msgs and visualization_msgs import", True, "TFMessage, MarkerArray")


def check_discovery(timeout: float) -> Check:
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    scope = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET (default)")
    where = f"ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}"
    try:
        import rclpy
        from std_msgs.msg import String
    except Exception as exc:
        return Check("two processes discover each other over DDS", False, str(exc),
                     "fix the rclpy import first")
    topic = f"/morphoarms_doctor_{os.getpid()}"
    talker = subprocess.Popen([sys.executable, "-c", _TALKER, topic],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                              errors="replace")
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("morphoarms_doctor", context=context)
    received = []
    node.create_subscription(String, topic, received.append, 10)
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    start = time.monotonic()
    try:
        while not received and time.monotonic() - start < timeout and talker.poll() is None:
            executor.spin_once(timeout_sec=0.05)
    finally:
        elapsed = time.monotonic() - start
        talker_died = talker.poll() is not None
        talker.terminate()
        stderr = talker.communicate(timeout=10)[1]
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
    if received:
        return Check("two processes discover each other over DDS", True,
                     f"message received after {elapsed:.2f} s ({where})")
    if talker_died:
        return Check("two processes discover each other over DDS", False,
                     f"the second process failed: {stderr.strip()[-300:]}", "fix the rclpy import first")
    fix = "set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (or SUBNET to reach other machines)"
    if scope.upper() not in ("OFF",):
        fix = ("check that loopback is up and that no firewall blocks UDP on lo; with "
               "ROS_STATIC_PEERS or a discovery server set, make sure they include this machine")
    return Check("two processes discover each other over DDS", False,
                 f"no message within {timeout:.0f} s ({where})", fix)


def check_discovery_scope(env) -> Check:
    """Warn when DDS reaches beyond this machine: on the robot anyone on the network could
    then publish /joint_commands (docs/station.md: the recommended layout)."""
    scope = (env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "").strip().upper()
    peers = (env.get("ROS_STATIC_PEERS") or "").strip()
    name = "DDS discovery stays on this machine"
    fix = ("export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and run every node on the robot; "
           "see docs/station.md for the layout, and SROS2 enclaves if DDS must cross machines")
    if scope in ("LOCALHOST", "OFF") and not peers:
        return Check(name, True, f"ROS_AUTOMATIC_DISCOVERY_RANGE={scope}")
    what = (f"ROS_AUTOMATIC_DISCOVERY_RANGE={scope}" if scope else
            "ROS_AUTOMATIC_DISCOVERY_RANGE is unset (Jazzy's default is SUBNET)")
    if peers:
        what += f", ROS_STATIC_PEERS={peers}"
    return Check(name, False, f"{what}: other hosts can discover the nodes and publish to the robot",
                 fix, warning=True)


def check_serial(port: str, explicit: bool) -> Check:
    from firmware_bridge.ports import port_problem

    name = f"serial device {port}"
    problem = port_problem(port)
    if "://" in port and problem is None:
        return Check(name, True, "a pyserial URL, no device permissions involved")
    path = Path(port)
    if problem and os.path.lexists(port) and "permission" not in problem:
        # a regular file, a folder, an unknown URL scheme: never a usable port
        return Check(name, False, problem, "pass --port with the path `ls /dev/serial/by-id/` "
                                           "shows")
    if "://" in port or not port.strip():
        return Check(name, False, problem, "pass --port with a device path or a pyserial URL")
    if not path.exists():
        return Check(name, False, "not present",
                     "plug in the STM32's USB-serial adapter, or pass --port with the path "
                     "`ls /dev/serial/by-id/` shows", warning=not explicit)
    if os.access(path, os.R_OK | os.W_OK):
        return Check(name, True, f"{path.resolve()} is readable and writable")
    try:
        group = grp.getgrgid(path.resolve().stat().st_gid).gr_name
    except (KeyError, OSError):
        group = "dialout"
    return Check(name, False, f"{path.resolve()} is not readable and writable by this user",
                 f"sudo usermod -aG {group} $USER (then log out and in), or install the udev rule "
                 "from README.md (Raspberry Pi install)")


def check_config() -> Check:
    from morphoarms_ros.config import ConfigError, config_dir
    import yaml
    try:
        folder = config_dir()
        files = sorted(folder.glob("*.yaml"))
        for file in files:
            yaml.safe_load(file.read_text())
    except (ConfigError, OSError, yaml.YAMLError) as exc:
        return Check("configuration files", False, str(exc),
                     "restore config/ from the repository or set MORPHOARMS_CONFIG_DIR")
    if not files:
        return Check("configuration files", False, f"no .yaml files in {folder}",
                     "restore config/ from the repository or set MORPHOARMS_CONFIG_DIR")
    return Check("configuration files", True, f"{len(files)} files in {folder}")


def configured_port() -> str:
    """The serial_bridge_node's ``port`` from config/bridge.yaml, else the CP2102 default."""
    from morphoarms_ros.config import ConfigError, load_node_params
    try:
        return str(load_node_params("bridge.yaml", "serial_bridge_node").get("port", DEFAULT_PORT))
    except ConfigError:
        return DEFAULT_PORT


def run(args) -> int:
    checks = [check_rclpy(), check_interfaces(), check_viewer_interfaces(), check_config(),
              check_discovery_scope(os.environ)]
    if checks[0].ok:
        checks.append(check_discovery(args.timeout))
    explicit = args.port is not None          # an empty --port is checked, and fails
    checks.append(check_serial(args.port if explicit else configured_port(), explicit=explicit))
    failed = 0
    for check in checks:
        label = "ok" if check.ok else ("warn" if check.warning else "FAIL")
        failed += not check.ok and not check.warning
        print(f"[{label:>4}] {check.name}: {check.detail}")
        if not check.ok and check.fix:
            print(f"       fix: {check.fix}")
    print("doctor: all checks passed" if not failed else f"doctor: {failed} check(s) failed")
    return 1 if failed else 0


def register(subparsers) -> None:
    from morphoarms_ros.commands._arguments import bounded

    parser = subparsers.add_parser(
        "doctor", help="check that this machine can run the suite",
        description="Check that this machine can run the suite: rclpy and the morphoarms_msgs "
                    "interfaces import, the config files read, two processes discover each "
                    "other over DDS, and the serial device is there and usable. Prints a fix "
                    "for each failure; exits 1 if a check failed.")
    parser.add_argument("--port", help="serial device to check (default: the port in config/bridge.yaml; "
                                       "a warning only when that is absent)")
    parser.add_argument("--timeout", type=bounded(0.1, 600.0, unit="s"), default=8.0,
                        help="seconds to wait for DDS discovery")
    parser.set_defaults(func=run)
