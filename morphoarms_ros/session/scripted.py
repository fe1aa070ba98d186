"""Writing scripted hand trajectories (morphoarms_ros.hand_scripts) as session bags: the
demo session, test sessions and benchmark sessions are made this one way."""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from morphoarms_ros import topics
from morphoarms_ros.session.bags import BagWriter, default_qos, session_typestore

#: A plausible wall-clock epoch for the first sample (2023-11-14).
DEFAULT_START_NS = 1_700_000_000 * 1_000_000_000


def write_hand_bag(out: str | Path, frames: Iterable, storage: str = "mcap",
                   start_ns: int = DEFAULT_START_NS, params_yaml: str | None = None,
                   frame_id: str = "operator") -> Path:
    """One PoseStamped per hand per frame (HandFrame: t, left, right; None = occluded, written
    as NaN, as a relay would pass an invalid sample), stamped and logged at start + t.
    ``params_yaml`` becomes the bag's session_params.yaml (applied by both replay modes)."""
    T = session_typestore().types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Pose, Point, Quat = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Point"], \
        T["geometry_msgs/msg/Quaternion"]
    PoseStamped = T["geometry_msgs/msg/PoseStamped"]
    nan = float("nan")
    out = Path(out)
    with BagWriter(out, storage) as writer:
        for hand in ("left", "right"):
            writer.add_topic(topics.HAND_POSE[hand], "geometry_msgs/msg/PoseStamped",
                             [default_qos(reliable=False, depth=50)])
        for frame in frames:
            ns = start_ns + int(round(frame.t * 1e9))
            header = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=frame_id)
            for hand in ("left", "right"):
                position = frame.position(hand)
                x, y, z = position if position is not None else (nan, nan, nan)
                writer.write_message(topics.HAND_POSE[hand], ns, PoseStamped(
                    header=header, pose=Pose(position=Point(x=x, y=y, z=z),
                                             orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0))))
    if params_yaml:
        from morphoarms_ros.session.core_replay import write_session_params_file

        write_session_params_file(out, params_yaml)
    return out


def gait_params_yaml(**gait_params) -> str:
    """A session_params.yaml with every gait_node parameter the session runs with: the
    defaults, with ``gait_params`` (e.g. time_scale=0.25) over them, so that the bag
    replays under its own gait whatever config/gait.yaml says later."""
    import yaml

    from morphoarms_ros.gait.config import GAIT_DEFAULTS

    unknown = sorted(set(gait_params) - set(GAIT_DEFAULTS))
    if unknown:
        raise ValueError(f"not gait_node parameters: {', '.join(unknown)}")
    from morphoarms_ros.config import nested_params

    nested = nested_params({**GAIT_DEFAULTS, **gait_params})
    return ("# Parameters this session was recorded with, applied over config/ by both "
            "replay modes.\n" + yaml.safe_dump({"gait_node": {"ros__parameters": nested}}))


def write_scripted_session(out: str | Path, gestures, rate: float = 100.0,
                           duration: float | None = None, storage: str = "mcap",
                           noise: float = 0.0, seed: int = 0, **gait_params) -> Path:
    """A session bag from (t, hand, command[, mode]) gestures sampled at ``rate`` Hz, with
    ``gait_params`` (e.g. time_scale=0.25) stored as its session_params.yaml."""
    from morphoarms_ros.hand_scripts import gesture_trajectory

    frames = gesture_trajectory(gestures, rate=rate, duration=duration, noise=noise, seed=seed)
    return write_hand_bag(out, frames, storage, params_yaml=gait_params_yaml(**gait_params))


#: A short session touching every kind of event: accepted steps, a step refused while the
#: first runs (busy), a mode switch, a gripper move, the switch back (time_scale 0.25).
SHORT_SESSION = [
    (1.5, "right", "step_forward"), (2.5, "right", "step_left"),
    (5.5, "right", "step_left"), (12.5, "left", "switch_mode"),
    (20.5, "left", "gripper_open"), (22.5, "left", "switch_mode"),
]
#: How long the short session's bag runs (s).
SHORT_SESSION_S = 29.0
#: The paper's gait and durations (the defaults), four times faster where the servos'
#: speed allows: the direction change and the mode switches are stretched to it.
SHORT_SESSION_PARAMS = {"time_scale": 0.25}


#: One round of the paper's task at the default gait's durations: (hand, command, mode).
#: Each gesture comes ROUND_MARGIN_S after the previous command's primitive has ended
#: (task_round()). Long generated sessions (tests, benchmarks) repeat it.
TASK_ROUND_COMMANDS = [
    ("right", "step_forward", "locomotion"), ("right", "step_forward", "locomotion"),
    ("right", "step_left", "locomotion"), ("left", "rotate_left", "locomotion"),
    ("left", "switch_mode", "locomotion"), ("right", "arm_forward", "manipulation"),
    ("right", "arm_down", "manipulation"), ("left", "gripper_open", "manipulation"),
    ("left", "gripper_close", "manipulation"), ("right", "arm_up", "manipulation"),
    ("left", "gripper_open", "manipulation"), ("left", "gripper_close", "manipulation"),
    ("left", "switch_mode", "manipulation"), ("left", "rotate_right", "locomotion"),
    ("right", "step_right", "locomotion"), ("right", "step_backward", "locomotion"),
    ("right", "step_backward", "locomotion")]
#: Seconds from the end of a primitive to the next gesture (the recogniser needs about
#: 0.5 s of held hand to read it).
ROUND_MARGIN_S = 0.8
#: The shortest time from one gesture to the next (out, held, back to neutral).
ROUND_MIN_GAP_S = 1.2


#: From a gesture's start to its command reaching the gait (the recogniser's hold), s.
RECOGNITION_S = 0.6


def next_gesture_time(engine, word: str, t: float) -> float:
    """When an operator who watches the robot gestures again after gesturing ``word`` at
    ``t``: once the primitive it starts (or the one still running) has ended, as ``engine``
    (a GaitEngine on the session's configuration, fed every gesture) plans it."""
    result = engine.command(word, t + RECOGNITION_S)
    running = engine.active_trajectory()
    end = (result.t_end if result.accepted else
           running[1] + running[0].duration if running else t + RECOGNITION_S)
    return t + max(end - t + ROUND_MARGIN_S, ROUND_MIN_GAP_S)


def task_round() -> tuple[list[tuple[float, str, str, str]], float]:
    """The round's gestures as (t from the round's start, hand, command, mode), and the
    round's length (s), timed by the default gait's planned durations."""
    from morphoarms_ros.gait import GaitConfig, GaitEngine, start_pose
    from morphoarms_ros.vocabulary import Mode

    config = GaitConfig.from_files()
    engine = GaitEngine(config)
    mode = Mode.LOCOMOTION
    pose = start_pose(config, mode)
    t, gestures = 0.0, []
    for hand, word, mode_name in TASK_ROUND_COMMANDS:
        gestures.append((t, hand, word, mode_name))
        trajectory, mode = engine.plan(word, mode, pose)
        pose = trajectory.sample(trajectory.duration)
        t += max(trajectory.duration + ROUND_MARGIN_S, ROUND_MIN_GAP_S)
    return gestures, t


def task_session_gestures(length: float, first: float = 2.0) -> list[tuple]:
    """As many rounds of the task as fit in ``length`` seconds, the first at ``first``."""
    from morphoarms_ros.vocabulary import Mode

    round_gestures, round_s = task_round()
    gestures = []
    start = first
    while start + round_s <= length:
        gestures += [(start + t, hand, word, Mode.parse(mode)) for t, hand, word, mode in round_gestures]
        start += round_s
    return gestures
