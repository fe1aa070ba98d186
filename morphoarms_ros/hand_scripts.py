"""Scripted hand trajectories in the operator frame, for demos, tests and session generators.

Pure and ROS-free. :func:`gesture_trajectory` turns a list of intended gestures
(t, hand, command) into sampled hand positions: the hand rests at neutral, moves out along
the bound direction past the threshold, holds, and comes back; :func:`paced_gestures`
times a sequence of gestures to the gait's own timings. ``morphoarms mocap-sim`` sends
these as tracker data; the gesture core can consume them directly.
"""
from __future__ import annotations

import csv
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Protocol, Sequence

from morphoarms_ros.gestures import HANDS, Bindings, check_hand, direction_vector
from morphoarms_ros.vocabulary import Mode

Vec3 = tuple[float, float, float]

#: Where the hands rest, in the operator frame (m): in front of a seated operator.
DEFAULT_NEUTRAL: dict[str, Vec3] = {"left": (0.30, 0.20, 1.00), "right": (0.30, -0.20, 1.00)}


@dataclass(frozen=True)
class HandFrame:
    """Both hands at time ``t`` (s); None for a hand that is occluded in this frame."""
    t: float
    left: Vec3 | None
    right: Vec3 | None

    def position(self, hand: str) -> Vec3 | None:
        return self.left if hand == "left" else self.right


@dataclass(frozen=True)
class ScriptedGesture:
    """An intended gesture: start moving at ``t``; ``mode`` picks the binding when a
    command is bound differently per mode (None: any mode that binds it)."""
    t: float
    hand: str
    command: str
    mode: Mode | None = None


@dataclass(frozen=True)
class Motion:
    """How a scripted excursion looks: reach from neutral (m), time to get there and back
    (s, each), time held out (s)."""
    reach: float = 0.25
    move_time: float = 0.2
    hold_time: float = 0.4

    @property
    def duration(self) -> float:
        return 2 * self.move_time + self.hold_time

    def extent(self, s: float) -> float:
        """Distance out at ``s`` seconds into the excursion (smooth in and out)."""
        if s <= 0 or s >= self.duration:
            return 0.0
        if s < self.move_time:
            return self.reach * 0.5 * (1 - math.cos(math.pi * s / self.move_time))
        if s <= self.move_time + self.hold_time:
            return self.reach
        back = s - self.move_time - self.hold_time
        return self.reach * 0.5 * (1 + math.cos(math.pi * back / self.move_time))


def gesture_trajectory(gestures: Sequence[ScriptedGesture | tuple], rate: float = 100.0,
                       duration: float | None = None, motion: Motion = Motion(),
                       neutral: dict[str, Vec3] | None = None, mirror: bool = True,
                       bindings: Bindings | None = None, noise: float = 0.0, seed: int = 0,
                       dropouts: Iterable[tuple[float, float, str]] = ()) -> list[HandFrame]:
    """Sample both hands at ``rate`` Hz from t = 0 to ``duration`` (default: 0.5 s after
    the last excursion). Gestures are ScriptedGesture or (t, hand, command[, mode]) tuples;
    an excursion of one hand may not overlap the previous one of that hand.

    ``mirror`` must match the recogniser's: with it, a +y binding is reached by moving the
    hand to -y. ``noise`` adds Gaussian jitter (m, standard deviation, seeded);
    ``dropouts`` (t_start, t_end, hand) make the hand occluded (None) in that window.
    Raises ValueError for an unknown hand or a command not bound for that hand.
    """
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"rate must be positive, not {rate!r}")
    bindings = bindings or Bindings.load()
    rest = dict(DEFAULT_NEUTRAL if neutral is None else neutral)
    excursions: dict[str, list[tuple[float, Vec3]]] = {hand: [] for hand in HANDS}
    for item in sorted((g if isinstance(g, ScriptedGesture) else ScriptedGesture(*g)
                        for g in gestures), key=lambda g: g.t):
        hand = check_hand(item.hand)
        direction = bindings.direction_of(hand, item.command, item.mode)
        if direction is None:
            raise ValueError(f"{item.command} is not bound for the {hand} hand")
        x, y, z = direction_vector(direction)
        if mirror:
            y = -y
        previous = excursions[hand]
        if previous and item.t < previous[-1][0] + motion.duration:
            raise ValueError(f"{hand} gesture at t={item.t} overlaps the one at {previous[-1][0]}")
        excursions[hand].append((item.t, (x, y, z)))
    if duration is None:
        ends = [e[-1][0] + motion.duration for e in excursions.values() if e]
        duration = (max(ends) if ends else 0.0) + 0.5
    rng = random.Random(seed)
    drop = list(dropouts)
    frames = []
    for index in range(int(round(duration * rate)) + 1):
        t = index / rate
        positions = {}
        for hand in HANDS:
            if any(start <= t < end and h == hand for start, end, h in drop):
                positions[hand] = None
                continue
            out = (0.0, 0.0, 0.0)
            for start, vector in excursions[hand]:
                if start <= t < start + motion.duration:
                    extent = motion.extent(t - start)
                    out = (vector[0] * extent, vector[1] * extent, vector[2] * extent)
                    break
            base = rest[hand]
            jitter = (rng.gauss(0, noise), rng.gauss(0, noise), rng.gauss(0, noise)) if noise else (0, 0, 0)
            positions[hand] = (base[0] + out[0] + jitter[0], base[1] + out[1] + jitter[1],
                               base[2] + out[2] + jitter[2])
        frames.append(HandFrame(t=t, left=positions["left"], right=positions["right"]))
    return frames


# ------------------------------------------------------------------------ scripts

class Gait(Protocol):
    """What :func:`paced_gestures` needs of the gait core (morphoarms_ros.gait.GaitEngine):
    ``command(word, t)`` returning a result with ``accepted``, ``reason`` and ``t_end``."""

    def command(self, word: str, t: float): ...


def paced_gestures(sequence: Sequence[tuple[str, str, Mode | None]], gait: Gait,
                   start: float = 1.5, motion: Motion = Motion(),
                   settle: float = 0.5) -> list[ScriptedGesture]:
    """Time each (hand, command, mode) of ``sequence`` so the gait has finished the
    previous primitive when the next gesture fires: ``gait`` (a fresh gait core, with the
    configuration the robot runs) is given each command at the latest moment the
    recogniser can fire it (the end of the excursion), and the next gesture starts
    ``settle`` s after that primitive ends. A ``cancel_rotation`` is timed during the
    rotation it cancels. Raises ValueError if the gait refuses a command of the sequence
    (the script would not work on the robot)."""
    gestures: list[ScriptedGesture] = []
    free_from = start
    hand_free = {hand: 0.0 for hand in HANDS}
    for hand, command, mode in sequence:
        t = max(hand_free[hand], free_from if command != "cancel_rotation" else 0.0)
        if command == "cancel_rotation" and gestures:
            t = max(t, gestures[-1].t + motion.duration + settle)
        fire = t + motion.duration
        result = gait.command(command, fire)
        if not result.accepted:
            raise ValueError(f"the gait refuses {command} at {fire:.2f} s: {result.reason}")
        gestures.append(ScriptedGesture(t, hand, command, mode))
        hand_free[hand] = t + motion.duration + 0.05
        free_from = max(result.t_end, fire) + settle
    return gestures


_WALK = [("right", "step_forward", None), ("right", "step_left", None),
         ("left", "rotate_left", None), ("right", "step_backward", None),
         ("right", "step_right", None), ("left", "rotate_right", None)]


def _idle(rate: float, gait: Gait) -> list[HandFrame]:
    """Both hands resting at neutral with a little noise for 5 s (nothing should fire)."""
    return gesture_trajectory([], rate=rate, duration=5.0, noise=0.003)


def _walk(rate: float, gait: Gait) -> list[HandFrame]:
    """Locomotion: steps in all four directions and rotations left and right, each when
    the gait has finished the one before."""
    return gesture_trajectory(paced_gestures(_WALK, gait), rate=rate, noise=0.002)


def _every_binding(rate: float, gait: Gait) -> list[HandFrame]:
    """Every locomotion binding (a rotation cancelled halfway), switch mode, every
    manipulation binding, switch back, each when the gait can take it."""
    sequence = [("right", c, Mode.LOCOMOTION) for c in
                ("step_forward", "step_backward", "step_left", "step_right")]
    sequence += [("left", c, Mode.LOCOMOTION) for c in
                 ("rotate_left", "rotate_right", "cancel_rotation", "switch_mode")]
    sequence += [("right", c, Mode.MANIPULATION) for c in
                 ("arm_forward", "arm_backward", "arm_left", "arm_right", "arm_up", "arm_down")]
    sequence += [("left", c, Mode.MANIPULATION) for c in
                 ("gripper_open", "gripper_close", "switch_mode")]
    return gesture_trajectory(paced_gestures(sequence, gait), rate=rate)


def _occlusion(rate: float, gait: Gait) -> list[HandFrame]:
    """Three walk gestures with the hands occluded now and then (a lost marker): between
    gestures, during one, and just before and through one."""
    first, second, third = paced_gestures(_WALK[:3], gait)
    return gesture_trajectory([first, second, third], rate=rate, noise=0.002, dropouts=[
        (first.t + 1.0, first.t + 1.1, "right"), (second.t + 0.1, second.t + 0.25, "right"),
        (third.t - 0.5, third.t + 1.0, "left")])


#: Named scripts for ``morphoarms mocap-sim --script NAME``: (rate in Hz, a fresh gait
#: core with the robot's configuration) -> frames.
SCRIPTS: dict[str, Callable[[float, Gait], list[HandFrame]]] = {
    "idle": _idle, "walk": _walk, "every-binding": _every_binding, "occlusion": _occlusion,
}


# ---------------------------------------------------------------------------- files

TRAJECTORY_COLUMNS = ("t", "left_x", "left_y", "left_z", "right_x", "right_y", "right_z")


def save_trajectory(path: str | Path, frames: Iterable[HandFrame]) -> None:
    """CSV with TRAJECTORY_COLUMNS (operator frame, m); empty cells for an occluded hand."""
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(TRAJECTORY_COLUMNS)
        for frame in frames:
            row = [repr(frame.t)]
            for hand in HANDS:
                position = frame.position(hand)
                row += [repr(v) for v in position] if position else ["", "", ""]
            writer.writerow(row)


def load_trajectory(path: str | Path) -> list[HandFrame]:
    """Read a :func:`save_trajectory` CSV; ValueError naming the line for bad rows or
    times that go backwards."""
    from morphoarms_ros.inputs import check_regular_file

    check_regular_file(path, "the trajectory")   # a FIFO or /dev/zero would hang or fill memory
    frames: list[HandFrame] = []
    with open(path, newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None or tuple(h.strip() for h in header) != TRAJECTORY_COLUMNS:
            raise ValueError(f"{path}: expected the header {','.join(TRAJECTORY_COLUMNS)}")
        for line, row in enumerate(reader, 2):
            if not row:
                continue
            if len(row) != len(TRAJECTORY_COLUMNS):
                raise ValueError(f"{path}:{line}: expected {len(TRAJECTORY_COLUMNS)} columns")
            try:
                t = float(row[0])
                hands = [_cells(row[1:4]), _cells(row[4:7])]
            except ValueError as exc:
                raise ValueError(f"{path}:{line}: {exc}") from None
            if not math.isfinite(t) or (frames and t < frames[-1].t):
                raise ValueError(f"{path}:{line}: time {row[0]} is not finite or goes backwards")
            frames.append(HandFrame(t=t, left=hands[0], right=hands[1]))
    return frames


def _cells(cells: Sequence[str]) -> Vec3 | None:
    if all(not c.strip() for c in cells):
        return None
    x, y, z = (float(c) for c in cells)
    return (x, y, z)
