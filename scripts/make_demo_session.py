#!/usr/bin/env python3
"""Write the bundled demo session: a scripted operator doing the paper's task.

The operator walks the robot to the object (forward steps, a side step, a turn), switches
to manipulation, reaches for the ball, misses once (the ball rolls off: the gripper opens
again, the arm corrects, a second grasp), carries it over the box, drops it, switches back
and walks to the start. One step given too early is refused by the gait (busy), as happens
in real sessions.

Hands are sampled at 30 Hz (the authors' Vicon relay read 40 Hz) and the gait runs the
paper's gait at the paper's durations; ``session_params.yaml`` holds every gait parameter
the session ran with. Each gesture comes once the previous primitive has ended, as the
default gait plans it. Also written: ``layout.json``
(where the object and the box are, from a core replay of the session: the gripper tip at
the grasp and at the drop) and ``golden.json`` (the core-mode report).

    .venv/bin/python scripts/make_demo_session.py [--out data/demo_session] [--force]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from morphoarms_ros.hand_scripts import Motion, ScriptedGesture, gesture_trajectory  # noqa: E402
from morphoarms_ros.session.scripted import gait_params_yaml, write_hand_bag  # noqa: E402
from morphoarms_ros.vocabulary import Mode  # noqa: E402

RATE_HZ = 30.0
#: The paper's pace: its durations as they are (time_scale 1).
TIME_SCALE = 1.0
HOLD_ARM = Motion(hold_time=1.2)  # held out: arm commands repeat every 0.5 s


def script() -> list[tuple[ScriptedGesture, Motion]]:
    L, M = Mode.LOCOMOTION, Mode.MANIPULATION
    plan: list[tuple[str, str, Mode, Motion | None, float | None]] = [
        # walk to the object
        ("right", "step_forward", L, None, None),
        ("right", "step_forward", L, None, 1.4),   # too early: the first step still runs
        ("right", "step_forward", L, None, None),
        ("right", "step_forward", L, None, None),
        ("right", "step_left", L, None, None),
        ("left", "rotate_left", L, None, None),
        ("left", "switch_mode", L, None, None),
        # telemanipulation: reach, miss, correct, grasp, carry, drop
        ("right", "arm_forward", M, HOLD_ARM, 2.2),
        ("right", "arm_down", M, None, None),
        ("left", "gripper_open", M, None, None),
        ("left", "gripper_close", M, None, None),   # trial 1: the ball rolls away
        ("left", "gripper_open", M, None, None),
        ("right", "arm_forward", M, None, None),
        ("left", "gripper_close", M, None, None),   # trial 2: grasped
        ("right", "arm_up", M, None, None),
        ("right", "arm_left", M, HOLD_ARM, 2.2),
        ("left", "gripper_open", M, None, None),    # dropped into the box
        ("left", "switch_mode", M, None, None),
        # walk back to the start
        ("left", "rotate_right", L, None, None),
        ("right", "step_right", L, None, None),
        ("right", "step_backward", L, None, None),
        ("right", "step_backward", L, None, None),
        ("right", "step_backward", L, None, None),
    ]
    from morphoarms_ros.gait import GaitConfig, GaitEngine
    from morphoarms_ros.session.scripted import next_gesture_time

    # The next gesture comes once the previous command's primitive has ended, as planned
    # by the default gait from the pose it starts in (an operator watching the robot).
    engine = GaitEngine(GaitConfig.from_files().with_changes(time_scale=TIME_SCALE))
    out = []
    t = 2.0  # the recogniser calibrates neutral during the first second
    for hand, command, mode, motion, gap in plan:
        motion = motion or Motion()
        out.append((ScriptedGesture(t, hand, command, mode), motion))
        following = next_gesture_time(engine, command, t)
        t = following if gap is None else t + gap
    return out


def frames():
    """Sampled hands for the whole script: the usual excursions with a little tracker
    noise, plus the held-out ones (their offsets from neutral added on top)."""
    from morphoarms_ros.hand_scripts import DEFAULT_NEUTRAL, HandFrame

    gestures = script()
    end = gestures[-1][0].t + gestures[-1][1].duration + 8.0
    usual = [g for g, m in gestures if m == Motion()]
    held = [(g, m) for g, m in gestures if m != Motion()]
    base = gesture_trajectory(usual, rate=RATE_HZ, duration=end, noise=0.0015, seed=7)
    extras = [(g.hand, gesture_trajectory([g], rate=RATE_HZ, duration=end, motion=m))
              for g, m in held]
    out = []
    for index, frame in enumerate(base):
        hands = {}
        for hand in ("left", "right"):
            position = list(frame.position(hand))
            for extra_hand, trajectory in extras:
                if extra_hand == hand:
                    p, rest = trajectory[index].position(hand), DEFAULT_NEUTRAL[hand]
                    position = [position[k] + p[k] - rest[k] for k in range(3)]
            hands[hand] = tuple(position)
        out.append(HandFrame(frame.t, hands["left"], hands["right"]))
    return out


def task_layout(gripper_points) -> dict:
    """Object: the gripper tip at the last grasp before the drop; box: at the drop."""
    closes = [(t, xy) for t, word, xy in gripper_points if word == "gripper_close"]
    opens = [(t, xy) for t, word, xy in gripper_points if word == "gripper_open"]
    drop_t, box = opens[-1]
    grasp = [xy for t, xy in closes if t < drop_t][-1]
    return {"start": [0.0, 0.0], "object": [round(v, 3) for v in grasp],
            "box": [round(v, 3) for v in box]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "data" / "demo_session")
    parser.add_argument("--force", action="store_true", help="replace an existing session")
    args = parser.parse_args(argv)
    out: Path = args.out
    bag = out / "bag"
    if bag.exists():
        if not args.force:
            print(f"{bag} exists; use --force to replace it", file=sys.stderr)
            return 1
        shutil.rmtree(bag)
    out.mkdir(parents=True, exist_ok=True)
    write_hand_bag(bag, frames(), params_yaml=gait_params_yaml(time_scale=TIME_SCALE))

    from morphoarms_ros.session.core_replay import replay_core

    result = replay_core(bag)
    layout = task_layout(result.trace.gripper_points)
    (out / "layout.json").write_text(json.dumps(layout, indent=2) + "\n")
    result.report.source = "data/demo_session/bag"
    result.report.write(out / "golden.json")
    size = sum(p.stat().st_size for p in bag.iterdir())
    print(f"wrote {bag} ({size / 1024:.0f} KiB), {out / 'layout.json'}, {out / 'golden.json'}")
    print(result.report.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
