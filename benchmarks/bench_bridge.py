"""Serial bridge benchmarks: codec throughput, bytes per update, end-to-end latency.

    .venv/bin/python benchmarks/bench_bridge.py [--quick]

(run through scripts/ros-env.sh for the latency part, which uses real rclpy.)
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

from firmware_bridge import morphogear, ticks  # noqa: E402
from firmware_bridge.joints import stance_pose  # noqa: E402
from firmware_bridge.link import BridgeConfig  # noqa: E402

CONFIG = BridgeConfig.from_params({})


def rate(function, count: int) -> float:
    start = time.perf_counter()
    for _ in range(count):
        function()
    return count / (time.perf_counter() - start)


def bench_codecs(count: int) -> None:
    goals = stance_pose(0.3)
    mx_values = CONFIG.morphogear.mx_values(goals, CONFIG.limits)
    tick_values = CONFIG.ticks.goal_ticks(goals)
    print("encode (frames/s)")
    print(f"  morphogear 0x01 frame from servo values     {rate(lambda: morphogear.encode_mx(mx_values), count):>10,.0f}")
    print(f"  ticks GOAL frame (16 servos) from ticks     {rate(lambda: ticks.encode_goal(tick_values, 1), count):>10,.0f}")
    per_update = count // 4
    mg_update = rate(lambda: morphogear.encode_goals(goals, CONFIG.morphogear, CONFIG.limits), per_update)
    tk_update = rate(lambda: ticks.encode_goal(CONFIG.ticks.goal_ticks(goals), 1), per_update)
    print(f"  morphogear full update (check+map+2 frames) {mg_update:>10,.0f} updates/s")
    print(f"  ticks full update (check+convert+frame)     {tk_update:>10,.0f} updates/s")

    print("decode (frames/s)")
    streams = {
        "morphogear 0x01 frames": morphogear.encode_mx(mx_values),
        "morphogear acks (5 bytes)": morphogear.reply_ack(1),
        "ticks GOAL frames": ticks.encode_goal(tick_values, 1),
        "ticks STATUS replies": ticks.encode_status(1, 1, 0, [2048] * 16, [0] * 16),
    }
    for name, frame in streams.items():
        decoder_class = morphogear.Decoder if name.startswith("morphogear") else ticks.Decoder
        data = frame * count
        for chunk in (len(data), 64):
            decoder = decoder_class()
            start = time.perf_counter()
            n = 0
            for offset in range(0, len(data), chunk):
                n += len(decoder.feed(data[offset:offset + chunk]))
            elapsed = time.perf_counter() - start
            assert n == count, (name, n)
            label = "one buffer" if chunk == len(data) else f"{chunk}-byte reads"
            print(f"  {name:<28} {label:<14} {n / elapsed:>10,.0f}")


def sync_write_bytes(servos: int = 16, data_bytes: int = 4) -> int:
    # FF FF FD 00 ID LEN_L LEN_H INST | addr(2) len(2) | servos x (id + data) | CRC(2)
    return 4 + 1 + 2 + 1 + 4 + servos * (1 + data_bytes) + 2


def bench_wire() -> None:
    goals = stance_pose(0.3)
    mg = sum(len(f) for f in morphogear.encode_goals(goals, CONFIG.morphogear, CONFIG.limits))
    tk = len(ticks.encode_goal(CONFIG.ticks.goal_ticks(goals), 1))
    sync = sync_write_bytes()
    print("bytes on the wire per full 16-servo update")
    print(f"  Dynamixel Protocol 2.0 Sync Write (4-byte goal)  {sync}")
    print(f"  morphogear (0x01 + 0x02)                         {mg}  ({mg / sync:.0%}, whole degrees)")
    print(f"  ticks GOAL                                       {tk}  ({tk / sync:.0%}, full resolution)")


def bench_latency(samples: int) -> None:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 100 + 101))
    import tempfile

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from firmware_bridge.stm32_sim import PtySimulator, Stm32Sim
    from morphoarms_ros import topics
    from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode

    class TimedSim(Stm32Sim):
        """Records when each goal frame reached the firmware side of the pty."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.goal_times: list[float] = []

        def receive(self, data, t):
            frames = super().receive(data, t)
            self.goal_times += [t for f in frames if f.cmd in (morphogear.SET_MX, ticks.GOAL)]
            return frames

    print(f"latency through real rclpy, {samples} goals per profile (ms)")
    goal_cmds = {"morphogear": morphogear.SET_MX, "ticks": ticks.GOAL}
    for profile in ("morphogear", "ticks"):
        context = rclpy.Context()
        rclpy.init(context=context)
        folder = tempfile.mkdtemp()
        link = os.path.join(folder, "tty")
        sim = TimedSim(profile)
        runner = PtySimulator(sim, link=link).start()
        node = SerialBridgeNode(context=context, parameter_overrides=[
            Parameter("port", value=link), Parameter("profile", value=profile),
            Parameter("morphogear.startup_delay", value=0.01),
            Parameter("morphogear.torque_poll_period", value=0.0)])
        probe = rclpy.create_node("bench_probe", context=context)
        publisher = probe.create_publisher(JointState, topics.JOINT_COMMANDS, 10)
        executors = []
        for n in (node, probe):
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(n)
            thread = threading.Thread(target=executor.spin, daemon=True)
            thread.start()
            executors.append((executor, thread))
        wire, reply = [], []
        try:
            deadline = time.monotonic() + 5
            while node.link_state != 2 and time.monotonic() < deadline:
                time.sleep(0.01)
            while publisher.get_subscription_count() < 1 and time.monotonic() < deadline + 5:
                time.sleep(0.01)
            warm_up = 10  # discovery and first-message costs are not the steady state
            for i in range(samples + warm_up):
                goal = stance_pose()
                goal["front_shoulder"] = 0.2 * ((i % 2) * 2 - 1) * (1 + (i % 7) / 10)
                count = len(sim.goal_times)
                published = time.monotonic()
                publisher.publish(JointState(name=list(goal), position=list(goal.values())))
                deadline = published + 1.0
                ack = None
                while time.monotonic() < deadline and ack is None:
                    time.sleep(0.002)  # the core and the simulator stamp the times
                    ack = next((a for a in list(node.core.recent_acks)
                                if a[0] == goal_cmds[profile] and a[1] >= published), None)
                if ack is None or len(sim.goal_times) <= count:
                    print(f"  sample {i}: no reply within 1 s")
                    continue
                if i >= warm_up:
                    wire.append((sim.goal_times[count] - published) * 1000)
                    reply.append((ack[2] - published) * 1000)
                time.sleep(0.025)  # above 1 / write_rate: no goal waits for the rate limit
        finally:
            for executor, thread in executors:
                executor.shutdown()
                thread.join(timeout=5)
            node.close()
            node.destroy_node()
            probe.destroy_node()
            runner.stop()
            context.try_shutdown()
        for name, values in (("JointState published -> bytes on the pty", wire),
                             ("JointState published -> reply processed", reply)):
            if values:
                q = statistics.quantiles(values, n=100)
                print(f"  {profile:<10} {name:<42} p50 {statistics.median(values):6.2f}  "
                      f"p99 {q[98]:6.2f}  max {max(values):6.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations (a smoke run)")
    parser.add_argument("--no-ros", action="store_true", help="skip the rclpy latency part")
    args = parser.parse_args()
    bench_codecs(20_000 if args.quick else 200_000)
    bench_wire()
    if not args.no_ros:
        bench_latency(40 if args.quick else 400)
    return 0


if __name__ == "__main__":
    sys.exit(main())
