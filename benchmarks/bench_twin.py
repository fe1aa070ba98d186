#!/usr/bin/env python3
"""Physics replay speed and time-step convergence.

The paper-length session of bench_replay.py (7:34, both hands at 100 Hz, the task at the
paper's durations) is written to a temporary bag; then:

- speed: ``morphoarms replay BAG --physics --json R`` as a process (what the user types:
  default options, start-up included), ``--runs`` times; wall and CPU time, the real-time
  ratio of each, and the load average of the machine before each run (aim > 40x wall);
- MuJoCo's floor for this model, no Python in the loop, at the default time step: the
  robot standing (``mj_step(m, d, nstep=N)``) and the session's own control sequence (the
  goals the twin's servos got in the replay, step by step) through ``mujoco.rollout``;
  CPU time per step and the real-time ratio of each, beside the replay's;
- a study of ``--sessions`` sessions (default 10, the same bag) replayed with physics as
  one process, one session after another, then in a pool of every core (one twin per
  process, ``morphoarms_ros.twin.replay.physics_reports``): wall and CPU, the speed-up;
- convergence: the same replay in process at the default time step and at half of it,
  and how much the figures of the physics report change (aim < 2 %); ``--finer`` adds a
  quarter of the default step.

    scripts/ros-env.sh .venv/bin/python benchmarks/bench_twin.py [--quick] [--runs N] [--finer]
                                                                 [--sessions N]

``--quick`` uses a session of one round of the task (about 135 s).
"""
from __future__ import annotations

import argparse
import json
import math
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

from morphoarms_ros.description.mjcf import DEFAULT_TIMESTEP  # noqa: E402


def replay_process(bag: Path, out: Path) -> tuple[float, float, dict]:
    """Wall and CPU seconds of ``morphoarms replay BAG --physics`` and its physics report."""
    command = [str(Path(sys.executable).parent / "morphoarms"), "replay", str(bag), "--physics",
               "--json", str(out)]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    result = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if result.returncode not in (0, 3):
        raise SystemExit(f"replay failed ({result.returncode}): {result.stderr.strip()}")
    return elapsed, cpu, json.loads(out.read_text())["physics"]


def pool_process(bags: list[Path], jobs: int) -> tuple[float, float]:
    """Wall and CPU seconds (the process and its workers) of a process that replays
    ``bags`` with physics through physics_reports in ``jobs`` processes."""
    code = ("import os, sys; os.environ.setdefault('MUJOCO_GL', 'disable'); "
            "from morphoarms_ros.twin.replay import physics_reports; "
            "physics_reports(sys.argv[2:], jobs=int(sys.argv[1]))")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    result = subprocess.run([sys.executable, "-c", code, str(jobs), *map(str, bags)],
                            capture_output=True, text=True)
    elapsed = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise SystemExit(f"pooled replay failed ({result.returncode}): {result.stderr.strip()}")
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def recorded_controls(bag: Path):
    """The replay of ``bag`` in process with its twin's goals recorded: the twin's MuJoCo
    state before the first step, its goals before each step (steps x actuators) and its
    own figure of the replay's CPU seconds."""
    import mujoco
    import numpy as np

    from morphoarms_ros.session.core_replay import replay_core
    from morphoarms_ros.twin.replay import PhysicsRun

    run = PhysicsRun()
    twin = run.twin
    m, d = twin.model, twin.data
    state = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    warmstart = d.qacc_warmstart.copy()
    changes = [(0, d.ctrl.copy())]
    set_goals = twin.set_target_vector

    def recording(goals) -> None:
        set_goals(goals)
        changes.append((twin.steps, d.ctrl.copy()))

    twin.set_target_vector = recording
    torque = twin.set_torque

    def torque_kept_on(on: bool) -> None:
        if not on:  # mujoco.rollout gives goals, not gains: the floor assumes torque on
            raise SystemExit("the bench's session turns torque off: no rollout floor")
        torque(on)

    twin.set_torque = torque_kept_on
    start = time.process_time()
    replay_core(bag, physics=run, trace=False)
    cpu = time.process_time() - start
    controls = np.empty((twin.steps, m.nu))
    for (step, ctrl), following in zip(changes, [*changes[1:], (twin.steps, None)]):
        controls[step:following[0]] = ctrl
    return state, warmstart, controls, cpu


def floor_figures(bag: Path, length: float) -> None:
    """MuJoCo alone on this model (see the module's docstring), printed beside the replay."""
    import mujoco
    import numpy as np
    from mujoco import rollout

    from morphoarms_ros.twin.physics import Twin

    state, warmstart, controls, replay_cpu = recorded_controls(bag)
    twin = Twin()
    m, d = twin.model, twin.data
    standing = 20000
    start = time.process_time()
    mujoco.mj_step(m, d, nstep=standing)
    stand_us = (time.process_time() - start) / standing * 1e6
    data = mujoco.MjData(m)
    chunk = 20000  # rollout returns every step's state: a chunk at a time
    start = time.process_time()
    for first in range(0, len(controls), chunk):
        states, _ = rollout.rollout(m, data, state, controls[first:first + chunk],
                                    initial_warmstart=warmstart)
        state, warmstart = states[0, -1], data.qacc_warmstart.copy()
    rollout_cpu = time.process_time() - start
    steps = len(controls)
    dt = m.opt.timestep
    print(f"\nMuJoCo's floor at dt {dt * 1e3:g} ms (CPU time, no Python in the loop), "
          f"load average {os.getloadavg()[0]:.2f}:\n")
    print("| what | steps | CPU per step | real time per CPU s |")
    print("|---|---:|---:|---:|")
    print(f"| mj_step(nstep={standing}), standing in the stance | {standing} | "
          f"{stand_us:.1f} us | {1e6 * dt / stand_us:.1f}x |")
    print(f"| mujoco.rollout of the session's own goals | {steps} | "
          f"{rollout_cpu / steps * 1e6:.1f} us | {steps * dt / rollout_cpu:.1f}x |")
    print(f"| the replay in process (replay_core with the twin) | {steps} | "
          f"{replay_cpu / steps * 1e6:.1f} us | {length / replay_cpu:.1f}x |")
    print(f"\nthe replay takes {replay_cpu / rollout_cpu:.2f}x the CPU of the rollout floor")


def figures(physics: dict) -> dict[str, float]:
    """The report's figures that the convergence check compares (those of docs/twin.md)."""
    primitives = physics["primitives"]
    steps = [p for p in primitives if p["name"].startswith("step_")]
    turns = [p for p in primitives if p["name"].startswith("rotate_")]
    final = physics["final_body_pose"]
    peaks = physics["peak_torque_ratio"]
    margin = physics["min_stability_margin_m"]

    def peak(kind: str) -> float:
        return max(v for k, v in peaks.items() if k.endswith(kind))

    def mean(values) -> float:  # nan when the session has no such primitive
        values = list(values)
        return statistics.fmean(values) if values else math.nan

    return {
        "step displacement, mean (m)": mean(math.hypot(p["dx"], p["dy"]) for p in steps),
        "rotation, mean abs(dyaw) (rad)": mean(abs(p["dyaw"]) for p in turns),
        "slip per step, mean (m)": mean(p["slip_m"] for p in steps),
        "min stability margin (m)": math.nan if margin is None else margin,
        "peak torque ratio, upper arms": peak("upper_arm"),
        "peak torque ratio, forearms": peak("forearm"),
        "peak torque ratio, grippers": peak("gripper"),
        "time at stall, all servos (s)": sum(physics["saturated_s"].values()),
        "final distance from start (m)": math.hypot(final["x"] - 2.0, final["y"] - 1.0),
        "slip, all feet (m)": sum(physics["slip_m"].values()),
    }


def change_percent(value: float, reference: float) -> float:
    return abs(value - reference) / max(abs(reference), 1e-12) * 100


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one round of the task")
    parser.add_argument("--runs", type=int, default=3, help="replays as a process (default 3)")
    parser.add_argument("--sessions", type=int, default=10,
                        help="sessions of the pooled study (default 10; 0 skips it)")
    parser.add_argument("--finer", action="store_true",
                        help="convergence also at a quarter of the default time step")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    if args.sessions < 0:
        parser.error("--sessions must be 0 or more")
    if args.quick:
        from morphoarms_ros.session.scripted import task_round

        length = float(math.ceil(task_round()[1] + 8.0))  # the round starts at 2 s; run-on
    else:
        length = float(PAPER_SESSION_S)
    from morphoarms_ros.twin.replay import replay_physics

    with tempfile.TemporaryDirectory() as tmp:
        bag = write_session(Path(tmp), length, "mcap")
        print(f"physics replay of a {length:.0f} s session as a process "
              f"(morphoarms replay BAG --physics --json R), {os.cpu_count()} cores:\n")
        print("| run | load average before | wall (s) | real time, wall | CPU (s) | real time per CPU s |")
        print("|---:|---:|---:|---:|---:|---:|")
        walls, cpus = [], []
        for run in range(1, args.runs + 1):
            load = os.getloadavg()[0]
            out = Path(tmp) / f"report_{run}.json"
            elapsed, cpu, _ = replay_process(bag, out)
            walls.append(elapsed)
            cpus.append(cpu)
            print(f"| {run} | {load:.2f} | {elapsed:.1f} | {length / elapsed:.1f}x | {cpu:.1f} | "
                  f"{length / cpu:.1f}x |", flush=True)
        best, median = min(walls), statistics.median(walls)
        print(f"\nwall: best {best:.1f} s = {length / best:.1f}x, median {median:.1f} s = "
              f"{length / median:.1f}x real time (aim > 40x); CPU: best {min(cpus):.1f} s = "
              f"{length / min(cpus):.1f}x, median {statistics.median(cpus):.1f} s = "
              f"{length / statistics.median(cpus):.1f}x; load average now {os.getloadavg()[0]:.2f}")

        floor_figures(bag, length)
        if args.sessions:
            bags = [bag] * args.sessions
            jobs = os.cpu_count() or 1
            print(f"\n{args.sessions} sessions of {length:.0f} s replayed with physics, as one "
                  f"process each way, {jobs} cores:\n")
            print("| processes | load average before | wall (s) | CPU (s) | sessions per minute |")
            print("|---:|---:|---:|---:|---:|")
            walls = {}
            for pool in (1, jobs):
                load = os.getloadavg()[0]
                walls[pool], cpu = pool_process(bags, pool)
                print(f"| {pool} | {load:.2f} | {walls[pool]:.1f} | {cpu:.1f} | "
                      f"{args.sessions / walls[pool] * 60:.1f} |", flush=True)
            print(f"\nspeed-up of the pool of {jobs}: {walls[1] / walls[jobs]:.2f}x wall "
                  f"(at most {jobs}x: a replay is CPU-bound in one thread)")

        timesteps = [DEFAULT_TIMESTEP, DEFAULT_TIMESTEP / 2] + ([DEFAULT_TIMESTEP / 4] if args.finer else [])
        results = []
        for dt in timesteps:
            start = time.monotonic()
            results.append(figures(replay_physics(bag, timestep=dt).physics))
            print(f"in process at dt {dt * 1e3:g} ms: {time.monotonic() - start:.1f} s wall", flush=True)
    names = [f"dt {dt * 1e3:g} ms" for dt in timesteps]
    header = "| figure | " + " | ".join(names) + " | " + " | ".join(
        f"change {a} -> {b}" for a, b in zip(names, names[1:])) + " |"
    print("\n" + header + "\n|---|" + "---:|" * (2 * len(timesteps) - 1))
    worst = [0.0] * (len(timesteps) - 1)
    for name in results[0]:
        values = [r[name] for r in results]
        changes = [change_percent(a, b) for a, b in zip(values, values[1:])]
        worst = [max(w, c) for w, c in zip(worst, changes)]
        print(f"| {name} | " + " | ".join(f"{v:.4f}" for v in values) + " | "
              + " | ".join(f"{c:.1f} %" for c in changes) + " |")
    for (a, b), w in zip(zip(names, names[1:]), worst):
        print(f"\nlargest change from {a} to {b}: {w:.1f} % (aim < 2 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
