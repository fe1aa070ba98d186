#!/usr/bin/env python3
"""The physics studies of docs/twin.md, on the twin driven through the wire (gait ->
bridge -> simulated STM32 -> MuJoCo): every primitive with the balanced gait and with the
default, the paper's, the feet's friction, and the xi question. Draws docs/figures/twin_*.png
and prints the tables quoted in docs/twin.md.

    .venv/bin/python scripts/make_twin_figures.py [--force] [--timestep 0.002] [--json F]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # the grasp frame, where EGL exists

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from morphoarms_ros.body_sim import simulate  # noqa: E402
from morphoarms_ros.description.mjcf import DEFAULT_TIMESTEP, FOOT_FRICTION  # noqa: E402
from morphoarms_ros.gait import GaitConfig, GaitEngine, start_pose  # noqa: E402
from morphoarms_ros.twin.physics import Twin  # noqa: E402
from morphoarms_ros.twin.wired import WiredTwin, grasp_ball  # noqa: E402
from morphoarms_ros.vocabulary import Mode  # noqa: E402

FIGURES = REPO / "docs" / "figures"
FORMULAS = ("paper", "corrected", "straight")
COLOURS = {"paper": "tab:blue", "corrected": "tab:orange", "straight": "tab:green"}
LOCOMOTION = ("step_forward", "step_backward", "step_left", "step_right", "rotate_left",
              "rotate_right")
KINDS = ("shoulder", "upper_arm", "forearm", "gripper")
#: Seconds the twin idles before the first command: the bridge's start-up writes (torque,
#: speeds) hold the first goals back for about a second.
WARMUP_S = 2.0
GAITS = {"balanced": {"gait.type": "balanced"}, "paper": {}}
FRICTIONS = (0.3, 0.5, 0.8)
XI_FRICTIONS = (0.4, FOOT_FRICTION, 0.6)


def kinematic(config: GaitConfig, words, mode=Mode.LOCOMOTION):
    """The kinematic body simulator over the same primitives, one after the other."""
    engine = GaitEngine(config, mode)
    pose = start_pose(config, mode)
    samples, t0 = [], 0.0
    for word in words:
        trajectory, mode = engine.plan(word, mode, pose)
        samples += [(t0 + t, trajectory.sample(t)) for t in trajectory.times(50.0)]
        t0 += trajectory.duration + 0.5
        pose = trajectory.sample(trajectory.duration)
    return simulate(samples, config.geometry, config["body_sim.contact_tolerance"])


def physics(words, timestep, foot_friction=FOOT_FRICTION, **gait_changes):
    wired = WiredTwin(twin=Twin(scene=None, timestep=timestep, foot_friction=foot_friction),
                      gait_changes={k.replace(".", "__"): v for k, v in gait_changes.items()})
    wired.run_until(WARMUP_S)
    wired.run_commands(words)
    return wired, wired.report()


def primitive_study(timestep: float, gait: dict) -> list[dict]:
    config = GaitConfig.from_files().with_changes(**gait)
    rows = []
    for word in LOCOMOTION:
        _, report = physics([word], timestep, **gait)
        (p,) = report["primitives"]
        k = kinematic(config, [word])
        rows.append({"primitive": word, "dx": p["dx"], "dy": p["dy"], "dyaw_deg": math.degrees(p["dyaw"]),
                     "kin_dx": k.forward, "kin_dy": k.lateral, "kin_dyaw_deg": math.degrees(k.yaw),
                     "slip_m": p["slip_m"], "margin_m": p["min_stability_margin_m"],
                     "torque": p["peak_torque_ratio_by_kind"], "tipped": report["tipped_over"],
                     "duration_s": p["t_end"] - p["t_start"],
                     "saturated_s": _saturated_by_kind(report)})
    # Manipulation: switch to it, work the arm and the gripper on three limbs, switch back.
    words = ["switch_mode", "arm_down", "arm_down", "arm_forward", "gripper_open", "gripper_close",
             "arm_up", "switch_mode"]
    _, report = physics(words, timestep, **gait)
    for p in report["primitives"]:
        rows.append({"primitive": p["name"], "dx": p["dx"], "dy": p["dy"],
                     "dyaw_deg": math.degrees(p["dyaw"]), "kin_dx": None, "kin_dy": None,
                     "kin_dyaw_deg": None, "slip_m": p["slip_m"], "margin_m": p["min_stability_margin_m"],
                     "torque": p["peak_torque_ratio_by_kind"], "tipped": report["tipped_over"],
                     "duration_s": p["t_end"] - p["t_start"], "saturated_s": None})
    return rows


def _saturated_by_kind(report) -> dict:
    """Seconds at stall, the most of any joint of each kind (one primitive's report)."""
    out = {kind: 0.0 for kind in KINDS}
    for joint, seconds in report.get("saturated_s", {}).items():
        kind = next(k for k in KINDS if joint.endswith(k))
        out[kind] = max(out[kind], seconds)
    return out


def walk(words, timestep, foot_friction=FOOT_FRICTION, **gait) -> dict:
    """Body path and totals of a run of steps, in the frame of the first pose."""
    wired, report = physics(words, timestep, foot_friction, **gait)
    samples = [s for s in wired.observer.samples if s[0] >= WARMUP_S - 1e-9]
    t0, x0, y0, yaw0 = samples[0][:4]
    c, s = math.cos(yaw0), math.sin(yaw0)
    path = [(c * (x - x0) + s * (y - y0), -s * (x - x0) + c * (y - y0))
            for _, x, y, _yaw, *_ in samples[::10]]
    final = report["final_body_pose"]
    dx, dy = final["x"] - x0, final["y"] - y0
    margins = [row[4] for row in samples if not math.isinf(row[4])]
    return {"forward_m": c * dx + s * dy, "lateral_m": -s * dx + c * dy,
            "heading_drift_deg": math.degrees(math.atan2(math.sin(final["yaw"] - yaw0),
                                                         math.cos(final["yaw"] - yaw0))),
            "slip_m": sum(report["slip_m"].values()),
            "min_margin_m": report["min_stability_margin_m"], "tipped": report["tipped_over"],
            "outside_share": sum(m < 0 for m in margins) / max(1, len(margins)),
            "step_s": report["primitives"][0]["t_end"] - report["primitives"][0]["t_start"],
            "path": path}


#: (balance.sway m, balance.sway_time_factor): the default (0.04, 4) and around it.
SWAYS = ((0.0, 4.0), (0.04, 2.0), (0.04, 4.0), (0.06, 3.0), (0.06, 4.0), (0.08, 4.0))


def sway_study(timestep: float, steps: int = 5) -> dict:
    """The balanced gait's sway, `steps` steps forward at the default friction."""
    return {(sway, factor): walk(["step_forward"] * steps, timestep,
                                 **{"gait.type": "balanced", "balance.sway": sway,
                                    "balance.sway_time_factor": factor})
            for sway, factor in SWAYS}


def friction_study(timestep: float, steps: int = 5) -> dict:
    """Both gaits, `steps` steps forward, at each feet friction."""
    return {(gait, mu): walk(["step_forward"] * steps, timestep, mu, **changes)
            for gait, changes in GAITS.items() for mu in FRICTIONS}


def xi_study(timestep: float, steps: int = 10) -> dict:
    """Each xi formula, `steps` steps forward, at the default feet friction and either side
    of it (one run is one sample of a sensitive process: the ranking must hold across)."""
    base = GaitConfig.from_files()
    out = {}
    for formula in FORMULAS:
        runs = {mu: walk(["step_forward"] * steps, timestep, mu, **{"step.xi_formula": formula})
                for mu in XI_FRICTIONS}
        k = kinematic(base.with_changes(step__xi_formula=formula), ["step_forward"] * steps)
        out[formula] = {"runs": runs, "path": runs[FOOT_FRICTION]["path"],
                        "kin_forward_m": k.forward, "kin_lateral_m": k.lateral,
                        "kin_heading_deg": math.degrees(k.yaw), "kin_slip_m": k.slip,
                        "kin_path": [(p.x, p.y) for p in k.poses[::10]]}
        for key in ("forward_m", "lateral_m", "slip_m"):
            out[formula][f"mean_{key}"] = sum(r[key] for r in runs.values()) / len(runs)
        out[formula]["mean_abs_heading_drift_deg"] = sum(
            abs(r["heading_drift_deg"]) for r in runs.values()) / len(runs)
    return out


def grasp_frame(force: bool) -> None:
    """The robot placed 0.48 m east of the ball, facing it: grasp, lift, render a frame."""
    import numpy as np

    from morphoarms_ros.description.mjcf import Scene
    from morphoarms_ros.twin.physics import Twin
    from morphoarms_ros.twin.render import RenderError, render_frame

    path = FIGURES / "twin_grasp.png"
    if path.exists() and not force:
        raise SystemExit(f"error: {path} exists; pass --force to draw it again")
    wired = WiredTwin(twin=Twin(scene=Scene(robot_xy=(0.48, 0.0))))
    twin = wired.twin
    wired.run_until(2.0)  # past the bridge's start-up writes
    wired.run_commands(["switch_mode", "gripper_open"])
    held = grasp_ball(twin, wired.say, twin.scene.box_xy)
    print(f"grasp: the ball at {np.round(twin.ball(), 3).tolist()} (m), "
          + ("lifted by the fingers" if held else "NOT held: no frame drawn"))
    if not held:
        return
    try:
        print(f"wrote {render_frame(twin, path).relative_to(REPO)}")
    except RenderError as exc:
        print(f"no grasp frame: {exc}")


def save(fig, name: str, force: bool) -> None:
    path = FIGURES / name
    if path.exists() and not force:
        raise SystemExit(f"error: {path} exists; pass --force to draw it again")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path.relative_to(REPO)}")


def primitive_figure(tables: dict, force: bool) -> None:
    fig, (ax_d, ax_t) = plt.subplots(1, 2, figsize=(14, 4.6))
    walking = [r for r in tables["balanced"] if r["kin_dx"] is not None]
    paper = {r["primitive"]: r for r in tables["paper"] if r["kin_dx"] is not None}
    x = range(len(walking))
    width = 0.15
    bars = (("kinematic", lambda r: r["kin_dx"], lambda r: r["kin_dy"], "0.6"),
            ("paper's gait", lambda r: paper[r["primitive"]]["dx"],
             lambda r: paper[r["primitive"]]["dy"], "tab:red"),
            ("balanced gait", lambda r: r["dx"], lambda r: r["dy"], "tab:blue"))
    for i, (label, along_x, along_y, colour) in enumerate(bars):
        ax_d.bar([v + (i - 1) * width * 2 - width / 2 for v in x], [along_x(r) * 100 for r in walking],
                 width, color=colour, label=f"{label}: dx")
        ax_d.bar([v + (i - 1) * width * 2 + width / 2 for v in x], [along_y(r) * 100 for r in walking],
                 width, color=colour, alpha=0.45, hatch="//", label=f"{label}: dy")
    ax_d.set_xticks(list(x), [r["primitive"] for r in walking], rotation=30)
    ax_d.set_ylabel("body displacement in the start frame (cm)")
    ax_d.legend(fontsize=7, ncol=3)
    ax_d.set_title("One primitive from stance (turns: dx, dy only)")
    rows = tables["balanced"]
    for i, kind in enumerate(KINDS):
        ax_t.bar([v + (i - 1.5) * 0.2 for v in range(len(rows))], [r["torque"][kind] for r in rows],
                 0.2, label=kind)
    ax_t.axhline(1.0, color="k", lw=0.8, ls="--")
    ax_t.set_xticks(list(range(len(rows))), [r["primitive"] for r in rows], rotation=60, fontsize=7)
    ax_t.set_ylabel("peak |torque| / stall torque")
    ax_t.legend(fontsize=8)
    ax_t.set_title("Balanced gait: peak torque ratio per servo kind (1 = saturated)")
    save(fig, "twin_primitives.png", force)


def paths_figure(runs: dict, title: str, name: str, force: bool, kinematic_paths=None) -> None:
    fig, ax = plt.subplots(figsize=(8, 4.8))
    for label, (r, style) in runs.items():
        ax.plot([p[0] for p in r["path"]], [p[1] for p in r["path"]], label=label, **style)
    for label, (path, style) in (kinematic_paths or {}).items():
        ax.plot([p[0] for p in path], [p[1] for p in path], label=label, **style)
    ax.set_aspect("equal")
    ax.set_xlabel("forward (m)")
    ax.set_ylabel("left (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)
    save(fig, name, force)


def print_primitives(rows: list[dict]) -> None:
    print("| primitive | duration (s) | physics dx, dy (cm), dyaw (deg) | kinematic dx, dy (cm), dyaw (deg) "
          "| slip (cm) | min margin (cm) | peak torque / stall: shoulder, upper arm, forearm, gripper "
          "| longest at stall (s): shoulder, upper arm, forearm |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        kin = "-" if r["kin_dx"] is None else \
            f"{r['kin_dx'] * 100:.1f}, {r['kin_dy'] * 100:.1f}, {r['kin_dyaw_deg']:.1f}"
        margin = "-" if r["margin_m"] is None else f"{r['margin_m'] * 100:.1f}"
        stall = "-" if r["saturated_s"] is None else ", ".join(
            f"{r['saturated_s'][k]:.2f}" for k in KINDS[:3])
        print(f"| {r['primitive']} | {r['duration_s']:.1f} | {r['dx'] * 100:.1f}, {r['dy'] * 100:.1f}, "
              f"{r['dyaw_deg']:.1f} | {kin} | {r['slip_m'] * 100:.1f} | {margin} | "
              + ", ".join(f"{r['torque'][k]:.2f}" for k in KINDS) + f" | {stall} |")
    print()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="redraw figures that exist")
    parser.add_argument("--timestep", type=float, default=DEFAULT_TIMESTEP)
    parser.add_argument("--json", help="also write the numbers to this file (must not exist)")
    args = parser.parse_args()
    if args.json and Path(args.json).exists():
        raise SystemExit(f"error: {args.json} exists")
    tables = {gait: primitive_study(args.timestep, changes) for gait, changes in GAITS.items()}
    friction = friction_study(args.timestep)
    sways = sway_study(args.timestep)
    xi = xi_study(args.timestep)
    for gait, rows in tables.items():
        print(f"## {gait} gait")
        print_primitives(rows)
    print("| gait | feet friction | forward (m) | lateral (m) | heading drift (deg) | slip (m) | min margin (cm) |")
    print("|---|---|---|---|---|---|---|")
    for (gait, mu), r in friction.items():
        print(f"| {gait} | {mu:g} | {r['forward_m']:.3f} | {r['lateral_m']:.3f} | "
              f"{r['heading_drift_deg']:.1f} | {r['slip_m']:.2f} | {r['min_margin_m'] * 100:.1f} |")
    print()
    print("| sway (m) | sway time factor | step (s) | forward (m) | lateral (m) | heading drift (deg) "
          "| time with the centre of mass outside the support |")
    print("|---|---|---|---|---|---|---|")
    for (sway, factor), r in sways.items():
        print(f"| {sway:g} | {factor:g} | {r['step_s']:.1f} | {r['forward_m']:.3f} | {r['lateral_m']:.3f} | "
              f"{r['heading_drift_deg']:.1f} | {r['outside_share'] * 100:.0f} % |")
    print()
    print("| xi formula | feet friction | forward (m) | lateral (m) | heading drift (deg) | slip (m) "
          "| min margin (cm) |")
    print("|---|---|---|---|---|---|---|")
    for formula, r in xi.items():
        for mu, run in r["runs"].items():
            print(f"| {formula} | {mu:g} | {run['forward_m']:.3f} | {run['lateral_m']:.3f} | "
                  f"{run['heading_drift_deg']:.1f} | {run['slip_m']:.2f} | {run['min_margin_m'] * 100:.1f} |")
        print(f"| **{formula}, mean** | | **{r['mean_forward_m']:.3f}** | {r['mean_lateral_m']:.3f} | "
              f"**{r['mean_abs_heading_drift_deg']:.1f}** (mean abs) | {r['mean_slip_m']:.2f} | |")
    print()
    print("kinematic, 10 steps: " + ", ".join(
        f"{formula} {r['kin_forward_m']:.3f} m, {r['kin_heading_deg']:.1f} deg" for formula, r in xi.items()))
    if args.json:
        strip = lambda r: {k: v for k, v in r.items() if "path" not in k}  # noqa: E731
        Path(args.json).write_text(json.dumps({
            "primitives": tables, "friction": {f"{g} {mu}": strip(r) for (g, mu), r in friction.items()},
            "sway": {f"{sway} {factor}": strip(r) for (sway, factor), r in sways.items()},
            "xi": {f: {**strip(r), "runs": {str(mu): strip(run) for mu, run in r["runs"].items()}}
                   for f, r in xi.items()}}, indent=1))
    primitive_figure(tables, args.force)
    colours = {"balanced": "tab:blue", "paper": "tab:red"}
    widths = {0.3: 0.8, 0.5: 2.2, 0.8: 1.2}
    dashes = {0.3: ":", 0.5: "-", 0.8: "--"}
    paths_figure({f"{gait} gait, friction {mu:g}": (r, {"color": colours[gait], "ls": dashes[mu],
                                                       "lw": widths[mu]})
                  for (gait, mu), r in friction.items()},
                 "5 steps forward on the twin: the two gaits at three feet frictions",
                 "twin_friction.png", args.force)
    paths_figure({f"{formula} (physics)": (r, {"color": COLOURS[formula]}) for formula, r in xi.items()},
                 f"10 steps forward, balanced gait, feet friction {FOOT_FRICTION:g}: body path per xi formula", "twin_xi.png", args.force,
                 {f"{formula} (kinematic)": (r["kin_path"], {"color": COLOURS[formula], "ls": ":"})
                  for formula, r in xi.items()})
    grasp_frame(args.force)
    return 0


if __name__ == "__main__":
    sys.exit(main())
