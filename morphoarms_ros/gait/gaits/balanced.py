"""The balanced step: the paper's sequence taken one limb at a time, with the body swayed
into the triangle of the other three feet before each lift (``balance.sway``), a slower
sweep (``balance.sweep_time_factor``), and every limb back at stance after each step.
It is slower (``balance.step_duration``) but never stands on two feet by design."""
from __future__ import annotations

from typing import Mapping

from firmware_bridge.joints import STANCE
from morphoarms_ros.gait.builder import Builder, check_sweep, j, step_limbs, sweep_side_limbs, toward
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.trajectory import Trajectory


def plan_step(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    leading, trailing, side = step_limbs(word)
    extreme = config["step.sweep_angle"]
    check_sweep(config)
    b = Builder(config, start)
    b.all_to_stance()  # a no-op from the stance every balanced primitive ends in
    for limb in side:
        b.reposition(limb, toward(limb, leading) * extreme)
    raise_by = config["step.lead_lift"]
    lift_ends = {}
    for limb in (leading, trailing):
        lift_ends[j(limb, "upper_arm")] = STANCE["upper_arm"] + raise_by
        lift_ends[j(limb, "forearm")] = STANCE["forearm"] - raise_by
    b.move(lift_ends, f"raise {leading} and {trailing}")
    signs = {limb: toward(limb, leading) for limb in side}

    def sweep(s: float) -> dict[str, float]:
        return sweep_side_limbs(config, side, signs, s)

    b.curve(sweep(1.0), sweep, "sweep", time_factor=config["balance.sweep_time_factor"])
    b.move({j(limb, k): STANCE[k] for limb in (leading, trailing) for k in ("upper_arm", "forearm")},
           f"lower {leading} and {trailing}")
    for limb in side:
        b.reposition(limb, 0.0)
    return b.trajectory(word, config["balance.step_duration"] * config["time_scale"])
