"""The default (paper's) gait on the physics twin, through the wire: it walks as Table I
says the real robot did, straight and symmetric, with both side limbs lifted together."""
from __future__ import annotations

import math

import pytest

from morphoarms_ros.twin.wired import WiredTwin

#: The operator's pace: a new step gesture this long after the previous one (the paper's
#: 4 s step plus the recogniser's hold).
PACE_S = 4.7
STEPS = 8
#: Table I: at least 1.6 m in 54 s of 4 s steps, so a step gains at least 0.12 m.
MIN_STEP_M = 0.12
ALONG = {"step_forward": (1, 0), "step_backward": (-1, 0), "step_left": (0, 1), "step_right": (0, -1)}


def paced_walk(word: str, steps: int = STEPS):
    wired = WiredTwin(scene=None)
    start = wired.twin.body()
    accepted = [wired.command(word, 1.0 + k * PACE_S) for k in range(steps)]
    wired.run_until(1.0 + steps * PACE_S + 1.0)
    return wired, accepted, start


@pytest.mark.parametrize("word", sorted(ALONG))
def test_eight_paced_steps_walk_as_table_one_says_in_every_direction(word):
    wired, accepted, start = paced_walk(word)
    assert all(accepted), wired.rejected  # a 4 s operator is never told "busy"
    end = wired.twin.body()
    c, s = math.cos(start.yaw), math.sin(start.yaw)
    dx, dy = end.x - start.x, end.y - start.y
    forward, left = c * dx + s * dy, -s * dx + c * dy
    ax, ay = ALONG[word]
    along, aside = forward * ax + left * ay, abs(forward * ay - left * ax)
    turn = math.degrees(abs(math.atan2(math.sin(end.yaw - start.yaw), math.cos(end.yaw - start.yaw))))
    assert along / STEPS >= MIN_STEP_M, (along, aside, turn)
    assert aside <= 0.3 * along, (along, aside, turn)
    assert turn / STEPS <= 3.0, (along, aside, turn)
    assert not wired.report()["tipped_over"]


def one_step(word: str) -> dict:
    wired = WiredTwin(scene=None)
    wired.command(word, 1.0)
    wired.finish_primitive(settle=1.5)
    (step,) = wired.report()["primitives"]
    return step


def test_a_step_and_its_mirror_image_give_mirrored_displacements():
    left, right = one_step("step_left"), one_step("step_right")
    assert right["dy"] == pytest.approx(-left["dy"], abs=0.005)
    assert right["dx"] == pytest.approx(left["dx"], abs=0.005)
    assert right["dyaw"] == pytest.approx(-left["dyaw"], abs=math.radians(0.5))
    forward = one_step("step_forward")
    assert forward["dx"] > MIN_STEP_M and abs(forward["dy"]) < 0.01
    assert abs(forward["dyaw"]) < math.radians(0.5)  # a symmetric robot does not turn by itself


def test_both_side_limbs_leave_the_ground_within_one_control_tick():
    wired = WiredTwin(scene=None)
    period = wired.pipeline.gait.control_period
    wired.command("step_forward", 1.0)
    lifted: dict[str, float] = {}
    t = 1.0
    while t < 6.0 and len(lifted) < 2:
        t += 0.005
        wired.run_until(t)
        contact = wired.twin.state().feet_contact
        for limb in ("left", "right"):
            if limb not in lifted and not contact[limb]:
                lifted[limb] = t
    assert set(lifted) == {"left", "right"}
    assert abs(lifted["left"] - lifted["right"]) <= period + 1e-9, lifted
