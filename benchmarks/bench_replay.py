#!/usr/bin/env python3
"""Replay speed as a user runs it, and bag read throughput.

Sessions as long as the paper's mean experiment (7:34) and four times that (30:16), both
hands at 100 Hz, the task scripted at the paper's durations (time_scale 1), are written
to temporary bags; then, each a process started as a user types it (start-up included,
peak RSS from the kernel, wall time and the child's CPU time):

- the floor: a process that only reads the hand poses of the 7:34 bag and decodes them
  (SessionBag.messages and decode_pose_fast, what core mode reads with), start-up
  included;
- ``morphoarms replay BAG --mode core --json r.json`` on both: real-time factor (aim
  > 300x on 7:34) beside the floor's, the cost ratio 30:16 / 7:34 (aim <= 4.4, linear),
  peak RSS (aim < 80 MB at 30:16);
- ``morphoarms replay BAG --mode ros --json r.json`` (lockstep) on 7:34: real-time factor
  (aim > 20x) and whether its report equals core mode's byte for byte;
- ``morphoarms replay`` of a 1 s bag: the start-up cost; ``morphoarms --help``: the
  parser's, which every command pays first;
- bag reading: raw messages/s and decoded poses/s (our fast path and the rosbags
  typestore), mcap and sqlite3, in-process.

The processes run with Python's bytecode cache as a user's shell has it
(PYTHONDONTWRITEBYTECODE is dropped for them: with it, every start compiles the modules
again, some 0.3 s), after one unmeasured run that writes the cache.

    .venv/bin/python benchmarks/bench_replay.py [--quick] [--no-ros] [--no-read]

``--quick`` uses 120 s and 480 s sessions.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 1))

PAPER_SESSION_S = 7 * 60 + 34


def session_gestures(length: float):
    from morphoarms_ros.session.scripted import task_session_gestures

    return task_session_gestures(length)


def write_session(folder: Path, length: float, storage: str) -> Path:
    from morphoarms_ros.session.scripted import write_scripted_session

    return write_scripted_session(folder / f"session_{storage}", session_gestures(length),
                                  rate=100.0, duration=length, storage=storage, noise=0.001)


def bench_read(bag: Path, repeats: int) -> dict[str, float]:
    from morphoarms_ros.session.bags import SessionBag
    from morphoarms_ros.mocap.pose_cdr import decode_pose_fast

    raw, fast, full = [], [], []
    count = 0
    for _ in range(repeats):
        with SessionBag(bag) as reader:
            t0 = time.perf_counter()
            messages = list(reader.messages())
            raw.append(time.perf_counter() - t0)
            count = len(messages)
            t0 = time.perf_counter()
            for m in messages:
                decode_pose_fast(m.raw)
            fast.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            for m in messages[:20000]:
                reader.decode(m)
            full.append((time.perf_counter() - t0) * count / min(count, 20000))
    return {"messages": count, "raw": count / statistics.median(raw),
            "fast": count / statistics.median(fast), "typestore": count / statistics.median(full)}


def _peak_rss_mb(pid: int) -> float | None:
    """VmHWM of the process: its peak RSS since its last exec (ru_maxrss of a child would
    also count the pages of this benchmark's process it was forked from)."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


#: The floor: what core mode does to read the poses, and nothing else.
FLOOR = """
import sys
from morphoarms_ros import topics
from morphoarms_ros.mocap.pose_cdr import decode_pose_fast
from morphoarms_ros.session.bags import SessionBag
with SessionBag(sys.argv[1]) as bag:
    for message in bag.messages(topics.HAND_POSE.values()):
        decode_pose_fast(message.raw)
"""


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def run_process(command: list[str]) -> tuple[float, float, float, int]:
    """(wall seconds, CPU seconds, peak RSS in MB, exit code) of ``command`` as a process."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=_child_env())
    peak = 0.0
    while proc.poll() is None:
        peak = max(peak, _peak_rss_mb(proc.pid) or 0.0)
        time.sleep(0.02)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    err = proc.stderr.read().decode() if proc.stderr else ""
    if proc.returncode:
        print(f"  {' '.join(command)} failed ({proc.returncode}): {err.strip()[-500:]}")
    return wall, cpu, peak, proc.returncode


def run_cli(args: list[str]) -> tuple[float, float, float, int]:
    """(wall seconds, CPU seconds, peak RSS in MB, exit code) of ``morphoarms ARGS``."""
    return run_process([str(Path(sys.executable).parent / "morphoarms"), *args])


def _median(runs, index: int) -> float:
    return statistics.median(r[index] for r in runs)


def _same_but_mode(ros: Path, core: Path) -> bool:
    """The lockstep report's bytes equal core mode's but for its mode."""
    return ros.read_bytes().replace(b'"mode": "ros"', b'"mode": "core"', 1) == core.read_bytes()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="120 s and 480 s sessions")
    parser.add_argument("--no-ros", action="store_true", help="skip the lockstep figure")
    parser.add_argument("--no-read", action="store_true", help="skip the bag read figures")
    args = parser.parse_args(argv)
    short = 120.0 if args.quick else float(PAPER_SESSION_S)
    lengths = (short, 4 * short)

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        bags = {length: write_session(tmp / f"{length:.0f}", length, "mcap")
                for length in lengths}
        print(f"sessions: {', '.join(f'{x:.0f} s' for x in lengths)}, both hands at 100 Hz, "
              f"the task at the paper's durations; bags written in "
              f"{time.perf_counter() - t0:.1f} s")
        if not args.no_read:
            sqlite = write_session(tmp / "sqlite", short, "sqlite3")
            for storage, bag in (("mcap", bags[short]), ("sqlite3", sqlite)):
                r = bench_read(bag, 3)
                print(f"read {storage:<8} {r['messages']} msgs: raw {r['raw'] / 1e3:7.0f} k "
                      f"msg/s, fast pose decode {r['fast'] / 1e3:6.0f} k/s, "
                      f"typestore decode {r['typestore'] / 1e3:5.0f} k/s")
        bag = bags[short]
        run_cli(["replay", str(bag), "--quiet", "--json", str(tmp / "warm.json")])  # the cache
        floor = [run_process([sys.executable, "-c", FLOOR, str(bag)]) for _ in range(3)]
        floor_wall = _median(floor, 0)
        print(f"floor, {short:5.0f} s session: read and decode the poses as a process: "
              f"{floor_wall:6.2f} s wall = {short / floor_wall:5.0f}x real time, "
              f"{_median(floor, 1):5.2f} s CPU (median of 3, start-up included)")
        walls = {}
        for length, bag in bags.items():
            runs = [run_cli(["replay", str(bag), "--mode", "core", "--json",
                             str(tmp / f"core_{length:.0f}_{i}.json"), "--quiet"])
                    for i in range(3)]
            wall = walls[length] = _median(runs, 0)
            print(f"core mode, {length:5.0f} s session: {wall:6.2f} s wall = "
                  f"{length / wall:5.0f}x real time, {_median(runs, 1):5.2f} s CPU, peak RSS "
                  f"{max(r[2] for r in runs):4.0f} MB (median of 3 processes, start-up "
                  f"included)" + (f"; {wall / floor_wall:.1f} x the floor" if length == short
                                  else ""))
        print(f"cost ratio {lengths[1]:.0f} s / {lengths[0]:.0f} s: "
              f"{walls[lengths[1]] / walls[lengths[0]]:.2f} (4.0 is linear)")
        one_s = write_session(tmp / "one", 1.0, "mcap")
        start = [run_cli(["replay", str(one_s), "--quiet", "--json", str(tmp / f"one_{i}.json")])
                 for i in range(3)]
        print(f"start-up: morphoarms replay of a 1 s bag: {_median(start, 0):.2f} s wall, "
              f"{_median(start, 1):.2f} s CPU (median of 3)")
        helps = [run_cli(["--help"]) for _ in range(5)]
        print(f"start-up: morphoarms --help (the parser every command builds first): "
              f"{_median(helps, 0):.2f} s wall, {_median(helps, 1):.2f} s CPU (median of 5)")
        if not args.no_ros:
            out = tmp / "ros.json"
            wall, cpu, rss, code = run_cli(["replay", str(bags[short]), "--mode", "ros",
                                            "--json", str(out), "--quiet"])
            same = code == 0 and _same_but_mode(out, tmp / f"core_{short:.0f}_0.json")
            print(f"lockstep ros mode, {short:.0f} s session: {wall:.1f} s wall = "
                  f"{short / wall:.1f}x real time, {cpu:.1f} s CPU (one process, start-up "
                  f"included), peak RSS {rss:.0f} MB; report equal to core mode's byte for "
                  f"byte: {same}")
    return 0





if __name__ == "__main__":
    sys.exit(main())
