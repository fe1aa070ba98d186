"""The Raspberry Pi route: `colcon build` on a workspace holding this repository produces
what `ros2 run morphoarms_ros <node>` needs, and an installed node starts and stops."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from helpers import LONG_WORK_TIMEOUT, REPO, wait_for

# The module's colcon build runs inside its first test's guard.
pytestmark = [pytest.mark.slow, pytest.mark.ros, pytest.mark.timeout(LONG_WORK_TIMEOUT)]

NODES = sorted(name for name, target in
               tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"].items()
               if ".nodes." in target)


def _copy_sources(dest: Path) -> None:
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True,
                             capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, tracked):
        src = REPO / rel
        if not (src.exists() or src.is_symlink()):
            continue  # deleted in the work tree but not yet committed
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            target.symlink_to(os.readlink(src))
        else:
            shutil.copy2(src, target)


@pytest.fixture(scope="module")
def colcon_workspace(tmp_path_factory) -> Path:
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.fail("colcon is not installed in the venv: run make setup")
    workspace = tmp_path_factory.mktemp("ws")
    _copy_sources(workspace / "src" / "morphoarms")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    result = subprocess.run(
        [str(colcon), "build", "--event-handlers", "console_cohesion-",
         "--cmake-args", f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return workspace


def test_colcon_finds_both_packages_and_nothing_else(colcon_workspace):
    result = subprocess.run([str(Path(sys.executable).parent / "colcon"), "list", "--names-only"],
                            cwd=colcon_workspace, capture_output=True, text=True, check=True)
    assert sorted(result.stdout.split()) == ["morphoarms_msgs", "morphoarms_ros"]


def test_every_node_is_installed_where_ros2_run_looks(colcon_workspace):
    install = colcon_workspace / "install"
    assert (install / "morphoarms_ros/share/ament_index/resource_index/packages/morphoarms_ros").is_file()
    assert (install / "morphoarms_msgs/share/ament_index/resource_index/packages/morphoarms_msgs").is_file()
    assert (install / "morphoarms_ros/share/morphoarms_ros/config/robot.yaml").is_file()
    for node in NODES + ["morphoarms"]:
        exe = install / "morphoarms_ros/lib/morphoarms_ros" / node
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing"
    # The look-up ros2 run performs: the package prefix from the ament index.
    from ament_index_python.packages import get_package_prefix

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = f"{install / 'morphoarms_ros'}:{install / 'morphoarms_msgs'}"
    try:
        assert Path(get_package_prefix("morphoarms_ros")) == install / "morphoarms_ros"
    finally:
        os.environ["AMENT_PREFIX_PATH"] = saved or ""


def test_the_launch_file_and_the_station_page_are_installed(colcon_workspace):
    """`ros2 launch morphoarms_ros morphoarms.launch.py` finds the file, and it plans the
    installed config's params files; the station's page ships inside the package."""
    import importlib.util

    share = colcon_workspace / "install/morphoarms_ros/share/morphoarms_ros"
    launch_file = share / "launch/morphoarms.launch.py"
    assert launch_file.is_file()
    spec = importlib.util.spec_from_file_location("installed_launch", launch_file)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    launches = module.processes(station=True, config_dir=share / "config")
    assert [launch.name for launch in launches] == ["serial_bridge_node", "gait_node", "gesture_node",
                                                   "mocap_relay_node", "tf_publisher_node",
                                                   "operator_station"]
    for launch in launches:
        assert launch.params_files and all(path.is_file() for path in launch.params_files)
    site = sorted((colcon_workspace / "install/morphoarms_ros/lib").glob("python3*/site-packages"))[0]
    for name in ("index.html", "station.js", "station.css"):
        assert (site / "morphoarms_ros/station/static" / name).is_file(), name


@pytest.mark.parametrize("node", NODES)
def test_installed_node_starts_and_stops_on_sigint(colcon_workspace, node, ros_context, tmp_path):
    import rclpy

    install = colcon_workspace / "install"
    exe = install / "morphoarms_ros/lib/morphoarms_ros" / node
    # What `source install/setup.bash` gives: the installed packages first on the path.
    site = sorted((install / "morphoarms_ros/lib").glob("python3*/site-packages"))[0]
    msgs_site = sorted((install / "morphoarms_msgs/lib").glob("python3*/site-packages"))[0]
    env = dict(os.environ, PYTHONPATH=f"{site}:{msgs_site}", PYTHONUNBUFFERED="1",
               AMENT_PREFIX_PATH=f"{install / 'morphoarms_ros'}:{install / 'morphoarms_msgs'}:{sys.prefix}",
               MORPHOARMS_CONFIG_DIR=str(install / "morphoarms_ros/share/morphoarms_ros/config"))
    # Keep the bridge off real serial ports and the relay off a fixed UDP port.
    overrides = {"serial_bridge_node": ["-p", "port:=loop://"], "mocap_relay_node": ["-p", "port:=0"],
                 "operator_station": ["-p", "port:=0"]}
    args = [str(exe), "--ros-args", *overrides.get(node, [])]
    proc = subprocess.Popen(args, env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    observer = rclpy.create_node("colcon_observer", context=ros_context)
    try:
        # Up means spinning: it answers a parameter request (a node shows in the graph before
        # its constructor has finished, and a SIGINT then is another test).
        from rcl_interfaces.srv import GetParameters
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(observer)
        client = observer.create_client(GetParameters, f"/{node}/get_parameters")

        def answers() -> bool:
            if proc.poll() is not None or not client.service_is_ready():
                return proc.poll() is not None
            future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
            executor.spin_until_future_complete(future, timeout_sec=1.0)
            return future.done()

        appeared = wait_for(answers, 60)
        executor.shutdown()
        assert proc.poll() is None, proc.communicate()[0]
        assert appeared, f"{node} never answered a parameter request"
        # Node names travel on their own discovery topic and may come after the services.
        assert wait_for(lambda: node in observer.get_node_names(), 30), observer.get_node_names()
        proc.send_signal(signal.SIGINT)
        output = proc.communicate(timeout=15)[0]
        assert proc.returncode == 0, output
        assert "Traceback" not in output, output
    finally:
        observer.destroy_node()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
