"""``morphoarms stm32-sim``: the STM32 firmware (either profile) on a pty, with faults,
optionally with the physics twin behind its servos (``--physics``)."""
from __future__ import annotations

import argparse
import sys
import time

from morphoarms_ros.commands._arguments import bounded, nonempty, real
from morphoarms_ros.description.mjcf import DEFAULT_TIMESTEP

DAY = 86400.0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "stm32-sim", help="simulate the STM32 and its 16 servos on a pty",
        description="Serve the firmware side of a profile on a pseudo-terminal. The first "
                    "line of stdout is the path to open (the --link symlink when given). "
                    "Runs until Ctrl-C.")
    parser.add_argument("--profile", choices=("morphogear", "ticks"), default="morphogear",
                        help="wire profile to serve (docs/protocol.md)")
    parser.add_argument("--link", default=None, type=nonempty(),
                        help="make a stable symlink to the pty here (kept across --vanish-every); "
                             "the path must not exist")
    parser.add_argument("--force", action="store_true",
                        help="replace a symlink already at --link (never a file or folder)")
    parser.add_argument("--drop", type=bounded(0.0, 1.0), default=0.0,
                        help="probability of dropping a reply")
    parser.add_argument("--corrupt", type=bounded(0.0, 1.0), default=0.0,
                        help="probability of flipping a bit in a reply")
    parser.add_argument("--delay", type=bounded(0.0, 10.0, unit="s"), default=0.0,
                        help="reply delay in seconds")
    parser.add_argument("--silent-after", type=bounded(0.0, DAY, unit="s"), default=None,
                        help="stop answering after this many seconds")
    parser.add_argument("--vanish-every", type=bounded(0.0, DAY, lo_open=True, unit="s"),
                        default=None, help="close the pty every this many seconds (an unplug) ...")
    parser.add_argument("--vanish-for", type=bounded(0.0, DAY, unit="s"), default=1.0,
                        help="... and bring it back after this many seconds")
    parser.add_argument("--speed-scale", type=bounded(0.0, 1000.0, lo_open=True), default=1.0,
                        help="multiply every servo speed")
    parser.add_argument("--seed", type=bounded(0, 2**32 - 1, integer=True), default=0,
                        help="seed of the fault dice")
    parser.add_argument("--physics", action="store_true",
                        help="move the servos in the MuJoCo physics twin (the robot and, by "
                             "default, the paper's task scene); present positions come from it")
    parser.add_argument("--scene", default="paper_task",
                        help="with --physics: the task scene, or 'none' for a bare floor")
    parser.add_argument("--timestep", type=real(), default=DEFAULT_TIMESTEP,
                        help="with --physics: the physics time step in seconds")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from firmware_bridge.stm32_sim import PtySimulator, SimConfig, SimFaults, Stm32Sim
    from morphoarms_ros.node_runtime import StopSignals
    from morphoarms_ros.outputs import OutputError, check_link

    if args.link:
        try:
            check_link(args.link, "--link", force=args.force)
        except OutputError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    faults = SimFaults(drop=args.drop, corrupt=args.corrupt, delay=args.delay)
    twin = None
    # Ctrl-C or SIGTERM (a test harness, systemd), whenever it comes: stop and clean up.
    with StopSignals() as stop:
        try:
            if args.physics:
                from morphoarms_ros.twin.physics import TwinError
                from morphoarms_ros.twin.serve import physics_sim

                try:
                    built = physics_sim({"profile": args.profile, "link": args.link or "",
                                         "scene": args.scene, "timestep": args.timestep},
                                        faults=faults, speed_scale=args.speed_scale,
                                        seed=args.seed)
                except TwinError as exc:
                    print(f"error: {exc}", file=sys.stderr)
                    return 2
                twin, sim, runner = built.twin, built.sim, built.runner
            else:
                sim = Stm32Sim(args.profile, SimConfig(speed_scale=args.speed_scale), faults,
                               seed=args.seed)
                runner = PtySimulator(sim, link=args.link, replace_link=args.force)
        except OSError as exc:
            print(f"error: cannot serve the pty: {exc}", file=sys.stderr)
            return 1
        print(runner.path, flush=True)
        print(f"# {args.profile} firmware on {runner.device}", file=sys.stderr, flush=True)
        start = time.monotonic()
        code = 0
        next_vanish = start + args.vanish_every if args.vanish_every else None
        try:
            while stop.requested is None:
                runner.poll(0.002)
                now = time.monotonic()
                if (args.silent_after is not None and not faults.silent
                        and now - start >= args.silent_after):
                    faults.silent = True
                    print("# silent from now on", file=sys.stderr, flush=True)
                if next_vanish is not None and now >= next_vanish:
                    runner.vanish(args.vanish_for)
                    print(f"# vanished for {args.vanish_for} s", file=sys.stderr, flush=True)
                    next_vanish = now + args.vanish_every + args.vanish_for
        except OSError as exc:  # the --link path was taken while the device was away
            print(f"error: {exc}", file=sys.stderr)
            code = 1
        finally:
            runner.stop()
            c = sim.counts
            print(f"# received {c.received} frames, sent {c.replies} replies, dropped "
                  f"{c.dropped}, corrupted {c.corrupted}, silenced {c.silenced}",
                  file=sys.stderr, flush=True)
            if twin is not None:
                body = twin.body()
                print(f"# twin after {twin.time:.1f} s: body at x {body.x:.3f} m, y {body.y:.3f} m, "
                      f"yaw {body.yaw:.3f} rad, tilt {body.tilt:.3f} rad", file=sys.stderr,
                      flush=True)
    return code
