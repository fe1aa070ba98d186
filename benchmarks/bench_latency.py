#!/usr/bin/env python3
"""End-to-end latency as the operator feels it: from the tracker datagram that completes a
gesture to the first serial frame that moves a servo, on real time, per hop.

The whole robot side as a user runs it on the operator's PC (the default, ``--setup
robot``): ``morphoarms up --sim --physics --station`` with the station's page open in
headless chromium, default options (config/ as shipped; only the relay's and the
station's ports are chosen free). ``--setup bare`` runs the four control nodes alone as
processes with the STM32 simulator (no twin) in this process, as this benchmark did
before. Each setup is measured without and with CPU hogs beside it (``--hogs 0,2``: that
many ``yes > /dev/null`` processes, the issue's "two CPU hogs").

This process plays the operator: the right hand, step_forward and step_backward in turn,
one gesture every ``GESTURE_PERIOD`` seconds (each step ends before the next gesture at the
paper's pace), Vicon datagrams at 100 Hz to the relay. It listens to /hand/right/pose,
/gesture_commands and /joint_commands; the simulator (twin_node's, or this process's)
appends the time of every frame it receives to a file ($MORPHOARMS_SIM_FRAME_LOG,
CLOCK_MONOTONIC, the same in every process). Per accepted gesture:

    relay   datagram sent -> /hand/right/pose heard here
    gesture pose heard -> /gesture_commands heard
    gait    command heard -> the first /joint_commands that moves a joint
    bridge  those joints heard -> the first goal frame read by the simulator (pty included)
    gait + bridge   command heard -> that goal frame

and the end-to-end sum, p50 / p99 / max over the gestures, and each process's share of a
core while the gestures ran (the contention the tails come from). ``--executor
single,events`` measures each setup with the nodes on rclpy's SingleThreadedExecutor (``up
--executor single``) and on its EventsExecutor (the default), side by side. The listener hears a message
after the node it goes to may already have acted on it, so "bridge" can be negative when
this process is the slower subscriber; "gait + bridge" does not depend on it.

    scripts/ros-env.sh .venv/bin/python benchmarks/bench_latency.py [--count 40 | --quick]
        [--setup robot|bare|both] [--hogs 0,2] [--executor single[,events]]
"""
from __future__ import annotations

import argparse
import bisect
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

from morphoarms_ros.node_runtime import DEFAULT_EXECUTOR, EXECUTORS  # noqa: E402

#: Seconds between gestures: a step that changes direction takes 6.4 s at the servos' speed.
GESTURE_PERIOD = 7.0
SAMPLE_RATE = 100.0
HOPS = ("relay", "gesture", "gait", "bridge", "gait + bridge", "end to end")


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


class Listener:
    """This process's node: what it heard on the three topics, with monotonic times."""

    def __init__(self):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from morphoarms_msgs.msg import GestureCommand
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import JointState

        from morphoarms_ros import topics

        self.topics = topics
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("bench_latency", context=self.context)
        self.heard: dict[str, list] = {"pose": [], "gesture": [], "joints": []}
        self.lock = threading.Lock()
        reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        deep_sensor = QoSProfile(depth=200, reliability=qos_profile_sensor_data.reliability)
        self.node.create_subscription(PoseStamped, topics.HAND_POSE["right"], self._on_pose, deep_sensor)
        self.node.create_subscription(GestureCommand, topics.GESTURE_COMMANDS, self._on_gesture, reliable)
        self.node.create_subscription(JointState, topics.JOINT_COMMANDS, self._on_joints, reliable)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    @staticmethod
    def _stamp_s(msg) -> float:
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def _on_pose(self, msg):
        with self.lock:
            self.heard["pose"].append((time.monotonic(), self._stamp_s(msg)))

    def _on_gesture(self, msg):
        with self.lock:
            self.heard["gesture"].append((time.monotonic(), self._stamp_s(msg), msg.command))

    def _on_joints(self, msg):
        with self.lock:
            self.heard["joints"].append((time.monotonic(), tuple(msg.position)))

    def ready(self) -> bool:
        topics, node = self.topics, self.node
        return bool(node.count_publishers(topics.GESTURE_COMMANDS) and
                    node.count_publishers(topics.JOINT_COMMANDS) and
                    node.count_publishers(topics.HAND_POSE["right"]))

    def clear(self) -> None:
        with self.lock:
            for values in self.heard.values():
                values.clear()

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        self.context.try_shutdown()


def goal_frame_times(log: Path, start: float) -> list[float]:
    """Times of the goal frames (morphogear 0x01, SET_MX) in a simulator's frame log."""
    from firmware_bridge import morphogear

    times = []
    for line in log.read_text().splitlines():
        t, cmd = line.split()
        if int(cmd) == morphogear.SET_MX and float(t) >= start:
            times.append(float(t))
    return sorted(times)


def hop_times(heard: dict[str, list], sends: list[tuple[float, float]],
              goal_times: list[float]) -> dict[str, list[float]]:
    """Milliseconds per hop for every recognised gesture that moved a servo."""
    send_wall = [w for _, w in sends]
    pose_by_stamp = {round(stamp, 6): t for t, stamp in heard["pose"]}
    joint_times = [t for t, _ in heard["joints"]]
    hops: dict[str, list[float]] = {name: [] for name in HOPS}
    for t_gesture, stamp, _ in heard["gesture"]:
        index = bisect.bisect_right(send_wall, stamp) - 1  # the datagram the relay stamped
        if index < 0:
            continue
        t_pose = pose_by_stamp.get(round(stamp, 6))  # None: this listener missed the pose
        t_sent = sends[index][0]
        j = bisect.bisect_right(joint_times, t_gesture)
        previous = heard["joints"][j - 1][1] if j > 0 else None
        while j < len(joint_times) and heard["joints"][j][1] == previous:
            j += 1  # the idle republish of the same pose does not move anything
        if j >= len(joint_times):
            continue
        t_joints = joint_times[j]
        # The frame may be read before this listener heard the joints (two subscribers
        # of one publication): the first goal frame after the command was heard.
        g = bisect.bisect_left(goal_times, t_gesture)
        if g >= len(goal_times):
            continue
        t_frame = goal_times[g]
        values = [("gait", t_joints - t_gesture), ("bridge", t_frame - t_joints),
                  ("gait + bridge", t_frame - t_gesture), ("end to end", t_frame - t_sent)]
        if t_pose is not None:
            values += [("relay", t_pose - t_sent), ("gesture", t_gesture - t_pose)]
        for name, value in values:
            hops[name].append(value * 1000)
    return hops


class RobotSide:
    """``morphoarms up --sim --physics --station`` with the page open in chromium."""

    def __init__(self, tmp: Path, frame_log: Path, relay_port: int, executor: str):
        from up_helpers import Output

        station_port = _free_port(socket.SOCK_STREAM)
        env = dict(os.environ, PYTHONUNBUFFERED="1", MORPHOARMS_SIM_FRAME_LOG=str(frame_log))
        command = [str(Path(sys.executable).parent / "morphoarms"), "up", "--sim", "--physics",
                   "--station", "--relay-port", str(relay_port), "--station-port", str(station_port)]
        if executor != DEFAULT_EXECUTOR:  # the default as a user types it
            command += ["--executor", executor]
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, env=env, cwd=tmp)
        self.output = Output(self.proc)
        found = self.output.wait_for(r"station on (http://\S+/)", 180)
        if not found:
            self.close()
            raise RuntimeError("up did not start the station:\n" + "\n".join(self.output.lines[-40:]))
        self.url = re.search(r"station on (http://\S+/)", found).group(1)
        self.page = None

    def open_page(self) -> None:
        from up_helpers import station_browser

        self.page = station_browser()
        self.page.get(self.url)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not self.page.execute_script(
                "return window.station && window.station.events > 0"):
            time.sleep(0.1)

    def failed(self) -> str | None:
        return None if self.proc.poll() is None else \
            "up exited:\n" + "\n".join(self.output.lines[-40:])

    def close(self) -> None:
        from up_helpers import stop

        if self.page is not None:
            self.page.quit()
        stop(self.proc)


class BareNodes:
    """The four control nodes as processes, the STM32 simulator on a pty in this process."""

    def __init__(self, tmp: Path, frame_log: Path, relay_port: int, executor: str):
        from firmware_bridge.stm32_sim import PtySimulator, Stm32Sim
        from morphoarms_ros.config import config_path

        self.pty = PtySimulator(Stm32Sim("morphogear"), frame_log=str(frame_log)).start()
        (tmp / "params.yaml").write_text(
            f"serial_bridge_node:\n  ros__parameters:\n    port: {self.pty.path}\n"
            "    profile: morphogear\n")
        exe = Path(sys.executable).parent
        files = {"mocap_relay_node": ["mocap.yaml"], "gesture_node": ["gestures.yaml"],
                 "gait_node": ["robot.yaml", "gait.yaml"],
                 "serial_bridge_node": ["robot.yaml", "bridge.yaml"]}
        self.procs = {}
        for node, names in files.items():
            command = [str(exe / node), "--ros-args"]
            for name in names:
                command += ["--params-file", str(config_path(name))]
            command += ["--params-file", str(tmp / "params.yaml"), "--log-level", "warn"]
            if node == "mocap_relay_node":
                command += ["-p", f"port:={relay_port}"]
            self.procs[node] = subprocess.Popen(command, stdout=subprocess.PIPE,
                                                stderr=subprocess.STDOUT, text=True,
                                                env=dict(os.environ, MORPHOARMS_EXECUTOR=executor))

    def open_page(self) -> None:
        pass

    def failed(self) -> str | None:
        for name, proc in self.procs.items():
            if proc.poll() is not None:
                return f"{name} exited: {proc.stdout.read()}"
        return None

    def close(self) -> None:
        for proc in self.procs.values():
            proc.terminate()
        for proc in self.procs.values():
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
        self.pty.stop()


def _process_cpu() -> dict[int, tuple[str, int, float]]:
    """{pid: (name, parent pid, CPU seconds)} of every process on the machine."""
    tick = os.sysconf("SC_CLK_TCK")
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            head, rest = (entry / "stat").read_text().rsplit(")", 1)
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        fields = rest.split()
        name = head.split("(", 1)[1]
        for part in cmdline[:3]:  # a node's console script names it better than "python"
            base = os.path.basename(part.decode(errors="replace"))
            if base.endswith("_node") or base in ("operator_station", "stm32_sim"):
                name = base
        found[int(entry.name)] = (name, int(fields[1]), (int(fields[11]) + int(fields[12])) / tick)
    return found


def cpu_shares(before: dict, after: dict, root: int, seconds: float) -> list[tuple[str, float]]:
    """Each descendant of ``root`` (and chromium's, this process's children): its share of
    one core between the two snapshots, by name, largest first."""
    family, changed = {root, os.getpid()}, True
    while changed:
        changed = False
        for pid, (_, parent, _) in after.items():
            if parent in family and pid not in family:
                family.add(pid)
                changed = True
    shares: dict[str, float] = {}
    for pid in family - {os.getpid()}:
        if pid in after:
            name, _, used = after[pid]
            used -= before.get(pid, (name, 0, 0.0))[2]
            key = "chromium" if "chrom" in name else name
            shares[key] = shares.get(key, 0.0) + used / seconds
    return sorted(((n, v) for n, v in shares.items() if v >= 0.005), key=lambda kv: -kv[1])


def executor_list(parser: argparse.ArgumentParser, value: str) -> list[str]:
    """The comma-separated --executor value of bench_latency and bench_station, checked."""
    executors = [v.strip() for v in value.split(",") if v.strip()]
    if not executors or any(e not in EXECUTORS for e in executors):
        parser.error(f"--executor: {' and/or '.join(EXECUTORS)}, got {value!r}")
    return executors


def measure(setup: str, hogs: int, count: int, executor: str = DEFAULT_EXECUTOR) -> dict[str, list[float]] | None:
    from morphoarms_ros.hand_scripts import gesture_trajectory
    from morphoarms_ros.mocap import OperatorFrame, build_vicon_datagram
    from morphoarms_ros.vocabulary import Mode

    words = ("step_forward", "step_backward")
    gestures = [(1.0 + i * GESTURE_PERIOD, "right", words[i % 2], Mode.LOCOMOTION)
                for i in range(count)]
    frames = gesture_trajectory(gestures, rate=SAMPLE_RATE,
                                duration=2.0 + count * GESTURE_PERIOD)
    tmp = Path(tempfile.mkdtemp(prefix="bench_latency_"))
    frame_log = tmp / "frames.log"
    relay_port = _free_port(socket.SOCK_DGRAM)
    side = (RobotSide if setup == "robot" else BareNodes)(tmp, frame_log, relay_port, executor)
    listener = Listener()
    hog_procs = []
    sends: list[tuple[float, float]] = []  # (monotonic, wall) of each datagram
    try:
        deadline = time.monotonic() + 120
        probe = build_vicon_datagram(0, [("left_glove", None, (0, 0, 0)),
                                         ("right_glove", None, (0, 0, 0))])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            # Start-up: every publisher is there and the bridge's start-up is over (its
            # goal frames reach the simulator).
            while time.monotonic() < deadline and not (
                    listener.ready() and frame_log.exists() and goal_frame_times(frame_log, 0)):
                problem = side.failed()
                if problem:
                    raise RuntimeError(problem)
                sock.sendto(probe, ("127.0.0.1", relay_port))
                time.sleep(0.1)
            if time.monotonic() >= deadline:
                raise RuntimeError("the robot side did not come up within 120 s")
            side.open_page()
            hog_procs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(hogs)]
            time.sleep(2.0)
            listener.clear()
            operator = OperatorFrame(("x", "y", "z"))
            cpu_before = _process_cpu()
            start = time.monotonic()
            for number, frame in enumerate(frames, 1):
                delay = start + frame.t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                payload = build_vicon_datagram(number, [
                    (name, tuple(1000.0 * v for v in operator.to_tracker(p))
                     if (p := frame.position(hand)) else None, (0.0, 0.0, 0.0))
                    for hand, name in (("left", "left_glove"), ("right", "right_glove"))])
                sends.append((time.monotonic(), time.time()))
                sock.sendto(payload, ("127.0.0.1", relay_port))
                if number % int(SAMPLE_RATE * GESTURE_PERIOD * 5) == 0:
                    print(f"  {setup}, {hogs} hogs: {frame.t:.0f} of {frames[-1].t:.0f} s",
                          flush=True)
        time.sleep(1.0)
        shares = cpu_shares(cpu_before, _process_cpu(),
                            side.proc.pid if setup == "robot" else os.getpid(),
                            time.monotonic() - start)
        problem = side.failed()
        if problem:
            raise RuntimeError(problem)
    finally:
        for hog in hog_procs:
            hog.kill()
            hog.wait()
        listener.close()
        side.close()
    with listener.lock:
        heard = {k: list(v) for k, v in listener.heard.items()}
    hops = hop_times(heard, sends, goal_frame_times(frame_log, sends[0][0]))
    recognised = len(heard["gesture"])
    measured = len(hops["end to end"])
    print(f"{setup}, {executor} executor, {hogs} CPU hogs: {count} gestures sent, {recognised} "
          f"recognised, {measured} measured end to end (datagram -> first goal frame at the "
          f"simulator); load average {os.getloadavg()[0]:.1f}")
    print("  % of one core: " + ", ".join(f"{n} {100 * v:.0f}" for n, v in shares if n != "yes")
          + f"; the robot side in all {100 * sum(v for n, v in shares if n != 'yes'):.0f}")
    return hops if measured else None


def print_table(rows: list[tuple[str, dict[str, list[float]]]]) -> None:
    print("\n| hop | " + " | ".join(name for name, _ in rows) + " |")
    print("|---|" + "---:|" * len(rows))
    for hop in HOPS:
        cells = []
        for _, hops in rows:
            values = hops.get(hop) or []
            cells.append(f"{statistics.median(values):.1f} / {_percentile(values, 0.99):.1f} / "
                         f"{max(values):.1f}" if values else "-")
        print(f"| {hop} (p50 / p99 / max, ms) | " + " | ".join(cells) + " |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=40, help="gestures per run (default 40)")
    parser.add_argument("--quick", action="store_true", help="8 gestures per run")
    parser.add_argument("--setup", choices=("robot", "bare", "both"), default="robot",
                        help="the whole robot side (default), the four nodes alone, or both")
    parser.add_argument("--hogs", default="0,2",
                        help="comma-separated numbers of CPU hogs, one run each (default 0,2)")
    parser.add_argument("--executor", default=DEFAULT_EXECUTOR,
                        help="comma-separated executors of the nodes, single and/or events, "
                             f"one run each (default {DEFAULT_EXECUTOR})")
    args = parser.parse_args(argv)
    if args.quick:
        args.count = 8
    if not 4 <= args.count <= 2000:
        parser.error("--count must be between 4 and 2000")
    try:
        hog_counts = [int(v) for v in args.hogs.split(",")]
    except ValueError:
        parser.error(f"--hogs must be comma-separated whole numbers, got {args.hogs!r}")
    if not hog_counts or any(not 0 <= n <= 16 for n in hog_counts):
        parser.error("--hogs: each number must be between 0 and 16")
    executors = executor_list(parser, args.executor)
    setups = ("robot", "bare") if args.setup == "both" else (args.setup,)
    rows = []
    for setup in setups:
        for hogs in hog_counts:
            for executor in executors:
                try:
                    hops = measure(setup, hogs, args.count, executor)
                except RuntimeError as exc:
                    print(f"{setup}, {executor}, {hogs} hogs: {exc}", file=sys.stderr)
                    return 1
                if hops is None:
                    return 1
                rows.append((f"{setup}, {executor}, {hogs} hogs", hops))
    print_table(rows)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
