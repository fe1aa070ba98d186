#!/usr/bin/env python3
"""The gait studies of docs/twin.md on the physics twin, through the wire: one step and ten
steps in each direction, rotation both ways, the mode switch and manipulation on three
limbs, for each gait type; the xi question on the paper's sequence; and the sensitivity
of the paper's gait to feet friction, servo stiffness and the centre of mass. Runs in a
process pool (one twin per process) and prints the tables; --json keeps every row.

    .venv/bin/python scripts/gait_study.py [--only gaits|xi|sensitivity] [--json F] [--jobs N]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from morphoarms_ros.gait.config import GAIT_TYPES  # noqa: E402
from morphoarms_ros.twin.gait_study import ALONG, Case, run  # noqa: E402

MANIPULATION = ("switch_mode", "arm_down", "arm_down", "arm_forward", "gripper_open",
                "gripper_close", "arm_up", "switch_mode")


def gait_cases() -> list[Case]:
    cases = []
    for gait in GAIT_TYPES:
        for word in ALONG:
            cases.append(Case(f"{gait}: one {word}", gait, (word,)))
            cases.append(Case(f"{gait}: ten {word}", gait, (word,) * 10))
        for word in ("rotate_left", "rotate_right"):
            cases.append(Case(f"{gait}: {word}", gait, (word,)))
        cases.append(Case(f"{gait}: manipulation", gait, MANIPULATION))
    return cases


def xi_cases() -> list[Case]:
    return [Case(f"xi {formula} at friction {friction}", "paper", ("step_forward",) * 10,
                 foot_friction=friction, xi_formula=formula)
            for formula in ("paper", "corrected", "straight") for friction in (0.4, 0.5, 0.6)]


def sensitivity_cases() -> list[Case]:
    ten = ("step_forward",) * 10
    cases = [Case(f"friction {f}", "paper", ten, foot_friction=f) for f in (0.3, 0.4, 0.5, 0.6, 0.8)]
    cases += [Case(f"stall at {e} rad", "paper", ten, saturation_error_rad=e) for e in (0.05, 0.1, 0.15, 0.25)]
    cases += [Case(f"CoM {dx * 100:+.0f},{dy * 100:+.0f} cm", "paper", ten, com_offset_m=(dx, dy))
              for dx, dy in ((0.01, 0.0), (0.02, 0.0), (0.0, 0.01), (0.0, 0.02), (-0.02, 0.0))]
    return cases


def table(rows: list[dict]) -> str:
    head = ("| run | accepted | along (m) | aside (m) | turn (deg) | slip (m) | stall s: shoulder / "
            "upper arm / forearm / gripper | outside support (s) | tipped | run (s) |\n"
            "|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        stall = " / ".join(f"{r['stall_s'][k]:.1f}" for k in ("shoulder", "upper_arm", "forearm", "gripper"))
        lines.append(f"| {r['name']} | {r['accepted']}/{r['commands']} | {r['along_m']:.3f} | "
                     f"{r['aside_m']:.3f} | {r['turn_deg']:+.1f} | {r['slip_m']:.3f} | {stall} | "
                     f"{r['outside_support_s']:.1f} | {'yes' if r['tipped'] else 'no'} | {r['seconds']:.0f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("gaits", "xi", "sensitivity"), action="append")
    parser.add_argument("--json", type=Path, help="write every row here (refused if it exists)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                        help="processes, one twin each (default: every core)")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    if args.json is not None and (args.json.exists() or args.json.is_symlink()):
        parser.error(f"{args.json} exists; choose another name")
    groups = {"gaits": gait_cases, "xi": xi_cases, "sensitivity": sensitivity_cases}
    chosen = args.only or list(groups)
    started = time.monotonic()
    results = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for group in chosen:
            cases = groups[group]()
            rows = []
            for i, row in enumerate(pool.map(run, cases), 1):
                rows.append(row)
                print(f"  [{group} {i}/{len(cases)}] {row['name']}: {row['along_m']:.3f} m, "
                      f"{row['turn_deg']:+.1f} deg", file=sys.stderr, flush=True)
            results[group] = rows
            print(f"\n### {group}\n\n{table(rows)}\n", flush=True)
    print(f"{sum(len(r) for r in results.values())} runs in {time.monotonic() - started:.0f} s "
          f"on {args.jobs} processes", file=sys.stderr)
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".partial")
        tmp.write_text(json.dumps(results, indent=1) + "\n")
        tmp.rename(args.json)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("gait_study.py: interrupted; nothing written", file=sys.stderr)
        sys.exit(130)
