"""Gait benchmarks: time to plan each primitive (aim: < 5 ms, so the robot reacts at once)
and the period jitter of gait_node's 50 Hz control loop (p99).

    .venv/bin/python benchmarks/bench_gait.py [--quick]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from morphoarms_ros.gait import GaitConfig, GaitEngine, start_pose  # noqa: E402
from morphoarms_ros.gait.engine import VALID_COMMANDS  # noqa: E402
from morphoarms_ros.vocabulary import COMMANDS, Mode  # noqa: E402

PLAN_BUDGET_MS = 5.0


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def bench_planning(repeats: int) -> bool:
    config = GaitConfig.from_files()
    engine = GaitEngine(config)
    print(f"planning, {repeats} runs each (ms): median p99 max")
    worst = 0.0
    for word in COMMANDS:
        for mode in (Mode.LOCOMOTION, Mode.MANIPULATION):
            if word not in VALID_COMMANDS[mode] or word == "cancel_rotation":
                continue
            pose = start_pose(config, mode)
            runs = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                engine.plan(word, mode, pose)
                runs.append((time.perf_counter() - t0) * 1e3)
            worst = max(worst, max(runs))
            print(f"  {word:16s} {mode.label:12s} {statistics.median(runs):6.3f} "
                  f"{percentile(runs, 99):6.3f} {max(runs):6.3f}")
    # cancel_rotation plans from a rotation stopped half-way.
    rotation, _ = engine.plan("rotate_left", Mode.LOCOMOTION, start_pose(config, Mode.LOCOMOTION))
    pose = rotation.sample(rotation.duration * 0.4)
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        engine.plan("cancel_rotation", Mode.LOCOMOTION, pose)
        runs.append((time.perf_counter() - t0) * 1e3)
    worst = max(worst, max(runs))
    print(f"  {'cancel_rotation':16s} {'locomotion':12s} {statistics.median(runs):6.3f} "
          f"{percentile(runs, 99):6.3f} {max(runs):6.3f}")
    ok = worst < PLAN_BUDGET_MS
    print(f"  slowest plan {worst:.3f} ms: {'within' if ok else 'OVER'} the {PLAN_BUDGET_MS} ms budget")
    return ok


def bench_gait_types(repeats: int) -> None:
    """A step from stance on every gait type: what a command waits for before it moves."""
    from morphoarms_ros.gait.config import GAIT_TYPES

    print(f"step_forward from stance per gait type, {repeats} runs each (ms): median p99 max")
    shipped = GaitConfig.from_files()
    for gait_type in GAIT_TYPES:
        config = GaitConfig.from_params({**shipped.params, "gait.type": gait_type})
        engine = GaitEngine(config)
        pose = start_pose(config, Mode.LOCOMOTION)
        runs = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            engine.plan("step_forward", Mode.LOCOMOTION, pose)
            runs.append((time.perf_counter() - t0) * 1e3)
        print(f"  {gait_type:16s} {statistics.median(runs):7.2f} {percentile(runs, 99):7.2f} "
              f"{max(runs):7.2f}")


def bench_control_loop(seconds: float) -> None:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from morphoarms_ros.nodes.gait_node import GaitNode

    class TimedGaitNode(GaitNode):
        """Records each control tick's wall time and keeps the robot stepping."""

        def __init__(self, **kwargs):
            self.ticks: list[float] = []
            self.work: list[float] = []
            super().__init__(**kwargs)

        def _tick(self) -> None:
            start = time.perf_counter()
            self.ticks.append(start)
            if not self.engine.busy(self._now()):
                self.engine.command("step_forward", self._now())
            super()._tick()
            self.work.append(time.perf_counter() - start)

    context = rclpy.Context()
    rclpy.init(context=context)
    node = TimedGaitNode(context=context)
    node.get_logger().set_level(40)  # errors only: no per-command info lines
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    time.sleep(seconds)
    executor.shutdown()
    thread.join(timeout=5)
    ticks, work = node.ticks[5:], node.work[5:]
    node.destroy_node()
    context.try_shutdown()
    periods = [(b - a) * 1e3 for a, b in zip(ticks, ticks[1:])]
    jitter = [abs(p - 20.0) for p in periods]
    print(f"control loop at 50 Hz for {seconds:.0f} s ({len(periods)} periods, robot stepping):")
    print(f"  period mean {statistics.mean(periods):.3f} ms, min {min(periods):.3f}, max {max(periods):.3f}")
    print(f"  jitter |period - 20 ms|: median {statistics.median(jitter):.3f} ms, "
          f"p99 {percentile(jitter, 99):.3f} ms, max {max(jitter):.3f} ms")
    print(f"  tick work: median {statistics.median(work) * 1e3:.3f} ms, "
          f"p99 {percentile(work, 99) * 1e3:.3f} ms")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer runs, a short control-loop test")
    args = parser.parse_args()
    ok = bench_planning(20 if args.quick else 200)
    bench_gait_types(5 if args.quick else 30)
    bench_control_loop(3.0 if args.quick else 20.0)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
