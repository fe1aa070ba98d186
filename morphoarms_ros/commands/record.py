"""``morphoarms record OUT``: record the session topics into a rosbag2 bag."""
from __future__ import annotations

import argparse
import sys

from morphoarms_ros.commands._arguments import bounded

MAX_DURATION = 86400.0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "record", help="record the pipeline's session topics into a rosbag2 bag",
        description="Record the session topics (hand poses, gesture commands, gait status, "
                    "joint commands and states, body pose, bridge status, and what shows "
                    "the robot: /robot_description, /tf, /tf_static, /scene_markers) into a rosbag2 "
                    "bag with the morphoarms_msgs definitions stored. Ctrl-C stops and "
                    "closes the bag. On the Pi, the same with rosbag2: "
                    "ros2 bag record -s mcap -o OUT <topics> (see docs/sessions.md).")
    parser.add_argument("out", metavar="OUT",
                        help="folder of the new bag; it must not exist, its parent must")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap",
                        help="rosbag2 storage: mcap (one .mcap file, ROS 2 Jazzy's default) "
                             "or sqlite3 (one .db3 file)")
    parser.add_argument("--duration", type=bounded(0.0, MAX_DURATION, unit="s"), default=0.0,
                        help="stop after this many seconds, at most a day (0: until Ctrl-C)")
    parser.add_argument("--print-ros2-line", action="store_true",
                        help="print the equivalent ros2 bag record line and exit")
    parser.add_argument("--ros-args", dest="ros_args", nargs=argparse.REMAINDER, default=[],
                        help="ROS arguments (e.g. -p use_sim_time:=true, -r remappings)")
    parser.set_defaults(func=run)


def _drain(executor, recorder, limit: int = 10000, quiet_turns: int = 3) -> None:
    """Take what DDS has already delivered before the bag is closed: spin until
    ``quiet_turns`` turns in a row record nothing more (a turn may run a timer instead),
    so messages acknowledged to their publishers are in the bag."""
    last, quiet = recorder.recorded(), 0
    for _ in range(limit):
        executor.spin_once(timeout_sec=0.05)
        count = recorder.recorded()
        quiet = quiet + 1 if count == last else 0
        last = count
        if quiet >= quiet_turns:
            return


def run(args) -> int:
    from morphoarms_ros.session.recorder import ros2_bag_record_line

    if args.print_ros2_line:
        print(ros2_bag_record_line(args.out, args.storage))
        return 0
    from morphoarms_ros.outputs import OutputError, check_new_folder

    try:
        check_new_folder(args.out, "OUT")
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2

    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from morphoarms_ros.node_runtime import POLL_PERIOD, StopSignals, init_rclpy
    from morphoarms_ros.session.bags import BagError
    from morphoarms_ros.session.live_params import fetch_gait_parameters, write_session_params
    from morphoarms_ros.session.recorder import SessionRecorder

    with StopSignals() as stop:  # Ctrl-C or SIGTERM: stop, close the bag, then exit 0
        refused = init_rclpy(["morphoarms_record", "--ros-args", *args.ros_args]
                             if args.ros_args else None)
        if refused:
            print(f"error: {refused}", file=sys.stderr)
            return 2
        executor = SingleThreadedExecutor()
        recorder = None
        gait_params = None
        try:
            recorder = SessionRecorder(args.out, args.storage)
            executor.add_node(recorder)
            gait_params = fetch_gait_parameters(recorder, executor)
            if gait_params is None:
                print("note: no gait_node answered; the bag will replay under config/'s gait",
                      file=sys.stderr)
            else:
                print(f"gait: {gait_params.get('gait.type', '?')} (its parameters go into "
                      f"session_params.yaml)")
            deadline = time.monotonic() + args.duration if args.duration else None
            while stop.requested is None and (deadline is None or time.monotonic() < deadline):
                executor.spin_once(timeout_sec=POLL_PERIOD)
            _drain(executor, recorder)
        except ExternalShutdownException:
            pass
        except BagError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        finally:
            executor.shutdown()
            if recorder is not None:
                recorder.close()
                if gait_params:
                    write_session_params(args.out, gait_params)
                print(f"recorded {recorder.recorded()} messages into {args.out}")
                recorder.destroy_node()
            rclpy.try_shutdown()
    return 0
