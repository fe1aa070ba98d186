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
- the cores alone: each core (gesture stage, gait loop, bridge link, STM32 sim, report
  builder) fed, in this process, the calls it got in a core replay of the 7:34 bag; with
  the start-up and the reading, the least a core replay can take whatever composes them;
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
import copy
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


#: The cores a core replay composes, by their CorePipeline attribute.
CORES = (("gesture", "gesture stage"), ("gait", "gait loop"), ("bridge", "bridge link"),
         ("stm32", "STM32 sim"), ("builder", "report builder"))


class _CallLog:
    """Stands in for one core during a replay: forwards everything, and writes each call
    it gets and each attribute set on it into ``journal`` (shared by the cores, so it
    keeps the replay's order), the arguments copied as they were then."""

    def __init__(self, target, attribute: str, journal: list) -> None:
        object.__setattr__(self, "_target", target)
        object.__setattr__(self, "_attribute", attribute)
        object.__setattr__(self, "_journal", journal)

    def __getattr__(self, name):
        value = getattr(self._target, name)
        if not callable(value):
            return value
        attribute, journal = self._attribute, self._journal

        def logged(*args, **kwargs):
            journal.append((attribute, name, copy.deepcopy(args), copy.deepcopy(kwargs)))
            return value(*args, **kwargs)
        return logged

    def __setattr__(self, name, value) -> None:
        self._journal.append((self._attribute, None, (name, copy.deepcopy(value)), {}))
        setattr(self._target, name, value)


def _feed(cores: dict, journal: list) -> float:
    """Seconds to make the calls of ``journal`` (as _CallLog keeps them) on ``cores``
    ({attribute: core}; a call to a core not in it is left out), in order."""
    bound = [(getattr(cores[attribute], name), args, kwargs) if name is not None
             else (setattr, (cores[attribute], *args), kwargs)
             for attribute, name, args, kwargs in journal if attribute in cores]
    t0 = time.perf_counter()
    for function, args, kwargs in bound:
        function(*args, **kwargs)
    return time.perf_counter() - t0


def core_floor(bag: Path, repeats: int = 3) -> dict[str, tuple[float, int]]:
    """{what: (seconds, calls)}, in this process, best of ``repeats``: "read", the bag's
    poses read and decoded as core mode reads them; per core attribute, that core alone
    (a fresh one each time) fed the calls it got in a core replay of the bag; "all", the
    fresh cores fed all those calls in the replay's order, interleaved as they ran;
    "loop", what _feed itself costs, on as many calls to a method that does nothing."""
    from morphoarms_ros import topics
    from morphoarms_ros.mocap.pose_cdr import decode_pose_fast
    from morphoarms_ros.session import core_replay
    from morphoarms_ros.session.bags import SessionBag

    journal: list = []
    logged_cores: dict = {}
    original_init = core_replay.CorePipeline.__init__

    def logged_init(pipeline, *args, **kwargs):
        original_init(pipeline, *args, **kwargs)
        for attribute, _ in CORES:
            logged_cores[attribute] = getattr(pipeline, attribute)
            setattr(pipeline, attribute, _CallLog(logged_cores[attribute], attribute, journal))

    core_replay.CorePipeline.__init__ = logged_init
    try:
        logged = core_replay.replay_core(bag, trace=False).report
    finally:
        core_replay.CorePipeline.__init__ = original_init
    if logged != core_replay.replay_core(bag, trace=False).report:
        raise AssertionError("the replay with its cores' calls logged made another report")
    settings = core_replay.settings_for_bag(bag)

    def fresh_cores() -> dict:
        pipeline = core_replay.CorePipeline(settings, trace=False)
        return {attribute: getattr(pipeline, attribute) for attribute, _ in CORES}

    def fed(only: tuple[str, ...]) -> float:
        cores = {a: c for a, c in fresh_cores().items() if a in only}
        seconds = _feed(cores, journal)
        for attribute, core in cores.items():
            if _work_done(core) != _work_done(logged_cores[attribute]):
                raise AssertionError(f"the {attribute} core fed its calls did other work")
        return seconds

    out: dict[str, tuple[float, int]] = {}
    reads = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        with SessionBag(bag) as reader:
            for message in reader.messages(topics.HAND_POSE.values()):
                decode_pose_fast(message.raw)
        reads.append(time.perf_counter() - t0)
    out["read"] = (min(reads), 0)
    every = tuple(attribute for attribute, _ in CORES)
    for attribute in every:
        count = sum(1 for entry in journal if entry[0] == attribute)
        out[attribute] = (min(fed((attribute,)) for _ in range(repeats)), count)
    out["all"] = (min(fed(every) for _ in range(repeats)), len(journal))
    nothing = [("nothing", "call", (0.0,), {})] * len(journal)
    out["loop"] = (min(_feed({"nothing": _Nothing()}, nothing) for _ in range(repeats)),
                   len(journal))
    return out


def _work_done(core) -> object:
    """What a core has to show for its work (counters, the body's path, the latest
    status), to compare two runs of it."""
    from firmware_bridge.link import BridgeCore
    from firmware_bridge.stm32_sim import Stm32Sim
    from morphoarms_ros.gait.engine import GaitLoop
    from morphoarms_ros.gestures import HANDS, GestureStage

    if isinstance(core, GestureStage):
        return [core.recognizer.counters(hand) for hand in HANDS]
    if isinstance(core, GaitLoop):
        return core.body.pose, core.body.path_length, core.body.slip
    if isinstance(core, BridgeCore):
        return core.stats
    if isinstance(core, Stm32Sim):
        return core.counts
    return core.last_status  # the report builder


class _Nothing:
    def call(self, *args) -> None:
        pass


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
        walls, fastest = {}, {}
        for length, bag in bags.items():
            runs = [run_cli(["replay", str(bag), "--mode", "core", "--json",
                             str(tmp / f"core_{length:.0f}_{i}.json"), "--quiet"])
                    for i in range(3)]
            wall = walls[length] = _median(runs, 0)
            fastest[length] = min(r[0] for r in runs)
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
        startup = min(r[0] for r in start)
        floor = core_floor(bags[short])
        cores = sum(floor[attribute][0] for attribute, _ in CORES)
        print(f"the cores alone, {short:.0f} s session, fed in this process the calls they got "
              f"in a core replay (best of 3; feeding costs {floor['loop'][0]:.2f} s of each "
              f"figure):")
        for attribute, name in CORES:
            seconds, count = floor[attribute]
            print(f"  {name:<15} {seconds:5.2f} s  {count:6d} calls, alone")
        print(f"  sum {cores:.2f} s; all five fed interleaved, in the replay's order: "
              f"{floor['all'][0]:.2f} s")
        least = startup + floor["read"][0] + floor["all"][0]
        print(f"  with start-up ({startup:.2f} s, the 1 s bag) and reading and decoding the "
              f"poses ({floor['read'][0]:.2f} s in-process), however they are composed a core "
              f"replay takes at least {least:.2f} s = {short / least:.0f}x real time; core "
              f"mode took {fastest[short]:.2f} s, {fastest[short] - least:.2f} s more (the "
              f"composition's own work). Best of 3 throughout: this host's noise only adds")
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
