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
#: Listener periods of servo torques logged before they are reduced into the peaks.
TORQUE_BLOCK = 256
#: A primitive's displacement is read once the body has settled after its planned end:
#: the first sample at which the body moved less than SETTLED_M and turned less than
#: SETTLED_RAD over the last SETTLE_WINDOW_S, or at the next primitive's start, or
#: SETTLE_MAX_S after the end, whichever comes first (docs/twin.md, "When a step is read").
SETTLE_WINDOW_S = 0.1
SETTLED_M = 0.0005
SETTLED_RAD = math.radians(0.05)
SETTLE_MAX_S = 2.0


def _half_hull(pts) -> list[tuple[float, float]]:
    """One chain of Andrew's monotone chain over ``pts`` (sorted): the points that turn
    left; the cross product is written out (this runs at every sample)."""
    chain: list[tuple[float, float]] = []
    for p in pts:
        px, py = p
        while len(chain) >= 2:
            (ox, oy), (ax, ay) = chain[-2], chain[-1]
            if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) <= 1e-12:
                chain.pop()
            else:
                break
        chain.append(p)
    return chain


def convex_hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Counter-clockwise hull (Andrew's monotone chain); collinear points dropped."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    return _half_hull(pts)[:-1] + _half_hull(reversed(pts))[:-1]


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
    # Each edge (a, b) of the hull, _segment_distance and the side test written out (this
    # runs at every sample): the same arithmetic, in the same order.
    px, py = point
    inside = True
    nearest = math.inf
    ax, ay = hull[-1]
    for bx, by in hull:
        ex, ey = bx - ax, by - ay
        if ex * (py - ay) - ey * (px - ax) < 0:
            inside = False
        length2 = ex * ex + ey * ey
        u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((px - ax) * ex + (py - ay) * ey) / length2))
        distance = math.hypot(px - ax - u * ex, py - ay - u * ey)
        if distance < nearest:
            nearest = distance
        ax, ay = bx, by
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
        self._peak = np.zeros(len(JOINT_NAMES))
        self._saturated_steps = np.zeros(len(JOINT_NAMES), dtype=int)
        self.tipped_at: float | None = None
        self.slip = {limb: 0.0 for limb in LIMBS}
        #: One row per sample: t, x, y, yaw, margin, slip since the last sample.
        self.samples: list[tuple[float, float, float, float, float, float]] = []
        self._sample_peaks: list[np.ndarray] = []
        #: The ball's position (t, x, y, z) at each sample, with the task scene.
        self.ball_path: list[tuple[float, float, float, float]] = []
        self._since = np.zeros(len(JOINT_NAMES))
        self._next_sample = 0.0
        #: A foot's slip is the mean of its fingertips'.
        tips = [limb for geom, limb in twin.foot_limbs.items()
                if "_foot_" in twin.model.geom(geom).name]  # the fingertip spheres
        self._tips_per_foot = {limb: max(1, tips.count(limb)) for limb in LIMBS}
        #: Per foot geom in contact: where it touched down, and the farthest it strayed.
        self._anchors: dict[int, tuple[float, float, float]] = {}
        # The servo torques of each listener period are logged raw and reduced in blocks
        # (see _reduce_torques): a dozen small numpy operations every 10 ms cost more than
        # the physics they watch.
        self._torque_log = np.empty((TORQUE_BLOCK, len(JOINT_NAMES)))
        self._logged = 0
        #: For each sample not yet reduced: how many rows of the log it comes after.
        self._sample_rows: list[int] = []
        self._times: list[float] = []  # the samples' times, for _index

    def attach(self) -> "PhysicsObserver":
        self.twin.step_listeners.append(self._on_step)
        self._sample(self.twin)
        return self

    def _on_step(self, twin: Twin) -> None:
        self._torque_log[self._logged] = twin.torque_view
        self._logged += 1
        if twin.time + 1e-9 >= self._next_sample:
            self._sample(twin)
        if self._logged == TORQUE_BLOCK:
            self._reduce_torques()

    def _reduce_torques(self) -> None:
        """Fold the logged torques into the peaks: each servo's peak |torque| / stall, the
        listener periods it was saturated, and each sample's peaks since the one before."""
        rows, marks = self._logged, self._sample_rows
        ratio = np.abs(self._torque_log[:rows]) / self.twin.stall
        self._saturated_steps += np.count_nonzero(ratio >= SATURATED, axis=0)
        if marks:
            peaks = np.zeros((len(marks), len(JOINT_NAMES)))
            starts = np.array([0] + marks[:-1])
            filled = np.flatnonzero(starts < np.array(marks))
            if filled.size:  # the rows up to the last sample, split at each sample
                peaks[filled] = np.maximum.reduceat(ratio[:marks[-1]], starts[filled], axis=0)
            np.maximum(peaks[0], self._since, out=peaks[0])  # the rows of the block before
            np.maximum(self._peak, peaks.max(axis=0), out=self._peak)
            self._sample_peaks.extend(peaks)
            self._since[:] = 0.0
        tail = marks[-1] if marks else 0
        if rows > tail:  # rows after the last sample belong to the next one
            np.maximum(self._since, ratio[tail:rows].max(axis=0), out=self._since)
        self._logged = 0
        self._sample_rows = []

    @property
    def peak(self) -> np.ndarray:
        """Each servo's largest |torque| / stall at the samples so far."""
        self._reduce_torques()
        return self._peak

    @property
    def saturated_steps(self) -> np.ndarray:
        """Per servo, the listener periods it spent saturated (at least SATURATED)."""
        self._reduce_torques()
        return self._saturated_steps

    @property
    def sample_peaks(self) -> list[np.ndarray]:
        """Per sample, each servo's largest |torque| / stall since the last sample."""
        self._reduce_torques()
        return self._sample_peaks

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
        self._sample_rows.append(self._logged)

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

    def settled_index(self, t_end: float, t_next: float | None = None) -> int:
        """The sample a primitive that ended at ``t_end`` is read at (SETTLE_* above)."""
        window = max(1, round(SETTLE_WINDOW_S / self.sample_period))
        limit = t_end + SETTLE_MAX_S if t_next is None else min(t_next, t_end + SETTLE_MAX_S)
        k = self._index(t_end)
        last = len(self.samples) - 1
        while k < last and self.samples[k + 1][0] <= limit + 1e-9:
            if k >= window:
                a, b = self.samples[k - window], self.samples[k]
                if (math.hypot(b[1] - a[1], b[2] - a[2]) < SETTLED_M
                        and abs(math.atan2(math.sin(b[3] - a[3]), math.cos(b[3] - a[3]))) < SETTLED_RAD):
                    return k
            k += 1
        return k

    def primitive_summary(self, name: str, t_start: float, t_end: float,
                          t_next: float | None = None) -> dict:
        """One primitive's figures, its displacement read from ``t_start`` to the moment
        the body settled after ``t_end`` (at the latest ``t_next``, the next start)."""
        if len(self._times) != len(self.samples):
            self._times = [s[0] for s in self.samples]
        i, j = self._index(t_start), self.settled_index(t_end, t_next)
        a, b = self.samples[i], self.samples[j]
        rows = self.samples[i + 1:j + 1]
        margins = [r[4] for r in self.samples[i:j + 1] if not math.isinf(r[4])]
        peaks = np.max(self.sample_peaks[i + 1:j + 1], axis=0) if j > i else self.sample_peaks[i]
        by_kind: dict[str, float] = {}
        for joint, value in zip(JOINT_NAMES, peaks):
            kind = joint.split("_", 1)[1]
            by_kind[kind] = max(by_kind.get(kind, 0.0), float(value))
        return {"name": name, "t_start": round(t_start, 4), "t_end": round(t_end, 4),
                "t_read": round(b[0], 4),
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
        """The ``physics`` section: ``primitives`` is [(name, t_start, t_end)], in order."""
        primitives = list(primitives)
        twin = self.twin
        self._sample(twin)
        body = twin.body()
        margins = [s[4] for s in self.samples if not math.isinf(s[4])]
        ball = twin.ball()
        return {
            "tipped_over": self.tipped_at is not None,
            "tipped_at": None if self.tipped_at is None else round(self.tipped_at, 4),
            "tipped_during": self.tipped_during(primitives),
            "primitives": [self.primitive_summary(*p, t_next=following[1] if following else None)
                           for p, following in zip(primitives, [*primitives[1:], None])],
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
