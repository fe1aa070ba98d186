"""Operator station benchmarks, timing what a user runs (processes with default options,
a real headless chromium page):

1. latency from a /gesture_commands message to its handling on the page (p50/p99 over
   200 commands; aim p99 < 100 ms): ``operator_station`` as started by its console
   script, the page open in chromium, commands stamped with the wall clock when published
   and timed by the page's own clock (same machine) once drawn;
2. the CPU the station costs while the robot walks: ``morphoarms up --sim --station`` with
   a scripted operator stepping continuously, the station process's CPU time over a
   window without a page and one with a page open (percent of one core; the machine has 2),
   and in the second window every process of the robot side and the page's chromium; with
   ``--executor single,events`` once per executor of the nodes (``up --executor``);
3. the web server alone, today's (aiohttp) beside the one it replaced (``http.server``,
   taken from git at OLD_SERVER_COMMIT), each in a process of its own over the same
   StationState: start-up to listening, memory (RSS), ``GET /api/state`` latency, the time
   the page's state takes to answer with 500 half-open connections held open, and whether
   a page still gets its event stream after 200 viewers.

    scripts/ros-env.sh .venv/bin/python benchmarks/bench_station.py [--quick]
        [--cpu-only] [--executor single[,events]]
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from morphoarms_ros.node_runtime import DEFAULT_EXECUTOR  # noqa: E402
from up_helpers import Output, station_browser, stop, up_children  # noqa: E402

BIN = Path(sys.executable).parent
LATENCY_AIM_MS = 100.0


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def browser():
    return station_browser()  # the tests' one way to start chromium


def bench_latency(count: int) -> bool:
    import rclpy
    from morphoarms_msgs.msg import GestureCommand
    from rclpy.time import Time

    from morphoarms_ros import topics

    start = time.monotonic()
    station = subprocess.Popen([str(BIN / "operator_station")], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    out = Output(station)
    found = out.wait_for(r"station on http://")
    if not found:
        print("latency: the station did not start:\n" + "\n".join(out.lines))
        stop(station)
        return False
    url = re.search(r"station on (http://\S+/)", found).group(1)
    print(f"station up after {time.monotonic() - start:.2f} s at {url}")
    rclpy.init()
    node = rclpy.create_node("bench_station")
    pub = node.create_publisher(GestureCommand, topics.GESTURE_COMMANDS, 10)
    page = browser()
    try:
        page.get(url)
        deadline = time.monotonic() + 60
        while not page.execute_script("return window.station && window.station.events > 0") \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        while node.count_subscribers(topics.GESTURE_COMMANDS) == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        for i in range(count):
            msg = GestureCommand(hand=GestureCommand.RIGHT, command="step_forward")
            msg.header.stamp = Time(nanoseconds=time.time_ns()).to_msg()
            pub.publish(msg)
            time.sleep(0.05)  # 20 commands/s: faster than any operator, slower than the 12 kept
        time.sleep(1.0)
        arrivals = page.execute_script("return window.station.arrivals;")
    finally:
        page.quit()
        node.destroy_node()
        rclpy.shutdown()
        stop(station)
    latencies = [a["latency"] * 1e3 for a in arrivals.values()]
    if len(latencies) < count:
        print(f"latency: only {len(latencies)} of {count} commands reached the page")
        return False
    p50, p99 = statistics.median(latencies), percentile(latencies, 99)
    print(f"latency /gesture_commands -> page, {count} commands (ms): p50 {p50:.1f} p99 {p99:.1f} "
          f"max {max(latencies):.1f} (aim p99 < {LATENCY_AIM_MS:.0f})")
    return p99 < LATENCY_AIM_MS


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bench_cpu(window: float, executor: str = DEFAULT_EXECUTOR) -> bool:
    from bench_latency import _process_cpu, cpu_shares

    from morphoarms_ros.hand_scripts import gesture_trajectory, save_trajectory

    tmp = Path(tempfile.mkdtemp(prefix="bench-station-"))
    command = [str(BIN / "morphoarms"), "up", "--sim", "--station"]
    if executor != DEFAULT_EXECUTOR:  # the default as a user types it
        command += ["--executor", executor]
    up = subprocess.Popen(command, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    out = Output(up)
    operator = page = None
    try:
        if not out.wait_for(r"\[up *\] running: "):
            print("cpu: up did not come up:\n" + "\n".join(out.lines[-30:]))
            return False
        url = re.search(r"station on (http://\S+/)", out.wait_for(r"station on http://")).group(1)
        relay = re.search(r"listening for Vicon on [\d.]+:(\d+)",
                          out.wait_for(r"listening for Vicon on")).group(1)
        pid = up_children(up.pid)["operator_station"]
        # A step every 4.6 s (a step takes 4 s), for both windows and some margin.
        steps = int((2 * window + 10) / 4.6) + 1
        words = ("step_forward", "step_left", "step_backward", "step_right")
        frames = gesture_trajectory([(1.5 + 4.6 * i, "right", words[i % 4]) for i in range(steps)],
                                    duration=1.5 + 4.6 * steps + 1)
        save_trajectory(tmp / "walk.csv", frames)
        operator = subprocess.Popen([str(BIN / "morphoarms"), "mocap-sim", "--port", relay,
                                     "--trajectory", str(tmp / "walk.csv")],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
        time.sleep(3.0)  # calibration and the first step under way
        figures = {}
        for label in ("no page", "one page open"):
            if label == "one page open":
                page = browser()
                page.get(url)
                time.sleep(2.0)
            c0, t0, every = cpu_seconds(pid), time.monotonic(), _process_cpu()
            time.sleep(window)
            figures[label] = 100.0 * (cpu_seconds(pid) - c0) / (time.monotonic() - t0)
            shares = cpu_shares(every, _process_cpu(), up.pid, time.monotonic() - t0)
        steps_done = page.execute_script("return window.station.snapshot.gait.accepted;")
        print(f"station CPU while walking, {executor} executor ({window:.0f} s each, % of one core of 2): "
              + ", ".join(f"{k} {v:.1f}%" for k, v in figures.items())
              + f"; the page drew {page.execute_script('return window.station.events;')} events "
                f"in {window + 2:.0f} s; the gait accepted {steps_done} steps")
        print("  with the page open, % of one core: "
              + ", ".join(f"{n} {100 * v:.0f}" for n, v in shares)
              + f"; in all {100 * sum(v for _, v in shares):.0f}")
        if steps_done < 2:
            print("cpu: the robot did not walk (fewer than 2 steps accepted)")
        return steps_done >= 2
    finally:
        if page is not None:
            page.quit()
        if operator is not None and operator.poll() is None:
            operator.kill()
            operator.wait()
        stop(up, 120)
        shutil.rmtree(tmp, ignore_errors=True)


#: The last commit whose station ran on http.server (the comparison of bench_servers).
OLD_SERVER_COMMIT = "5cd4cd3"
SERVER_CHILD = r"""
import sys, time, resource
t0 = time.monotonic()
import importlib.util
spec = importlib.util.spec_from_file_location("server_under_test", sys.argv[1])
module = importlib.util.module_from_spec(spec); spec.loader.exec_module(module)
from morphoarms_ros.gestures import load_gesture_config
from morphoarms_ros.station.access import AccessPolicy
from morphoarms_ros.station.state import StationState
state = StationState(load_gesture_config("gestures.yaml"))
state.on_gait_status(0, False, "", 0.0, "", True, "", 0, 0, time.monotonic())
server = module.StationServer(state, lambda: {}, {}, AccessPolicy(None), "127.0.0.1", 0)
server.start()
rss = int(next(l for l in open("/proc/self/status") if l.startswith("VmRSS")).split()[1]) / 1024
print(f"listening {server.port} {time.monotonic() - t0:.3f} {rss:.1f}", flush=True)
names = [f"{l}_{k}" for l in ("front", "right", "back", "left") for k in ("shoulder", "upper_arm", "forearm", "gripper")]
while True:  # a walking robot's traffic: joint states at 50 Hz, two hands at 20 Hz each
    for i in range(5):
        now = time.monotonic()
        state.on_joints("joint_states", names, [0.01 * i] * 16, [], now, now)
        if i % 2 == 0:
            state.on_hand("left", True, True, False, False, (0.01 * i, 0.0, 0.0), "", now)
            state.on_hand("right", True, True, False, False, (0.0, 0.01 * i, 0.0), "", now)
        time.sleep(0.02)
"""


def _get_state(port: int, timeout: float = 30.0) -> float:
    import socket

    t0 = time.monotonic()
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as sock:
        sock.sendall(f"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n".encode())
        while sock.recv(65536):
            pass
    return time.monotonic() - t0


def _measure_server(label: str, path: Path) -> dict:
    import socket

    proc = subprocess.Popen([sys.executable, "-c", SERVER_CHILD, str(path)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    figures = {"server": label}
    held = []
    try:
        line = proc.stdout.readline().split()
        port, figures["start_s"], figures["rss_mb"] = int(line[1]), float(line[2]), float(line[3])
        c0, t0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(10.0)
        figures["cpu_no_viewer_pct"] = 100 * (cpu_seconds(proc.pid) - c0) / (time.monotonic() - t0)
        with socket.create_connection(("127.0.0.1", port), timeout=30) as viewer:
            viewer.sendall(f"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
            c0, t0 = cpu_seconds(proc.pid), time.monotonic()
            received = 0
            while time.monotonic() - t0 < 10.0:
                received += len(viewer.recv(65536))
            figures["cpu_one_viewer_pct"] = 100 * (cpu_seconds(proc.pid) - c0) / (time.monotonic() - t0)
            figures["viewer_kb_per_s"] = received / 1024 / (time.monotonic() - t0)
        latencies = [_get_state(port) * 1e3 for _ in range(200)]
        figures["state_p50_ms"] = statistics.median(latencies)
        figures["state_p99_ms"] = percentile(latencies, 99)
        for _ in range(500):
            try:
                sock = socket.create_connection(("127.0.0.1", port), timeout=5)
                sock.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
                held.append(sock)
            except OSError:
                break
        figures["half_open_held"] = len(held)
        try:
            figures["state_with_500_half_open_s"] = _get_state(port, timeout=30)
        except OSError:
            figures["state_with_500_half_open_s"] = float("inf")
        for sock in held:
            sock.close()
        held = []
        for _ in range(200):
            sock = socket.create_connection(("127.0.0.1", port), timeout=5)
            sock.sendall(f"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
            held.append(sock)
        with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
            sock.sendall(f"GET /api/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
            figures["page_after_200_viewers"] = sock.recv(200).split(b"\r\n")[0].decode()
        with open(f"/proc/{proc.pid}/status") as status:
            figures["threads_with_200_viewers"] = int(next(l for l in status if l.startswith("Threads")).split()[1])
    finally:
        for sock in held:
            sock.close()
        proc.kill()
        proc.wait()
    return figures


def bench_servers() -> bool:
    repo = Path(__file__).resolve().parent.parent
    tmp = Path(tempfile.mkdtemp(prefix="bench-station-server-"))
    try:
        old = tmp / "old_server.py"
        old.write_text(subprocess.run(["git", "-C", str(repo), "show",
                                       f"{OLD_SERVER_COMMIT}:morphoarms_ros/station/server.py"],
                                      capture_output=True, text=True, check=True).stdout)
        rows = [_measure_server(f"http.server ({OLD_SERVER_COMMIT})", old),
                _measure_server("aiohttp (now)", repo / "morphoarms_ros/station/server.py")]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    keys = ["start_s", "rss_mb", "cpu_no_viewer_pct", "cpu_one_viewer_pct", "viewer_kb_per_s", "state_p50_ms", "state_p99_ms", "half_open_held",
            "state_with_500_half_open_s", "page_after_200_viewers", "threads_with_200_viewers"]
    print("web server alone, old beside new:")
    print("  " + "".ljust(28) + "".join(r["server"].ljust(34) for r in rows))
    for key in keys:
        cells = [f"{r[key]:.3f}" if isinstance(r[key], float) else str(r[key]) for r in rows]
        print("  " + key.ljust(28) + "".join(c.ljust(34) for c in cells))
    new = rows[1]
    return new["state_with_500_half_open_s"] < 1.0 and "200" in new["page_after_200_viewers"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="50 commands, 10 s CPU windows")
    parser.add_argument("--servers-only", action="store_true", help="only the web server comparison")
    parser.add_argument("--cpu-only", action="store_true", help="only the CPU while walking")
    parser.add_argument("--executor", default=DEFAULT_EXECUTOR,
                        help="comma-separated executors of the nodes for the CPU part, single "
                             f"and/or events (default {DEFAULT_EXECUTOR})")
    args = parser.parse_args(argv)
    from bench_latency import executor_list

    executors = executor_list(parser, args.executor)
    if args.servers_only:
        return 0 if bench_servers() else 1
    ok = True
    if not args.cpu_only:
        ok = bench_servers()
        ok = bench_latency(50 if args.quick else 200) and ok
    for executor in executors:
        ok = bench_cpu(10.0 if args.quick else 30.0, executor) and ok
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
