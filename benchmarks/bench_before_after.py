#!/usr/bin/env python3
"""The replays a user waits on, timed for two checkouts side by side in one run.

The 7:34 session of bench_replay.py (both hands at 100 Hz, the paper's task at its
durations) is written once; then each command, as the user types it (a process, default
options, start-up included), runs alternately with the ``morphoarms`` of this checkout's
venv and the one of ``--before`` (another checkout's venv ``bin`` folder), ``--runs``
times each:

    morphoarms replay BAG --mode core --json R
    morphoarms replay BAG --mode ros --json R      (lockstep)
    morphoarms replay BAG --physics --json R       (the MuJoCo twin at 1 ms)

It prints wall and CPU seconds, real-time factors, the load average before each run, and
which top-level fields of the two checkouts' reports differ (none: the same report; its
``source`` path is set aside).

    scripts/ros-env.sh .venv/bin/python benchmarks/bench_before_after.py \\
        --before ../old/.venv/bin [--runs 2] [--only core,ros,physics]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_replay import PAPER_SESSION_S, write_session  # noqa: E402

MODES = {"core": ["--mode", "core"], "ros": ["--mode", "ros"], "physics": ["--physics"]}


def timed(morphoarms: Path, bag: Path, mode: str, out: Path) -> tuple[float, float]:
    """Wall and CPU seconds of one replay process."""
    command = [str(morphoarms), "replay", str(bag), *MODES[mode], "--json", str(out), "--quiet"]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    result = subprocess.run(command, capture_output=True, text=True, env=env)
    wall = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} exited {result.returncode}: {result.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def comparable(path: Path) -> dict:
    report = json.loads(path.read_text())
    report.pop("source", None)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True,
                        help="the bin folder of the other checkout's venv (its morphoarms)")
    parser.add_argument("--runs", type=int, default=2, help="runs per checkout and mode (default 2)")
    parser.add_argument("--only", default="core,ros,physics",
                        help="comma-separated modes: core, ros, physics (default all)")
    args = parser.parse_args(argv)
    old = args.before / "morphoarms"
    new = Path(sys.executable).parent / "morphoarms"
    if not (old.is_file() and os.access(old, os.X_OK)):
        parser.error(f"--before: {old} is not an executable morphoarms")
    if not 1 <= args.runs <= 20:
        parser.error("--runs must be between 1 and 20")
    modes = [m.strip() for m in args.only.split(",") if m.strip()]
    unknown = [m for m in modes if m not in MODES]
    if unknown or not modes:
        parser.error(f"--only: unknown mode(s) {', '.join(unknown) or '(none)'}; "
                     f"choose from {', '.join(MODES)}")
    length = float(PAPER_SESSION_S)
    with tempfile.TemporaryDirectory() as tmp:
        bag = write_session(Path(tmp), length, "mcap")
        print(f"{length:.0f} s session; before = {old}, after = {new}; {os.cpu_count()} cores\n")
        print("| command | checkout | run | load before | wall (s) | real time, wall | CPU (s) |")
        print("|---|---|---:|---:|---:|---:|---:|")
        summary = {}
        for mode in modes:
            reports = {}
            for run in range(1, args.runs + 1):
                for name, exe in (("before", old), ("after", new)):
                    load = os.getloadavg()[0]
                    out = Path(tmp) / f"{mode}_{name}_{run}.json"
                    wall, cpu = timed(exe, bag, mode, out)
                    summary.setdefault((mode, name), []).append((wall, cpu))
                    reports[name] = out
                    print(f"| replay {' '.join(MODES[mode])} | {name} | {run} | {load:.2f} | "
                          f"{wall:.2f} | {length / wall:.0f}x | {cpu:.2f} |", flush=True)
            a, b = comparable(reports["before"]), comparable(reports["after"])
            summary[(mode, "same")] = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
        print()
        for mode in modes:
            walls = {name: statistics.median(w for w, _ in summary[(mode, name)])
                     for name in ("before", "after")}
            print(f"replay {' '.join(MODES[mode])}: median wall {walls['before']:.2f} s "
                  f"({length / walls['before']:.0f}x) before, {walls['after']:.2f} s "
                  f"({length / walls['after']:.0f}x) after; report fields that differ: "
                  f"{', '.join(summary[(mode, 'same')]) or 'none'}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
