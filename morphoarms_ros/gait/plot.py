"""Pictures of a primitive: joint angles over time and the simulated body path
(matplotlib, imported only here)."""
from __future__ import annotations

import math
from pathlib import Path

from firmware_bridge.joints import JOINT_KINDS, LIMBS
from morphoarms_ros.body_sim import MotionSummary
from morphoarms_ros.gait.trajectory import Trajectory


def plot_trajectory(trajectory: Trajectory, motion: MotionSummary, out: str | Path,
                    rate: float = 100.0) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = list(trajectory.times(rate))
    poses = [trajectory.sample(t) for t in times]
    fig = plt.figure(figsize=(12, 8))
    grid = fig.add_gridspec(len(JOINT_KINDS), 2, width_ratios=(2.2, 1))
    for row, kind in enumerate(JOINT_KINDS):
        ax = fig.add_subplot(grid[row, 0])
        for limb in LIMBS:
            ax.plot(times, [math.degrees(p[f"{limb}_{kind}"]) for p in poses], label=limb)
        ax.set_ylabel(f"{kind} (deg)")
        ax.grid(alpha=0.3)
        if row == 0:
            ax.set_title(f"{trajectory.name}: joint goals ({trajectory.duration:.2f} s)")
            ax.legend(loc="upper right", fontsize=8, ncol=4)
        if row == len(JOINT_KINDS) - 1:
            ax.set_xlabel("time (s)")
    ax = fig.add_subplot(grid[:, 1])
    xs = [p.x for p in motion.poses]
    ys = [p.y for p in motion.poses]
    ax.plot(ys, xs, "-", color="tab:blue")
    ax.plot(ys[0], xs[0], "o", color="tab:green", label="start")
    ax.plot(ys[-1], xs[-1], "s", color="tab:red", label="end")
    for pose, colour in ((motion.poses[0], "tab:green"), (motion.poses[-1], "tab:red")):
        # Heading: +x of the body frame, drawn in map axes (y horizontal, x vertical).
        ax.plot([pose.y, pose.y + 0.06 * math.sin(pose.yaw)],
                [pose.x, pose.x + 0.06 * math.cos(pose.yaw)], "-", color=colour, linewidth=2)
    span = max(0.3, max(xs) - min(xs) + 0.15, max(ys) - min(ys) + 0.15)
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    ax.set_xlim(cy - span / 2, cy + span / 2)
    ax.set_ylim(cx - span / 2, cx + span / 2)
    ax.invert_xaxis()  # y (left) to the left, x (forward) up: a map seen from above
    ax.set_xlabel("y (m, left)")
    ax.set_ylabel("x (m, forward)")
    ax.set_aspect("equal")
    ax.set_title(f"body path: {motion.forward * 1000:+.0f} mm fwd, {motion.lateral * 1000:+.0f} mm "
                 f"left,\nyaw {math.degrees(motion.yaw):+.1f} deg, slip {motion.slip * 1000:.0f} mm",
                 fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
