"""Joint trajectories: a sequence of segments, each a path through joint space followed
with a smooth time law (cubic smoothstep: zero velocity at both ends of a segment)."""
from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass
from typing import Callable, Iterator, Mapping, Sequence

import numpy as np  # at import, not on the first command (about 0.1 s)

from firmware_bridge.joints import JOINT_NAMES, JointLimits, LimitError

Vector = tuple[float, ...]

#: Peak of d/du (3u^2 - 2u^3): a segment's fastest joint runs 1.5 x its mean speed.
SMOOTHSTEP_PEAK = 1.5
#: Samples per curved segment for its limit check and its path-speed estimate.
CURVE_SAMPLES = 256
#: Margin on the path speed of curved segments estimated from samples.
CURVE_SPEED_MARGIN = 1.02

_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


def to_vector(pose: Mapping[str, float]) -> Vector:
    return tuple(float(pose[name]) for name in JOINT_NAMES)


def to_pose(vector: Sequence[float]) -> dict[str, float]:
    return dict(zip(JOINT_NAMES, vector))


def smoothstep(u: float) -> float:
    u = 0.0 if u <= 0.0 else 1.0 if u >= 1.0 else u
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class Path:
    """A path q(s), s in [0, 1]: a straight line from ``start`` to ``end``, or a curve
    given by ``curve(s)`` (full 16-joint vector)."""

    start: Vector
    end: Vector
    curve: Callable[[float], Vector] | None = None
    label: str = ""
    #: The curve at many s at once (an array of s -> an (N, 16) array), where one call is
    #: much cheaper than N: the limit check and the speed bound sample CURVE_SAMPLES + 1.
    curve_many: Callable[[Sequence[float]], Sequence[Sequence[float]]] | None = None
    #: Multiplies the path's share of its trajectory's time (timed()).
    time_factor: float = 1.0
    #: A path that must take this long (s), unless the servos' speed needs longer; the
    #: other paths share what is left of the trajectory's duration.
    fixed_time: float | None = None

    def at(self, s: float) -> Vector:
        if self.curve is not None:
            return self.curve(s)
        return tuple([a + d * s for a, d in zip(self.start, self._deltas)])

    @functools.cached_property
    def _deltas(self) -> Vector:
        """end - start, per joint (a line's direction, computed once)."""
        return tuple(b - a for a, b in zip(self.start, self.end))

    @functools.cached_property
    def _curve_points(self):
        """The curve at s = i / CURVE_SAMPLES, i = 0 .. CURVE_SAMPLES: a (257, 16) array."""
        if self.curve_many is not None:
            return np.asarray(self.curve_many(np.arange(CURVE_SAMPLES + 1) / CURVE_SAMPLES),
                              dtype=float)
        return np.array([self.curve(i / CURVE_SAMPLES) for i in range(CURVE_SAMPLES + 1)])

    def path_speed(self, speed_limits: Sequence[float] | None = None) -> float:
        """max |dq/ds| over joints and s (exact for a line, sampled for a curve); with
        ``speed_limits`` (rad/s per joint), each joint's |dq/ds| divided by its limit."""
        scale = [1.0] * len(self.start) if speed_limits is None else [1.0 / v for v in speed_limits]
        if self.curve is None:
            return max(abs(b - a) * k for a, b, k in zip(self.start, self.end, scale))
        steps = np.abs(np.diff(self._curve_points, axis=0)) * np.asarray(scale)
        return float(steps.max()) * CURVE_SAMPLES * CURVE_SPEED_MARGIN

    def check(self, limits: JointLimits) -> None:
        """Raise LimitError if any point of the path leaves the limits (a line is inside
        if its ends are; a curve is checked at its samples)."""
        if self.curve is None:
            lows, highs = map(min, zip(self.start, self.end)), map(max, zip(self.start, self.end))
        else:
            points = self._curve_points
            lows, highs = points.min(0).tolist(), points.max(0).tolist()
        for name, low, high in zip(JOINT_NAMES, lows, highs):
            limits.check(name, low)
            limits.check(name, high)

    def is_still(self) -> bool:
        return self.curve is None and self.path_speed() < 1e-12


@dataclass(frozen=True)
class Trajectory:
    """Timed segments of one primitive; ``sample(t)`` with t in seconds from its start."""

    name: str
    paths: tuple[Path, ...]
    durations: tuple[float, ...]
    start: Vector
    #: The duration the primitive was asked to take; ``duration`` is longer when the
    #: servos' speed does not allow it (see :attr:`stretched`).
    requested: float = 0.0

    def __post_init__(self):
        ends, total = [], 0.0
        for d in self.durations:
            total += d
            ends.append(total)
        object.__setattr__(self, "_ends", tuple(ends))

    @property
    def duration(self) -> float:
        return self._ends[-1] if self._ends else 0.0

    @property
    def stretched(self) -> bool:
        """True when the servos' speed made this primitive longer than it was asked to be."""
        return self.duration > self.requested + 1e-9

    @property
    def end(self) -> Vector:
        return self.paths[-1].end if self.paths else self.start

    def sample_vector(self, t: float) -> Vector:
        if not self.paths or t <= 0.0:
            return self.start
        if t >= self.duration:
            return self.end
        i = bisect.bisect_right(self._ends, t)
        i = min(i, len(self.paths) - 1)
        t0 = self._ends[i] - self.durations[i]
        u = (t - t0) / self.durations[i] if self.durations[i] > 0 else 1.0
        return self.paths[i].at(smoothstep(u))

    def sample(self, t: float) -> dict[str, float]:
        """All 16 joint goals ``t`` seconds after the start (held at the ends)."""
        return to_pose(self.sample_vector(t))

    def times(self, rate: float) -> Iterator[float]:
        """0, 1/rate, ... up to and including the end."""
        steps = int(math.floor(self.duration * rate + 1e-9))
        for i in range(steps + 1):
            yield i / rate
        if self.duration - steps / rate > 1e-9:  # not the last sample again, rounded
            yield self.duration

    def segment_labels(self) -> list[tuple[float, float, str]]:
        """(t_start, t_end, label) of every segment."""
        return [(end - d, end, p.label) for p, d, end in zip(self.paths, self.durations, self._ends)]


class PlanError(ValueError):
    """A primitive cannot be planned from this pose (a limit, an unreachable target)."""


def timed(name: str, start: Vector, paths: Sequence[Path], duration: float,
          speed_limits: Sequence[float], limits: JointLimits, min_duration: float = 0.0) -> Trajectory:
    """Share ``duration`` among ``paths`` in proportion to their path speed relative to
    each joint's speed limit (times each path's time_factor), so that every segment peaks
    at the same share of its servos' speed; stretch the whole if that peak would exceed
    ``speed_limits`` (rad/s per joint, JOINT_NAMES order). A path with a ``fixed_time``
    takes that long (or what its servos need); with ``duration`` 0 the other paths go as
    fast as the servos allow, which is not a stretch. Raises PlanError if any path leaves
    ``limits``."""
    moving = [p for p in paths if not p.is_still()]
    for path in moving:
        try:
            path.check(limits)
        except LimitError as exc:
            where = f" ({path.label})" if path.label else ""
            raise PlanError(f"out of limits{where}: {exc}") from None
    if not moving:
        return Trajectory(name, (), (), start, requested=duration)
    requested = max(duration, min_duration)
    fixed = {i: max(p.fixed_time, SMOOTHSTEP_PEAK * p.path_speed(speed_limits))
             for i, p in enumerate(moving) if p.fixed_time is not None}
    asked_fixed = sum(moving[i].fixed_time for i in fixed)
    shared = [p for i, p in enumerate(moving) if i not in fixed]
    times: dict[int, float] = dict(fixed)
    if shared:
        weights = [max(p.path_speed(speed_limits), 1e-9) * p.time_factor for p in shared]
        total_weight = sum(weights)
        needed = SMOOTHSTEP_PEAK * total_weight / min(p.time_factor for p in shared)
        if requested <= 0.0:  # no duration asked: the shared paths go as fast as the servos allow
            requested = asked_fixed + needed
        total = max(requested - sum(fixed.values()), needed)
        rest = iter(total * w / total_weight for w in weights)
        times.update({i: next(rest) for i in range(len(moving)) if i not in fixed})
    return Trajectory(name, tuple(moving), tuple(times[i] for i in range(len(moving))), start,
                      requested=requested)
