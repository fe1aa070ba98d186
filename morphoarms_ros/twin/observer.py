"""What the physics says about a run (pure, no ROS): the replay report's ``physics``.

:class:`PhysicsObserver` watches a :class:`Twin` step by step (peak servo torques,
saturation) and at a sampling period (support polygon and stability margin, foot slip,
tip-over), and is told when each primitive starts and ends, so it can give each
primitive's body displacement in the body frame at its start.
"""
from __future__ import annotations

import math

import numpy as np

from firmware_bridge.joints import JOINT_NAMES, LIMBS
from morphoarms_ros.twin.physics import LISTENER_PERIOD, TIP_TILT_RAD, Twin

#: Period of the margin / slip / tip-over samples (s of twin time); servo torques are
#: read every LISTENER_PERIOD (10 ms).
SAMPLE_PERIOD = 0.02
#: A servo applying at least this fraction of its stall torque is saturated.
SATURATED = 0.999


def convex_hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise hull (Andrew's monotone chain); collinear points dropped."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _segment_distance(p, a, b) -> float:
    ax, ay = b[0] - a[0], b[1] - a[1]
    length2 = ax * ax + ay * ay
    u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
    return math.hypot(p[0] - a[0] - u * ax, p[1] - a[1] - u * ay)


def stability_margin(point: tuple[float, float], support: list[tuple[float, float]]) -> float:
    """Distance of ``point`` inside the convex hull of ``support`` (m), negative outside;
    with fewer than three non-collinear points there is no inside, so the margin is minus
    the distance to the points' hull (a segment or a point); -inf without support."""
    hull = convex_hull(support)
    if not hull:
        return -math.inf
    if len(hull) < 3:
        return -_segment_distance(point, hull[0], hull[-1])
    inside = True
    nearest = math.inf
    for i, a in enumerate(hull):
        b = hull[(i + 1) % len(hull)]
        if (b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]) < 0:
            inside = False
        nearest = min(nearest, _segment_distance(point, a, b))
    return nearest if inside else -nearest


def body_frame_displacement(start: tuple[float, float, float],
                            end: tuple[float, float, float]) -> dict[str, float]:
    """dx, dy in the body frame at ``start`` and dyaw, from two (x, y, yaw) poses."""
    x0, y0, yaw0 = start
    x1, y1, yaw1 = end
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = x1 - x0, y1 - y0
    return {"dx": c * dx + s * dy, "dy": -s * dx + c * dy,
            "dyaw": math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0))}


class PhysicsObserver:
    """Attach to a twin with :meth:`attach`; it samples every ``sample_period`` of twin
    time. :meth:`report` takes the executed primitives (name, t_start, t_end in twin time)
    and gives the ``physics`` dict."""

    def __init__(self, twin: Twin, sample_period: float = SAMPLE_PERIOD):
        self.twin = twin
        self.sample_period = sample_period
        self.peak = np.zeros(len(JOINT_NAMES))
        self.saturated_steps = np.zeros(len(JOINT_NAMES), dtype=int)
        self.tipped_at: float | None = None
        self.slip = {limb: 0.0 for limb in LIMBS}
        #: One row per sample: t, x, y, yaw, margin, slip since the last sample.
        self.samples: list[tuple[float, float, float, float, float, float]] = []
        #: Per sample, each servo's largest |torque| / stall since the last sample.
        self.sample_peaks: list[np.ndarray] = []
        #: The ball's position (t, x, y, z) at each sample, with the task scene.
        self.ball_path: list[tuple[float, float, float, float]] = []
        self._since = np.zeros(len(JOINT_NAMES))
        self._next_sample = 0.0
        #: A foot's slip is the mean of its fingertips'.
        self._tips_per_foot = {limb: sum(1 for l in twin.foot_limbs.values() if l == limb)
                               for limb in LIMBS}
        #: Per foot geom in contact: where it touched down, and the farthest it strayed.
        self._anchors: dict[int, tuple[float, float, float]] = {}

    def attach(self) -> "PhysicsObserver":
        self.twin.step_listeners.append(self._on_step)
        self._sample(self.twin)
        return self

    def _on_step(self, twin: Twin) -> None:
        ratio = np.abs(twin.joint_torques()) / twin.stall
        np.maximum(self._since, ratio, out=self._since)
        self.saturated_steps += ratio >= SATURATED  # counts listener periods
        if twin.time + 1e-9 >= self._next_sample:
            self._sample(twin)

    def _sample(self, twin: Twin) -> None:
        t = twin.time
        self._next_sample = t + self.sample_period
        feet, body_on_floor, by_geom = twin.floor_contacts_by_geom()
        com = twin.centre_of_mass()
        margin = stability_margin((com[0], com[1]), [p for pts in feet.values() for p in pts])
        body = twin.body()
        if self.tipped_at is None and (body.tilt > TIP_TILT_RAD or body_on_floor):
            self.tipped_at = t
        # Slip: how far each foot geom's contact strays from where it touched down (the
        # largest distance per stance, so a rolling fingertip's jitter is not summed).
        slip = 0.0
        anchors = self._anchors
        limb_of = twin.foot_limbs
        kept = {}
        for geom, (x, y) in by_geom.items():
            x0, y0, strayed = anchors.get(geom, (x, y, 0.0))
            distance = math.hypot(x - x0, y - y0)
            if distance > strayed:
                share = (distance - strayed) / self._tips_per_foot[limb_of[geom]]
                self.slip[limb_of[geom]] += share
                slip += share
                strayed = distance
            kept[geom] = (x0, y0, strayed)
        self._anchors = kept
        self.samples.append((t, body.x, body.y, body.yaw, margin, slip))
        ball = twin.ball()
        if ball is not None:
            self.ball_path.append((t, ball[0], ball[1], ball[2]))
        np.maximum(self.peak, self._since, out=self.peak)
        self.sample_peaks.append(self._since.copy())
        self._since[:] = 0.0

    def path_samples(self) -> list[tuple[float, float, float, float]]:
        """The body's path: (t, x, y, yaw) at each sample."""
        return [s[:4] for s in self.samples]

    # -- the report ----------------------------------------------------------------------------
    def _index(self, t: float) -> int:
        """The last sample at or before ``t`` (the first if none)."""
        times = self._times
        lo, hi = 0, len(times)
        while lo < hi:
            mid = (lo + hi) // 2
            if times[mid] <= t + 1e-9:
                lo = mid + 1
            else:
                hi = mid
        return max(0, lo - 1)

    def primitive_summary(self, name: str, t_start: float, t_end: float) -> dict:
        self._times = [s[0] for s in self.samples]
        i, j = self._index(t_start), self._index(t_end)
        a, b = self.samples[i], self.samples[j]
        rows = self.samples[i + 1:j + 1]
        margins = [r[4] for r in self.samples[i:j + 1] if not math.isinf(r[4])]
        peaks = np.max(self.sample_peaks[i + 1:j + 1], axis=0) if j > i else self.sample_peaks[i]
        by_kind: dict[str, float] = {}
        for joint, value in zip(JOINT_NAMES, peaks):
            kind = joint.split("_", 1)[1]
            by_kind[kind] = max(by_kind.get(kind, 0.0), float(value))
        return {"name": name, "t_start": round(t_start, 4), "t_end": round(t_end, 4),
                **{k: round(v, 5) for k, v in body_frame_displacement(a[1:4], b[1:4]).items()},
                "slip_m": round(sum(r[5] for r in rows), 5),
                "min_stability_margin_m": round(min(margins), 5) if margins else None,
                "peak_torque_ratio_by_kind": {k: round(v, 4) for k, v in by_kind.items()}}

    def tipped_during(self, primitives) -> str | None:
        if self.tipped_at is None:
            return None
        for name, t_start, t_end in primitives:
            if t_start - 1e-9 <= self.tipped_at <= t_end + 1e-9:
                return name
        return None

    def report(self, primitives=()) -> dict:
        """The ``physics`` section: ``primitives`` is [(name, t_start, t_end)]."""
        twin = self.twin
        self._sample(twin)
        body = twin.body()
        margins = [s[4] for s in self.samples if not math.isinf(s[4])]
        ball = twin.ball()
        return {
            "tipped_over": self.tipped_at is not None,
            "tipped_at": None if self.tipped_at is None else round(self.tipped_at, 4),
            "tipped_during": self.tipped_during(primitives),
            "primitives": [self.primitive_summary(*p) for p in primitives],
            "peak_torque_ratio": dict(zip(JOINT_NAMES, (round(float(v), 4) for v in self.peak))),
            "saturated_s": {n: round(float(s) * LISTENER_PERIOD, 3)
                            for n, s in zip(JOINT_NAMES, self.saturated_steps) if s},
            "min_stability_margin_m": round(min(margins), 5) if margins else None,
            "slip_m": {limb: round(v, 5) for limb, v in self.slip.items()},
            "ball_in_box": twin.ball_in_box(),
            "ball": None if ball is None else [round(v, 4) for v in ball],
            "final_body_pose": {"x": round(body.x, 5), "y": round(body.y, 5),
                                "z": round(body.z, 5), "yaw": round(body.yaw, 5)},
        }
