"""The one builder every gait type plans with: joint paths accumulated from a start pose,
each move starting where the last one ended, then timed within the servos' speed."""
from __future__ import annotations

import math
from typing import Callable, Iterable, Mapping, Sequence

from firmware_bridge.joints import JOINT_NAMES, LIMB_KINDS, LIMBS, STANCE, joint_name
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.trajectory import Path, PlanError, Trajectory, Vector, timed, to_vector
from morphoarms_ros.kinematics import (LIMB_DIRECTIONS, IKError, forward_kinematics,
                                       inverse_kinematics, inverse_kinematics_many,
                                       lift_compensation, limb_angles,
                                       straight_line_compensation, theta_tilde)

#: Leading limb of each step direction (the walking directions are along the limbs).
STEP_LEADING_LIMB = {"step_forward": "front", "step_backward": "back",
                     "step_left": "left", "step_right": "right"}
OPPOSITE_LIMB = {"front": "back", "back": "front", "left": "right", "right": "left"}
#: The order in which the authors' controller returns the limbs to the initial position.
RETURN_ORDER = ("front", "back", "left", "right")

#: Moves along the neighbours' edge tried for a sway, smallest first (m).
SWAY_ALONG_M = tuple(sorted((k * 0.005 * sign for k in range(17) for sign in (1, -1)), key=abs))
#: Parts of the sway tried when the whole would take a standing limb out of its limits
#: (after a turn in place every shoulder is at its limit).
SWAY_FRACTIONS = (1.0, 0.75, 0.5, 0.25)
THETA1_INIT = -STANCE["upper_arm"]  # positive stance angle of the upper arm (30 deg)
STILL = 1e-9


def toward(limb: str, leading: str) -> float:
    """+1 or -1: the sign of a shoulder turn that swings ``limb`` towards ``leading``."""
    return 1.0 if math.sin(LIMB_DIRECTIONS[leading] - LIMB_DIRECTIONS[limb]) > 0 else -1.0


def step_limbs(word: str) -> tuple[str, str, list[str]]:
    """(leading, trailing, [the two side limbs]) of a step command."""
    leading = STEP_LEADING_LIMB[word]
    trailing = OPPOSITE_LIMB[leading]
    return leading, trailing, [l for l in LIMBS if l not in (leading, trailing)]


def j(limb: str, kind: str) -> str:
    return joint_name(limb, kind)


def limb_goals(limb: str, angles) -> dict[str, float]:
    """The three limb joints of ``limb`` (shoulder, upper arm, forearm) by joint name."""
    return {j(limb, k): v for k, v in zip(LIMB_KINDS, angles)}


def compensation(config: GaitConfig, shoulder: float) -> float:
    """xi for a supporting shoulder at ``shoulder`` during the sweep (config's formula)."""
    geometry = config.geometry
    extreme = config["step.sweep_angle"]
    formula = config["step.xi_formula"]
    if formula == "straight":
        return straight_line_compensation(shoulder, extreme, THETA1_INIT, geometry.upper_arm,
                                          geometry.shoulder_link)
    link = geometry.shoulder_link if formula == "corrected" else 0.0
    return lift_compensation(theta_tilde(shoulder, extreme), THETA1_INIT, geometry.upper_arm, link)


def sweep_side_limbs(config: GaitConfig, side, signs: Mapping[str, float], s: float) -> dict[str, float]:
    """The two supporting limbs at progress ``s`` of the sweep: shoulders from the forward
    extreme through 0 to the other, the body lifted by xi (upper arm lowered by xi,
    forearm raised by xi, so the forearm stays vertical)."""
    shoulder = config["step.sweep_angle"] * (1.0 - 2.0 * s)
    xi = compensation(config, shoulder)
    changes = {}
    for limb in side:
        changes[j(limb, "shoulder")] = signs[limb] * shoulder
        changes[j(limb, "upper_arm")] = STANCE["upper_arm"] - xi
        changes[j(limb, "forearm")] = STANCE["forearm"] + xi
    return changes


def check_sweep(config: GaitConfig) -> None:
    """PlanError if the xi formula has no solution over the sweep with this geometry."""
    extreme = config["step.sweep_angle"]
    try:
        for s in (0.0, 0.5, 1.0):
            compensation(config, extreme * (1 - 2 * s))
    except ValueError as exc:
        raise PlanError(f"sweep impossible with this geometry: {exc}") from None


class Builder:
    """Accumulates paths from a start pose; each move starts where the last one ended.
    The balanced gait sways the body before a single-limb lift; the others do not."""

    def __init__(self, config: GaitConfig, start: Mapping[str, float]):
        self.config = config
        self.pose = dict(start)
        self.start = to_vector(start)
        self.paths: list[Path] = []
        balanced = config.gait_type == "balanced"
        self.sway = config["balance.sway"] if balanced else 0.0
        #: The limbs' order when all go back to stance one by one.
        self.return_order = LIMBS if balanced else RETURN_ORDER

    def move(self, changes: Mapping[str, float], label: str) -> None:
        new = dict(self.pose)
        new.update(changes)
        before, after = to_vector(self.pose), to_vector(new)
        if max(abs(a - b) for a, b in zip(before, after)) > STILL:
            self.paths.append(Path(before, after, label=label))
        self.pose = new

    def curve(self, end_changes: Mapping[str, float], fn: Callable[[float], Mapping[str, float]],
              label: str, time_factor: float = 1.0,
              fn_many: Callable[[Sequence[float]], Mapping[str, Sequence[float]]] | None = None
              ) -> None:
        """A curved path: ``fn(s)`` gives the changing joints, the rest hold; ``fn_many``
        (optional) gives them for an array of s at once, {joint: values}."""
        base = dict(self.pose)
        before = to_vector(base)

        def at(s: float) -> Vector:
            point = dict(base)
            point.update(fn(s))
            return to_vector(point)

        many = None
        if fn_many is not None:
            def many(ss: Sequence[float]):
                import numpy as np

                columns = fn_many(ss)
                return np.stack([np.asarray(columns[name], dtype=float) if name in columns
                                 else np.full(len(ss), base[name]) for name in JOINT_NAMES], 1)

        self.pose.update(end_changes)
        self.paths.append(Path(before, to_vector(self.pose), curve=at, label=label,
                               time_factor=time_factor, curve_many=many))

    def lifted(self, limb: str, shoulder: float | None = None) -> dict[str, float]:
        changes = {j(limb, "upper_arm"): self.config["lift.upper_arm"],
                   j(limb, "forearm"): self.config["lift.forearm"]}
        if shoulder is not None:
            changes[j(limb, "shoulder")] = shoulder
        return changes

    def at_stance(self, limb: str) -> bool:
        return all(abs(self.pose[j(limb, k)] - STANCE[k]) <= STILL for k in STANCE)

    def standing_at_stance_angles(self, limb: str) -> bool:
        """Upper arm and forearm at stance (the shoulder anywhere): the foot is down."""
        return all(abs(self.pose[j(limb, k)] - STANCE[k]) <= STILL for k in ("upper_arm", "forearm"))

    def on_ground(self, limb: str) -> bool:
        return self.pose[j(limb, "upper_arm")] <= STANCE["upper_arm"] + 1e-6

    def reposition_together(self, limbs: Iterable[str], shoulders: Mapping[str, float]) -> None:
        """Lift ``limbs`` together, turn each shoulder to ``shoulders[limb]``, put them down
        together at the stance angles (the authors' step: both side limbs at once)."""
        limbs = [l for l in limbs
                 if not (self.standing_at_stance_angles(l)
                         and abs(self.pose[j(l, "shoulder")] - shoulders[l]) <= STILL)]
        if not limbs:
            return
        names = " and ".join(limbs)
        self.move({k: v for l in limbs for k, v in self.lifted(l).items()}, f"lift {names}")
        self.move({j(l, "shoulder"): shoulders[l] for l in limbs}, f"turn {names}")
        self.move({j(l, k): (shoulders[l] if k == "shoulder" else STANCE[k])
                   for l in limbs for k in LIMB_KINDS}, f"put down {names}")

    def reposition(self, limb: str, shoulder: float) -> None:
        """Lift ``limb``, turn its shoulder to ``shoulder``, put it down in stance; with a
        sway (balanced gait), the body first moves into the triangle of the other three
        feet and comes back once the limb is down again."""
        if self.at_stance(limb) and abs(self.pose[j(limb, "shoulder")] - shoulder) <= STILL:
            return
        offset = self.sway_offset(limb, shoulder) if self.on_ground(limb) else (0.0, 0.0)
        standing = [l for l in LIMBS if l != limb and self.on_ground(l)]
        restore = {l: limb_goals(l, limb_angles(self.pose, l)) for l in standing}
        if offset != (0.0, 0.0):
            self.shift_body(standing + [limb], offset, f"sway from {limb}")
        self.move(self.lifted(limb), f"lift {limb}")
        self.move({j(limb, "shoulder"): shoulder}, f"turn {limb}")
        down = {j(limb, "shoulder"): shoulder, j(limb, "upper_arm"): STANCE["upper_arm"],
                j(limb, "forearm"): STANCE["forearm"]}
        if offset == (0.0, 0.0):
            self.move(down, f"put down {limb}")
            return
        # Put the foot where the stance would, seen from the body once it is back.
        nominal = forward_kinematics(limb, (shoulder, STANCE["upper_arm"], STANCE["forearm"]),
                                     self.config.geometry)
        shifted = (nominal[0] - offset[0], nominal[1] - offset[1], nominal[2])
        self.move(self._ik(limb, shifted), f"put down {limb}")
        self.shift_body(standing + [limb], (-offset[0], -offset[1]), f"sway back from {limb}",
                        end={**restore, limb: down})

    def sway_offset(self, limb: str, shoulder: float) -> tuple[float, float]:
        """How far to move the body (body frame, m) so that its centre is ``self.sway``
        inside the triangle of the three feet other than ``limb``'s (no move if it is
        already). The move is across the neighbours' edge, plus the smallest move along
        it that keeps every standing limb, and ``limb`` put down at ``shoulder``, within
        the joint limits; if none does, the largest part of it that does."""
        sway = self.sway
        if sway <= 0.0:
            return (0.0, 0.0)
        i = LIMBS.index(limb)
        neighbours = (LIMBS[i - 1], LIMBS[(i + 1) % len(LIMBS)])
        opposite = LIMBS[(i + 2) % len(LIMBS)]
        geometry = self.config.geometry
        feet = {l: forward_kinematics(l, limb_angles(self.pose, l), geometry) for l in LIMBS}
        a, b, c = (feet[l] for l in (*neighbours, opposite))
        ex, ey = b.x - a.x, b.y - a.y
        length = math.hypot(ex, ey)
        ex, ey = ex / length, ey / length
        nx, ny = -ey, ex  # the edge's normal, pointing at the opposite foot
        if nx * (c.x - a.x) + ny * (c.y - a.y) < 0:
            nx, ny = -nx, -ny
        need = sway - (nx * -a.x + ny * -a.y)
        if need <= 0.0:
            return (0.0, 0.0)
        nominal = forward_kinematics(limb, (shoulder, STANCE["upper_arm"], STANCE["forearm"]),
                                     geometry)
        targets = [(l, feet[l]) for l in LIMBS if self.on_ground(l)] + [(limb, nominal)]
        for fraction in SWAY_FRACTIONS:
            for along in SWAY_ALONG_M:
                offset = (fraction * need * nx + along * ex, fraction * need * ny + along * ey)
                try:
                    for l, p in targets:
                        inverse_kinematics(l, (p.x - offset[0], p.y - offset[1], p.z), geometry,
                                           self.config.limits, near=limb_angles(self.pose, l))
                except IKError:
                    continue
                return offset
        return (0.0, 0.0)  # the standing limbs are at their limits: lift as the paper does

    def _ik(self, limb: str, target) -> dict[str, float]:
        try:
            angles = inverse_kinematics(limb, target, self.config.geometry, self.config.limits,
                                        near=limb_angles(self.pose, limb))
        except IKError as exc:
            raise PlanError(f"cannot sway the body: {exc}") from None
        return limb_goals(limb, angles)

    def shift_body(self, limbs: list[str], offset: tuple[float, float], label: str,
                   end: Mapping[str, Mapping[str, float]] | None = None) -> None:
        """Move the body by ``offset`` (body frame at the start, m) over the feet of
        ``limbs``, which stay where they are on the floor (a straight line, by IK)."""
        geometry = self.config.geometry
        feet = {l: forward_kinematics(l, limb_angles(self.pose, l), geometry) for l in limbs}
        start = {l: limb_angles(self.pose, l) for l in limbs}

        def at(s: float) -> dict[str, float]:
            changes = {}
            for l, p in feet.items():
                target = (p.x - s * offset[0], p.y - s * offset[1], p.z)
                angles = inverse_kinematics(l, target, geometry, None, near=start[l])
                changes.update(limb_goals(l, angles))
            return changes

        def at_many(ss):
            import numpy as np

            ss = np.asarray(ss, dtype=float)
            columns = {}
            for l, p in feet.items():
                targets = np.stack([p.x - ss * offset[0], p.y - ss * offset[1],
                                    np.full(len(ss), p.z)], 1)
                angles = inverse_kinematics_many(l, targets, geometry, start[l])
                for index, kind in enumerate(LIMB_KINDS):
                    values = angles[:, index]
                    values[ss >= 1.0] = final[j(l, kind)]
                    columns[j(l, kind)] = values
            return columns

        final = {}
        for l, p in feet.items():
            final.update(self._ik(l, (p.x - offset[0], p.y - offset[1], p.z)))
        for l, exact in (end or {}).items():
            final.update(exact)  # the pose the move is meant to end in, not its IK round-off
        self.curve(final, lambda s: final if s >= 1.0 else at(s), label,
                   time_factor=self.config["balance.sway_time_factor"], fn_many=at_many)

    def all_to_stance(self, order: tuple[str, ...] | None = None) -> None:
        """Every limb back to stance one at a time (the initial position); a limb already
        off the ground first. A no-op from stance."""
        order = order or self.return_order
        off_ground = [l for l in order if self.pose[j(l, "upper_arm")] > STANCE["upper_arm"] + 1e-6]
        for limb in off_ground + [l for l in order if l not in off_ground]:
            self.reposition(limb, 0.0)

    def trajectory(self, name: str, duration: float, min_duration: float = 0.0) -> Trajectory:
        return timed(name, self.start, self.paths, duration, self.config.joint_speed_vector,
                     self.config.limits, min_duration)
