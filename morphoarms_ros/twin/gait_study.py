"""The gait studies of docs/twin.md (pure, no ROS): a run of commands on the twin through
the wire, summed up as the robot's figures, for any gait type and any of the assumptions
the result rests on (feet friction, servo stiffness, where the centre of mass is).

``run(Case(...))`` returns one row; ``scripts/gait_study.py`` runs the whole table in a
process pool (one twin per process) and prints it.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from morphoarms_ros.description.mjcf import FOOT_FRICTION, SATURATION_ERROR_RAD
from morphoarms_ros.twin.observer import SAMPLE_PERIOD

#: Seconds the twin idles before the first command (the bridge's start-up writes).
WARMUP_S = 2.0
#: The operator's margin after a primitive's end before the next gesture lands (s).
PACE_MARGIN_S = 0.7
#: The direction each step moves the body in the body frame (forward, left).
ALONG = {"step_forward": (1, 0), "step_backward": (-1, 0), "step_left": (0, 1), "step_right": (0, -1)}
KINDS = ("shoulder", "upper_arm", "forearm", "gripper")


@dataclass(frozen=True)
class Case:
    """One study run: ``words`` in order on ``gait`` with the given assumptions."""
    name: str
    gait: str
    words: tuple[str, ...]
    foot_friction: float = FOOT_FRICTION
    saturation_error_rad: float = SATURATION_ERROR_RAD
    com_offset_m: tuple[float, float] = (0.0, 0.0)
    xi_formula: str = "paper"
    extra: dict = field(default_factory=dict)


def run(case: Case) -> dict:
    from morphoarms_ros.twin.physics import Twin
    from morphoarms_ros.twin.wired import WiredTwin

    twin = Twin(scene=None, foot_friction=case.foot_friction)
    if case.saturation_error_rad != SATURATION_ERROR_RAD:
        twin.set_stiffness(case.saturation_error_rad)
    if case.com_offset_m != (0.0, 0.0):
        twin.shift_body_com(*case.com_offset_m)
    wired = WiredTwin(twin=twin, gait_changes={"gait.type": case.gait,
                                               "step.xi_formula": case.xi_formula, **case.extra})
    wired.run_until(WARMUP_S)
    start = twin.body()
    accepted = 0
    for word in case.words:  # each gesture once the last primitive has ended
        accepted += wired.command(word)
        wired.finish_primitive(settle=PACE_MARGIN_S)
    wired.finish_primitive(settle=1.5)
    end = twin.body()
    report = wired.report()
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = end.x - start.x, end.y - start.y
    forward, left = c * dx + s * dy, -s * dx + c * dy
    ax, ay = ALONG.get(case.words[0], (1, 0))
    margins = [row[4] for row in wired.observer.samples if row[0] >= WARMUP_S - 1e-9]
    stall = {kind: 0.0 for kind in KINDS}
    for joint, seconds in report["saturated_s"].items():
        kind = next(k for k in KINDS if joint.endswith(k))
        stall[kind] = max(stall[kind], seconds)
    steps = [p for p in report["primitives"] if p["name"] == case.words[0]]
    return {
        **{k: v for k, v in asdict(case).items() if k != "words"},
        "words": " ".join(case.words) if len(set(case.words)) > 1 else f"{case.words[0]} x{len(case.words)}",
        "accepted": accepted, "commands": len(case.words),
        "along_m": round(forward * ax + left * ay, 4),
        "aside_m": round(abs(forward * ay - left * ax), 4),
        "turn_deg": round(math.degrees(math.atan2(math.sin(end.yaw - start.yaw),
                                                  math.cos(end.yaw - start.yaw))), 2),
        "first_dx_m": steps[0]["dx"] if steps else None,
        "first_dy_m": steps[0]["dy"] if steps else None,
        "slip_m": round(sum(report["slip_m"].values()), 4),
        "stall_s": stall,
        "outside_support_s": round(sum(m < 0 for m in margins) * SAMPLE_PERIOD, 2),
        "min_margin_m": report["min_stability_margin_m"],
        "tipped": report["tipped_over"],
        "seconds": round(wired.t - WARMUP_S, 2),
    }
