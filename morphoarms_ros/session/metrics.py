"""The columns of the paper's Table I, defined from a session's command and mode stream.

The mode stream is read off the executed primitives: the gait starts in locomotion and
each executed ``switch_mode`` primitive toggles locomotion <-> manipulation when it ends.
With t in seconds from the bag's first message:

- experiment time: from the start of the first executed primitive to the end of the last.
- walk-to-goal time: from the start of the first executed primitive to the start of the
  first switch into manipulation.
- telemanipulation time: from the end of that switch (the robot is in manipulation) to the
  start of the switch back to locomotion (or the end of the last primitive if there is none).
- number of trials: grasp attempts, i.e. executed ``gripper_close`` primitives while in
  manipulation (a failed trial in the paper is a reset and a new grasp).
- walk-to-start time: from the end of the switch back to locomotion to the end of the last
  primitive after it.

The two mode switches (15 s each in the paper) count in the experiment time only. A column
that the session never reached is None.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable, Sequence

from morphoarms_ros.session.report import PrimitiveEvent

COLUMNS = (
    ("experiment_time", "experiment"),
    ("walk_to_goal_time", "walk to goal"),
    ("telemanipulation_time", "telemanipulation"),
    ("trials", "trials"),
    ("walk_to_start_time", "walk to start"),
)


@dataclass(frozen=True)
class SessionMetrics:
    experiment_time: float | None = None
    walk_to_goal_time: float | None = None
    telemanipulation_time: float | None = None
    trials: int = 0
    walk_to_start_time: float | None = None

    def to_dict(self) -> dict:
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def compute_metrics(primitives: Sequence[PrimitiveEvent]) -> SessionMetrics:
    """Table I columns from the executed primitives (in start order)."""
    prims = sorted(primitives, key=lambda p: (p.t_start, p.t_end))
    if not prims:
        return SessionMetrics()
    start, end = prims[0].t_start, max(p.t_end for p in prims)
    switches = [p for p in prims if p.name == "switch_mode"]
    to_manipulation = switches[0] if switches else None
    back = switches[1] if len(switches) > 1 else None
    walk_to_goal = telemanipulation = walk_to_start = None
    trials = 0
    if to_manipulation is not None:
        walk_to_goal = to_manipulation.t_start - start
        manip_end = back.t_start if back else end
        telemanipulation = max(0.0, manip_end - to_manipulation.t_end)
        trials = sum(1 for p in prims if p.name == "gripper_close"
                     and to_manipulation.t_end <= p.t_start < manip_end)
    if back is not None:
        after = [p for p in prims if p.t_start >= back.t_end]
        walk_to_start = (max(p.t_end for p in after) - back.t_end) if after else 0.0
    return SessionMetrics(end - start, walk_to_goal, telemanipulation, trials, walk_to_start)


def clock(seconds: float | None) -> str:
    """Seconds as m:ss (the paper's notation), '-' when not reached."""
    if seconds is None:
        return "-"
    total = int(round(seconds))
    return f"{total // 60}:{total % 60:02d}"


def format_metrics(metrics: dict | SessionMetrics) -> str:
    data = metrics.to_dict() if isinstance(metrics, SessionMetrics) else metrics
    parts = []
    for key, label in COLUMNS:
        value = data.get(key)
        parts.append(f"{label} {value}" if key == "trials" else f"{label} {clock(value)}")
    return ", ".join(parts)


def format_table(rows: Iterable[tuple[str, dict | SessionMetrics]]) -> str:
    """Table I over several sessions, with a mean row when there is more than one."""
    rows = [(name, m.to_dict() if isinstance(m, SessionMetrics) else dict(m)) for name, m in rows]
    headers = ["session"] + [label for _, label in COLUMNS]
    body = []
    for name, data in rows:
        body.append([name] + [str(data.get(k)) if k == "trials" else clock(data.get(k))
                              for k, _ in COLUMNS])
    if len(rows) > 1:
        mean = ["mean"]
        for key, _ in COLUMNS:
            values = [d[key] for _, d in rows if d.get(key) is not None]
            if not values:
                mean.append("-")
            elif key == "trials":
                mean.append(f"{sum(values) / len(values):.1f}")
            else:
                mean.append(clock(sum(values) / len(values)))
        body.append(mean)
    widths = [max(len(r[i]) for r in [headers] + body) for i in range(len(headers))]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in body]
    return "\n".join(lines)
