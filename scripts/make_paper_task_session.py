#!/usr/bin/env python3
"""Write the paper-task session: a scripted operator doing the paper's task on the twin.

The robot starts 2 m east and 1 m north of the tennis ball, facing it; the box is 0.2 m
north of the ball. The operator watches the twin (as a person watches the robot) and
gestures one command at a time: turn west, walk until the ball is at arm's length ahead
(near it, planning whole steps a few moves ahead with the feet clear of ball and box),
switch to manipulation, open, reach over the ball, lower, close, lift, carry over the
box, open, switch back and walk back to the start. Near the ball it tries each move, and
the grasp, on a forked copy of itself before it commits (it knows the robot, as a
practised operator does). Every gesture goes through the real pipeline (hand poses -> gesture recogniser ->
gait -> bridge -> simulated STM32 -> twin), so replaying the written bag with
``--physics`` reproduces the run exactly; the script checks that it does and exits 1
unless the replay ends with the ball in the box and the robot upright.

Hands at 30 Hz, the paper's durations (time_scale 1). Written to --out (default
data/paper_task_session): bag/ (the hand poses) and outcome.json (what the twin did).

    .venv/bin/python scripts/make_paper_task_session.py [--out DIR] [--force] [--frame PNG]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen frames of the grasp, where EGL exists

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from morphoarms_ros.gestures import Bindings  # noqa: E402
from morphoarms_ros.hand_scripts import Motion, ScriptedGesture, gesture_trajectory  # noqa: E402
from morphoarms_ros.session.core_replay import CorePipeline, HandSample, ReplaySettings  # noqa: E402
from morphoarms_ros.session.scripted import DEFAULT_START_NS, gait_params_yaml, write_hand_bag  # noqa: E402
from morphoarms_ros.twin.replay import PhysicsRun, replay_physics  # noqa: E402
from morphoarms_ros.twin.wired import carry_over_box, grasp_ball  # noqa: E402

RATE_HZ = 30.0
MOTION = Motion()
WEST = math.pi
#: Where the ball must be in the body frame for the grasp (m, ahead and to the left):
#: nearer than 0.46 m the front foot pushes it away as the arm is raised (and a free ball
#: rolls on), beyond 0.50 m the lowered gripper barely reaches it; a little to the left,
#: so that the box (0.2 m north, to the right) is within the shoulder's 30 deg, but not so
#: far that the front foot stands next to the box (docs/twin.md).
GRASP_AHEAD = (0.465, 0.495)
GRASP_LEFT = (0.0, 0.045)
#: What a command moves the body (m, m, rad, in the body frame at its start), first
#: guesses from docs/twin.md; the operator learns the real ones as the robot moves.
PRIOR = {"step_forward": (0.25, 0.0, 0.0), "step_backward": (-0.25, 0.0, 0.0),
         "step_left": (0.0, 0.25, 0.0), "step_right": (0.0, -0.25, 0.0),
         "rotate_left": (0.0, 0.0, 0.33), "rotate_right": (0.0, 0.0, -0.33)}
STEPS = ("step_forward", "step_backward", "step_left", "step_right")
#: Moves the walk is planned from: a step, or a step taken turned 17 deg either way.
MACROS = [(w,) for w in STEPS] + [(turn, w, back) for turn, back in
                                  (("rotate_right", "rotate_left"), ("rotate_left", "rotate_right"))
                                  for w in STEPS]
#: A standing foot's distance from the body centre (body radius 0.15 + shoulder link
#: 0.095 + upper arm 0.155 cos 30 deg), and how far it must stay from the ball and box (m).
FOOT_REACH = 0.38
FOOT_CLEARANCE = 0.04
#: Turn back towards west when the steps' small turns add up to more than this.
HEADING_TOLERANCE = math.radians(12)
#: Near the ball the walk is planned this many moves ahead, from this distance on (m).
PLAN_DEPTH = 5
PLAN_WITHIN_M = 1.4
#: Far from the ball a turned step is taken only when the lattice of whole steps is off
#: the grasp window by more than this, and only if it brings it this much nearer (m).
LATTICE_TOLERANCE_M = 0.010
LATTICE_GAIN_M = 0.010
#: The most a macro moves the body (m): plans that cannot reach the window are dropped.
MACRO_REACH_M = 0.3
#: Walking back: done within this distance of the start (steps are 25 cm long, so a
#: lattice of whole steps comes within 0.18 m of any point).
HOME_TOLERANCE = 0.2
#: The operator's reaction: from the end of a primitive to the next gesture's start (s).
REACTION_S = 0.5
#: What a word takes, gesture and reaction included, as the twin walks (s): plans are
#: compared by time, so a rotation (three times a step) is taken only where it pays.
WORD_SECONDS = {"rotate_left": 11.4, "rotate_right": 11.4}
STEP_SECONDS = 5.0
#: A look-ahead that moves the ball more than this (m) is not taken.
BALL_MOVED_M = 0.005


def seconds_of(macro) -> float:
    return sum(WORD_SECONDS.get(word, STEP_SECONDS) for word in macro)


def wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class Operator:
    """Gestures into the pipeline, one command at a time, watching the twin."""

    def __init__(self):
        self.pipeline = CorePipeline(ReplaySettings(), trace=False)
        self.run = PhysicsRun()
        self.run.attach(self.pipeline)
        self.twin = self.run.twin
        self.pipeline.start()
        self.bindings = Bindings.load()
        self.gestures: list[ScriptedGesture] = []
        self.fed_until = -1.0  # frames with t <= this are in the pipeline
        self.model = {word: np.array(v) for word, v in PRIOR.items()}
        self.t = 0.0
        self.log: list[str] = []
        self.frame_path: Path | None = None
        self.frame: str | None = None
        #: The stand a look-ahead saw the grasp work from (the pipeline and the twin are
        #: deterministic: the move taken for real ends exactly there).
        self.verified_stand: np.ndarray | None = None

    # -- hands -----------------------------------------------------------------------------
    def _feed(self, t_end: float) -> None:
        """Hand frames up to ``t_end`` into the pipeline. Frames are those of the whole
        script (frame k at k / RATE_HZ), computed for the new window only: an excursion
        affects no frame before it starts."""
        first = int(math.floor(self.fed_until * RATE_HZ + 1e-6)) + 1
        last = int(math.floor(t_end * RATE_HZ + 1e-6))
        if last < first:
            self.t = max(self.t, t_end)
            return
        t0 = first / RATE_HZ
        recent = [ScriptedGesture(g.t - t0, g.hand, g.command, g.mode) for g in self.gestures
                  if g.t >= t0 - MOTION.duration - 1.0]
        frames = gesture_trajectory(recent, rate=RATE_HZ, duration=(last - first) / RATE_HZ,
                                    motion=MOTION)
        for k, frame in enumerate(frames[: last - first + 1]):
            index = first + k
            ns = int(round(index / RATE_HZ * 1e9))
            for hand in ("left", "right"):
                self.pipeline.pose(HandSample(hand, ns, DEFAULT_START_NS + ns, frame.position(hand)))
            self.fed_until = index / RATE_HZ
        self.t = max(self.t, t_end)

    def wait(self, seconds: float) -> None:
        self._feed(self.t + seconds)

    def say(self, word: str) -> bool:
        """Gesture ``word`` now and wait until its primitive is over; True if it ran."""
        mode = self.pipeline.engine.mode
        hand = next(h for h in ("right", "left") if self.bindings.direction_of(h, word, mode))
        start = self.t
        verdicts = self.pipeline.builder.verdicts
        before = len(verdicts)
        self.gestures.append(ScriptedGesture(start, hand, word, mode))
        self._feed(start + MOTION.duration + 0.1)
        while self.pipeline.engine.busy(self.t):
            self._feed(self.t + 0.5)
        self.wait(REACTION_S)
        heard = verdicts[before:]
        ran = any(v[2] for v in heard)
        x, y, yaw = self.pose()
        self.log.append(f"{start:7.2f} {word}: " + (f"ran, body at ({x:.3f}, {y:.3f}) "
                                                    f"{math.degrees(yaw):.0f} deg" if ran else
                        "refused " + ("; ".join(v[3] for v in heard) or "(not recognised)")))
        return ran

    # -- the robot ---------------------------------------------------------------------------
    def pose(self) -> np.ndarray:
        body = self.twin.body()
        return np.array([body.x, body.y, body.yaw])

    def in_body_frame(self, point) -> tuple[float, float]:
        """``point`` (world x, y) as (ahead, left) of the body."""
        x, y, yaw = self.pose()
        dx, dy = point[0] - x, point[1] - y
        return math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy

    def face_west(self) -> None:
        """Turn (17 deg a rotation on the twin) until the heading is within tolerance."""
        for _ in range(4):
            error = wrap(WEST - self.pose()[2])
            if abs(error) <= HEADING_TOLERANCE:
                return
            self.move("rotate_left" if error > 0 else "rotate_right")

    # -- walking: a plan of whole steps, re-made after each one ------------------------------
    def predict(self, word: str, pose: np.ndarray) -> np.ndarray:
        dx, dy, dyaw = self.model[word]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        return np.array([pose[0] + c * dx - s * dy, pose[1] + s * dx + c * dy, wrap(pose[2] + dyaw)])

    def move(self, word: str) -> None:
        """``word``, then learn its body-frame displacement from what the twin did."""
        before = self.pose()
        if not self.say(word):
            return
        after = self.pose()
        c, s = math.cos(before[2]), math.sin(before[2])
        d = after[:2] - before[:2]
        seen = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], wrap(after[2] - before[2])])
        self.model[word] = 0.5 * self.model[word] + 0.5 * seen

    def clear(self, start: np.ndarray, end: np.ndarray) -> bool:
        """Whether every foot, moving from its stance place at ``start`` to the one at
        ``end`` (sampled along the way), keeps FOOT_CLEARANCE from the ball and the box."""
        scene = self.twin.scene
        ball = np.array(self.twin.ball()[:2])
        box, half = np.asarray(scene.box_xy), scene.box_inner / 2 + scene.box_wall
        for k in range(6):
            pose = start + (end - start) * k / 5
            pose[2] = start[2] + wrap(end[2] - start[2]) * k / 5
            for angle in (0.0, math.pi / 2, math.pi, -math.pi / 2):
                foot = pose[:2] + FOOT_REACH * np.array([math.cos(pose[2] + angle), math.sin(pose[2] + angle)])
                if np.linalg.norm(foot - ball) < scene.ball_radius + FOOT_CLEARANCE:
                    return False
                if np.linalg.norm(np.maximum(np.abs(foot - box) - half, 0.0)) < FOOT_CLEARANCE:
                    return False
        return True

    def plan(self, pose: np.ndarray, macros) -> tuple[list[np.ndarray], bool]:
        """The poses a sequence of macros leads through, and whether every move is clear."""
        poses = [pose]
        for macro in macros:
            for word in macro:
                nxt = self.predict(word, poses[-1])
                if not self.clear(poses[-1], nxt):
                    return poses, False
                poses.append(nxt)
        return poses, True

    def window_error(self, pose: np.ndarray, ball) -> float:
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = ball[0] - pose[0], ball[1] - pose[1]
        a, l = c * dx + s * dy, -s * dx + c * dy
        ea = max(GRASP_AHEAD[0] - a, 0.0, a - GRASP_AHEAD[1])
        el = max(GRASP_LEFT[0] - l, 0.0, l - GRASP_LEFT[1])
        return math.hypot(ea, el) + 0.3 * max(abs(wrap(WEST - pose[2])) - HEADING_TOLERANCE, 0.0)

    def walk_to_ball(self, ball, max_moves: int = 60) -> bool:
        """Step until the ball lies in the grasp window, facing west, at a stand where the
        grasp works. Steps are whole (about 25 cm on the twin), so near the ball the
        operator plans up to PLAN_DEPTH moves ahead, plain steps and steps taken 19 deg
        turned (rotate, step, rotate back: 8 cm along the other axis): the first move is
        tried on a copy of the robot (:meth:`look_ahead`), the rest planned breadth first
        from where it really leads (poses within a centimetre and a degree count as one),
        with every foot clear of the ball and the box."""
        self.face_west()
        for _ in range(max_moves):
            pose = self.pose()
            if self.window_error(pose, ball) == 0.0:
                if self.verified_stand is not None and np.array_equal(pose, self.verified_stand):
                    return True
                tried = self.try_on_copy(())
                if tried is not None and tried[2]:
                    return True
            if abs(wrap(WEST - pose[2])) > HEADING_TOLERANCE:
                self.face_west()
                continue
            best = self.look_ahead(pose, ball) if math.dist(pose[:2], ball) < PLAN_WITHIN_M else None
            if best is None:  # far, or no plan: set the lattice of whole steps, then close in
                best = self.far_move(pose, ball)
                if best is None:
                    return False
            for word in best:
                self.move(word)
        return False

    def far_move(self, pose: np.ndarray, ball):
        """Away from the ball: a turned step when it brings the lattice of whole steps
        LATTICE_GAIN_M nearer the grasp window (and the lattice is off by more than
        LATTICE_TOLERANCE_M), else the clear plain step that gets nearest."""
        options = {}
        for macro in MACROS:
            poses, clear = self.plan(pose, [macro])
            if clear:
                options[macro] = poses[-1]
        if not options:
            return None
        now = self.lattice_error(pose, ball)
        if now > LATTICE_TOLERANCE_M:
            turned = [(self.lattice_error(end, ball), self.window_error(end, ball), macro)
                      for macro, end in options.items() if len(macro) > 1]
            if turned and min(turned)[0] <= now - LATTICE_GAIN_M:
                return min(turned)[2]
        plain = [(self.window_error(end, ball), macro) for macro, end in options.items() if len(macro) == 1]
        return min(plain)[1] if plain else None

    def lattice_error(self, pose: np.ndarray, ball) -> float:
        """How far from the grasp window whole plain steps from ``pose`` can get at best
        (m): the window's distance from the ball's place in the body frame, modulo the
        learned step lengths along and across. Turned steps change it; plain steps keep
        it, so far from the ball the operator first sets it to 0, then walks straight."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        dx, dy = ball[0] - pose[0], ball[1] - pose[1]
        ahead, left = c * dx + s * dy, -s * dx + c * dy
        along = (abs(self.model["step_forward"][0]) + abs(self.model["step_backward"][0])) / 2
        across = (abs(self.model["step_left"][1]) + abs(self.model["step_right"][1])) / 2

        def residual(value: float, window: tuple[float, float], step: float) -> float:
            lo, hi = window
            n_low, n_high = math.floor((value - hi) / step), math.ceil((value - lo) / step)
            return min(max(lo - (value - n * step), 0.0, (value - n * step) - hi)
                       for n in range(n_low, n_high + 1))

        return math.hypot(residual(ahead, GRASP_AHEAD, along), residual(left, GRASP_LEFT, across))

    def search(self, pose: np.ndarray, ball, depth_limit: int = PLAN_DEPTH):
        """(first macro, seconds) of the quickest clear plan that ends in the grasp window,
        found breadth first over at most ``depth_limit`` macros; None if there is none."""
        if self.window_error(pose, ball) == 0.0:
            return (), 0.0
        frontier = [(pose, None, 0.0)]
        seen = {self._key(pose)}
        for depth in range(depth_limit):
            reach = (depth_limit - depth - 1) * MACRO_REACH_M  # what the moves left can cover
            found, grown = [], []
            for start, first, cost in frontier:
                for macro in MACROS:
                    poses, clear = self.plan(start, [macro])
                    if not clear:
                        continue
                    end = poses[-1]
                    key = self._key(end)
                    if key in seen:
                        continue
                    seen.add(key)
                    entry = (end, first or macro, cost + seconds_of(macro))
                    error = self.window_error(end, ball)
                    if error == 0.0:
                        found.append(entry)
                    elif error <= reach:
                        grown.append(entry)
            if found:
                _, first, cost = min(found, key=lambda e: e[2])
                return first, cost
            frontier = grown
        return None

    def look_ahead(self, pose: np.ndarray, ball):
        """The first macro of the quickest way into the grasp window: each clear macro is
        tried on a copy of the robot (a forked process: the twin and the pipeline exactly
        as they are), and the rest of the way is planned from where it really leads. A
        macro that moves the ball is not taken, nor one that ends in the window at a stand
        where the grasp, tried on the copy, does not put the ball in the box. None if no
        way is found."""
        best = None
        for macro in MACROS:
            _, clear = self.plan(pose, [macro])
            if not clear:
                continue
            outcome = self.try_on_copy(macro)
            if outcome is None:
                continue
            end, ball_after, placed = outcome
            if math.dist(ball_after, ball) > BALL_MOVED_M:
                continue
            if placed is not None:  # it ends in the window: the grasp was tried there
                rest = ((), 0.0) if placed else None
            else:
                rest = self.search(end, ball, PLAN_DEPTH - 1)
            if rest is None:
                continue
            cost = seconds_of(macro) + rest[1]
            if best is None or cost < best[1]:
                best = (macro, cost, end if placed else None)
        if best is None:
            return None
        self.verified_stand = best[2]
        return best[0]

    def try_on_copy(self, macro):
        """(body pose, ball x y, placed) after ``macro`` on a forked copy of this operator,
        robot and all; ``placed`` is None unless the copy ended in the grasp window, then
        whether its grasp put the ball in the box. None if the copy failed."""
        read, write = os.pipe()
        pid = os.fork()
        if pid == 0:  # the copy: move, report, leave without running any clean-up
            try:
                os.close(read)
                self.frame_path = None  # the copy renders nothing
                for word in macro:
                    self.move(word)
                pose, ball = self.pose().tolist(), list(self.twin.ball()[:2])
                placed = None
                if self.window_error(self.pose(), np.array(ball)) == 0.0:
                    self.grasp_and_place(np.array(self.twin.scene.box_xy))
                    placed = bool(self.twin.ball_in_box())
                os.write(write, json.dumps([pose, ball, placed]).encode())
            finally:
                os._exit(0)
        os.close(write)
        with os.fdopen(read, "rb") as reply:
            data = reply.read()
        os.waitpid(pid, 0)
        if not data:
            return None
        pose, ball, placed = json.loads(data)
        return np.array(pose), np.array(ball), placed

    @staticmethod
    def _key(pose: np.ndarray) -> tuple[int, int, int]:
        return (round(pose[0] * 100), round(pose[1] * 100), round(math.degrees(pose[2])))

    def grasp_and_place(self, box) -> bool:
        """Switch mode, grasp the ball, carry it over the box, open, switch back; True if
        the ball was lifted."""
        self.say("switch_mode")
        self.say("gripper_open")
        lifted = grasp_ball(self.twin, self.say, box)
        if lifted is None:
            self.log.append(f"{self.t:7.2f} the ball is out of reach")
            self.say("switch_mode")
            return False
        self._render_frame()
        if lifted and not carry_over_box(self.twin, self.say):
            self.log.append(f"{self.t:7.2f} the ball is not over the box: put down, not dropped")
        self.say("gripper_open")
        self.wait(2.0)
        # Closed again before the limb goes back to stance: it stands on its fingertips
        # (open, the floor pushes them apart to 1.6 rad and the robot walks on them).
        self.say("gripper_close")
        self.say("switch_mode")
        return lifted

    def _render_frame(self) -> None:
        if self.frame_path is None or self.frame is not None:
            return
        from morphoarms_ros.twin.render import RenderError, render_frame

        try:
            self.frame = str(render_frame(self.twin, self.frame_path))
        except RenderError as exc:
            self.log.append(f"{self.t:7.2f} no frame: {exc}")

    def walk_home(self, home) -> None:
        """East first, away from the box, then north and east to the start."""
        for _ in range(40):
            if math.hypot(*(np.asarray(home) - self.pose()[:2])) < HOME_TOLERANCE:
                return
            if abs(wrap(WEST - self.pose()[2])) > HEADING_TOLERANCE:
                self.face_west()
            a, l = self.in_body_frame(home)
            if abs(a) >= abs(l) or self.in_body_frame(self.twin.scene.box_xy)[0] < 0.65:
                self.say("step_backward" if a < 0 else "step_forward")
            else:
                self.say("step_left" if l > 0 else "step_right")


def run_task(op: Operator) -> dict:
    scene = op.twin.scene
    box = np.array(scene.box_xy)
    op.wait(2.0)  # the bridge's start-up writes
    trials = 0
    walked_at = None
    while trials < 3 and not op.twin.ball_in_box():
        trials += 1
        ball = np.array(op.twin.ball())
        op.log.append(f"{op.t:7.2f} trial {trials}: ball at {np.round(ball, 3).tolist()}")
        if not op.walk_to_ball(ball[:2]):
            op.log.append(f"{op.t:7.2f} no stand found for the ball")
            break
        walked_at = op.t if walked_at is None else walked_at
        if not op.grasp_and_place(box):
            op.log.append(f"{op.t:7.2f} the ball was not lifted")
    placed_at = op.t
    op.walk_home(scene.robot_xy)
    op.wait(1.0)
    op.pipeline.finish(int(round(op.t * 1e9)))
    x, y, yaw = op.pose()
    return {"walk_to_goal_s": None if walked_at is None else round(walked_at, 2),
            "telemanipulation_s": None if walked_at is None else round(placed_at - walked_at, 2),
            "walk_back_s": round(op.t - placed_at, 2), "trials": trials, "duration_s": round(op.t, 2),
            "ball_in_box": op.twin.ball_in_box(), "ball": [round(v, 3) for v in op.twin.ball()],
            "final_body_pose": {"x": round(x, 3), "y": round(y, 3), "yaw_deg": round(math.degrees(yaw), 1)},
            "home_distance_m": round(math.hypot(x - scene.robot_xy[0], y - scene.robot_xy[1]), 3)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(REPO / "data" / "paper_task_session"))
    parser.add_argument("--force", action="store_true", help="replace an existing --out")
    parser.add_argument("--frame", default=None,
                        help="render the lifted grasp to this PNG (needs EGL; must not exist)")
    args = parser.parse_args()
    out = Path(args.out)
    if args.frame and Path(args.frame).exists() and not args.force:
        print(f"error: {args.frame} exists; pass --force to replace it", file=sys.stderr)
        return 1
    if out.exists():
        if not args.force or not (out / "outcome.json").exists():
            print(f"error: {out} exists" + ("" if args.force else "; pass --force to replace it")
                  + ("" if not args.force else " and is not a paper-task session"), file=sys.stderr)
            return 1
        shutil.rmtree(out)
    out.mkdir(parents=True)
    op = Operator()
    op.frame_path = Path(args.frame) if args.frame else None
    outcome = run_task(op)
    print("\n".join(op.log), file=sys.stderr)
    print(json.dumps(outcome), file=sys.stderr)
    frames = gesture_trajectory(op.gestures, rate=RATE_HZ, duration=op.t, motion=MOTION)
    write_hand_bag(out / "bag", frames, params_yaml=gait_params_yaml())  # the gait it ran with
    check = replay_physics(out / "bag", trace=False)
    outcome["replay"] = {k: check.physics[k] for k in ("ball_in_box", "tipped_over", "final_body_pose",
                                                         "min_stability_margin_m")}
    outcome["commands"] = op.log
    (out / "outcome.json").write_text(json.dumps(outcome, indent=1) + "\n")
    print("\n".join(op.log[-8:]))
    print(json.dumps({k: v for k, v in outcome.items() if k != "commands"}, indent=1))
    return 0 if check.physics["ball_in_box"] and not check.physics["tipped_over"] else 1


if __name__ == "__main__":
    sys.exit(main())
