"""The paper's step, as the authors' controller takes it on the robot (robot.md, "The
step's sequence"):

1. the two side limbs reposition together: lifted, turned to their forward extremes,
   put down at the stance angles (skipped when they are already there);
2. the sweep: both side shoulders turn together through 0 to the other extreme with the
   xi lift on both, while the leading and trailing limbs rise by ``step.lead_lift`` in
   proportion to the sweep's progress; then those two are put back at stance;
3. the side limbs stay swept back: the next step in the same direction swings them
   through the air to the front again. Only a step whose leading or trailing limb is not
   at stance (the direction changed) first returns every limb to the initial position,
   limb by limb (front, back, left, right).
"""
from __future__ import annotations

from typing import Mapping

from firmware_bridge.joints import STANCE
from morphoarms_ros.gait.builder import Builder, check_sweep, j, step_limbs, sweep_side_limbs, toward
from morphoarms_ros.gait.config import GaitConfig
from morphoarms_ros.gait.trajectory import Trajectory

#: The leading limb's forearm moves by this share of its upper arm's rise, the other way.
LEADING_FOREARM_SHARE = 0.5


def plan_step(config: GaitConfig, word: str, start: Mapping[str, float]) -> Trajectory:
    leading, trailing, side = step_limbs(word)
    extreme = config["step.sweep_angle"]
    check_sweep(config)
    b = Builder(config, start)
    if not (b.at_stance(leading) and b.at_stance(trailing)
            and all(b.standing_at_stance_angles(l) for l in side)):
        b.all_to_stance()
    signs = {limb: toward(limb, leading) for limb in side}
    b.reposition_together(side, {limb: signs[limb] * extreme for limb in side})
    raise_by = config["step.lead_lift"]
    ua, fa = STANCE["upper_arm"], STANCE["forearm"]

    def sweep(s: float) -> dict[str, float]:
        changes = sweep_side_limbs(config, side, signs, s)
        changes[j(leading, "upper_arm")] = ua + raise_by * s
        changes[j(leading, "forearm")] = fa - LEADING_FOREARM_SHARE * raise_by * s
        changes[j(trailing, "upper_arm")] = ua + raise_by * s
        changes[j(trailing, "forearm")] = fa - raise_by * s
        return changes

    b.curve(sweep(1.0), sweep, "sweep")
    b.move({j(limb, k): STANCE[k] for limb in (leading, trailing) for k in ("upper_arm", "forearm")},
           f"lower {leading} and {trailing}")
    return b.trajectory(word, config.duration("step"))
