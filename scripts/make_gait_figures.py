#!/usr/bin/env python3
"""Draws the figures of docs/gait.md into docs/figures/ and prints the numbers quoted there.

    .venv/bin/python scripts/make_gait_figures.py
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from firmware_bridge.joints import STANCE  # noqa: E402
from morphoarms_ros.body_sim import simulate  # noqa: E402
from morphoarms_ros.gait import GaitConfig, GaitEngine, start_pose  # noqa: E402
from morphoarms_ros.gait.plot import plot_trajectory  # noqa: E402
from morphoarms_ros.gait.primitives import compensation  # noqa: E402
from morphoarms_ros.kinematics import forward_kinematics  # noqa: E402
from morphoarms_ros.vocabulary import Mode  # noqa: E402

FIGURES = REPO / "docs" / "figures"
FORMULAS = ("paper", "corrected", "straight")
COLOURS = {"paper": "tab:blue", "corrected": "tab:orange", "straight": "tab:green"}


def motion_of(config, word, mode=Mode.LOCOMOTION, rate=200.0):
    engine = GaitEngine(config, mode)
    trajectory, _ = engine.plan(word, mode, start_pose(config, mode))
    return trajectory, simulate(((t, trajectory.sample(t)) for t in trajectory.times(rate)),
                                config.geometry, config["body_sim.contact_tolerance"])


def xi_figure(base: GaitConfig) -> None:
    extreme = base["step.sweep_angle"]
    geometry = base.geometry
    shoulders = [extreme * (i / 100 - 0.5) * 2 for i in range(101)]
    fig, (ax_xi, ax_foot, ax_bar) = plt.subplots(1, 3, figsize=(14, 4.2))
    rows = []
    for formula in FORMULAS:
        config = base.with_changes(step__xi_formula=formula)
        xis = [compensation(config, s) for s in shoulders]
        ax_xi.plot([math.degrees(s) for s in shoulders], [math.degrees(x) for x in xis],
                   color=COLOURS[formula], label=formula)
        # The left limb's foot during the sweep, body frame: its distance from the walking
        # line through the shoulder must stay constant for the body to go straight.
        across = []
        for s, xi in zip(shoulders, xis):
            foot = forward_kinematics("left", (-s, STANCE["upper_arm"] - xi, STANCE["forearm"] + xi),
                                      geometry)
            across.append(foot.y - geometry.body_radius)
        offset = [(a - across[0]) * 1000 for a in across]
        ax_foot.plot([math.degrees(s) for s in shoulders], offset, color=COLOURS[formula], label=formula)
        _, motion = motion_of(config, "step_forward")
        rows.append((formula, max(abs(o) for o in offset), motion.slip * 1000,
                     motion.forward * 1000, math.degrees(max(xis))))
    ax_xi.set(xlabel="supporting shoulder angle (deg)", ylabel="xi (deg)",
              title="lift compensation xi during the sweep")
    ax_foot.set(xlabel="supporting shoulder angle (deg)",
                ylabel="foot across the walk, from its start (mm)",
                title="foot path in the body frame (0 = straight)")
    for ax in (ax_xi, ax_foot):
        ax.grid(alpha=0.3)
        ax.legend()
    names = [r[0] for r in rows]
    ax_bar.bar(names, [r[2] for r in rows], color=[COLOURS[n] for n in names])
    for i, r in enumerate(rows):
        ax_bar.text(i, r[2], f"{r[2]:.0f} mm", ha="center", va="bottom")
    ax_bar.set(ylabel="foot slip per step_forward (mm, all feet)", title="simulated slip per step")
    fig.tight_layout()
    fig.savefig(FIGURES / "gait_xi_formulas.png", dpi=90)
    plt.close(fig)
    print("formula     max foot deviation (mm)  slip per step (mm)  forward (mm)  max xi (deg)")
    for formula, deviation, slip, forward, xi in rows:
        print(f"{formula:10s}  {deviation:22.1f}  {slip:18.1f}  {forward:12.1f}  {xi:12.1f}")


def main() -> int:
    FIGURES.mkdir(parents=True, exist_ok=True)
    config = GaitConfig.from_files()
    xi_figure(config)  # the xi question is the sweep's
    print("\nprimitive        mode          duration (s)  forward (mm)  left (mm)  yaw (deg)  slip (mm)")
    for word, mode in (("step_forward", Mode.LOCOMOTION), ("step_left", Mode.LOCOMOTION),
                       ("rotate_left", Mode.LOCOMOTION), ("switch_mode", Mode.LOCOMOTION),
                       ("switch_mode", Mode.MANIPULATION)):
        trajectory, motion = motion_of(config, word, mode)
        print(f"{word:16s} {mode.label:12s} {trajectory.duration:13.2f} {motion.forward * 1000:13.1f} "
              f"{motion.lateral * 1000:10.1f} {math.degrees(motion.yaw):10.2f} {motion.slip * 1000:10.1f}")
        if mode == Mode.LOCOMOTION:
            plot_trajectory(trajectory, motion, FIGURES / f"gait_{word}.png")
    print(f"\nwrote {', '.join(sorted(p.name for p in FIGURES.glob('gait_*.png')))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
