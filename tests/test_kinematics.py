"""Limb kinematics: FK/IK round trip over the workspace, limits, the xi equations."""
from __future__ import annotations

import math

import pytest
from hypothesis import given, settings, strategies as st

from firmware_bridge.joints import LIMBS, STANCE, JointLimits
from morphoarms_ros.kinematics import (IKError, LimbAngles, LimbGeometry, forward_kinematics,
                                       inverse_kinematics, lift_compensation,
                                       straight_line_compensation, theta_tilde)

GEOMETRY = LimbGeometry()
LIMITS = JointLimits()
THETA1_INIT = math.radians(30)


def test_stance_foot_is_below_the_shoulder_with_a_vertical_forearm():
    foot = forward_kinematics("front", (STANCE["shoulder"], STANCE["upper_arm"], STANCE["forearm"]),
                              GEOMETRY)
    assert foot.x == pytest.approx(0.15 + 0.095 + 0.155 * math.cos(THETA1_INIT))
    assert foot.y == pytest.approx(0.0)
    assert foot.z == pytest.approx(-0.155 * 0.5 - 0.275)


@pytest.mark.parametrize("limb, axis", [("front", (1, 0)), ("left", (0, 1)), ("back", (-1, 0)),
                                        ("right", (0, -1))])
def test_limbs_point_along_rep103_axes(limb, axis):
    foot = forward_kinematics(limb, (0.0, -math.pi / 6, -math.pi / 3), GEOMETRY)
    reach = 0.15 + 0.095 + 0.155 * math.cos(THETA1_INIT)
    assert (foot.x, foot.y) == pytest.approx((reach * axis[0], reach * axis[1]), abs=1e-12)


def test_positive_shoulder_turns_counter_clockwise():
    foot = forward_kinematics("front", (0.3, -math.pi / 6, -math.pi / 3), GEOMETRY)
    assert foot.y > 0


@settings(max_examples=300, deadline=None)
@given(limb=st.sampled_from(LIMBS),
       shoulder=st.floats(-math.pi / 6, math.pi / 6),
       upper=st.floats(-math.pi / 2, math.pi / 4),
       fore=st.floats(-math.pi / 2, -0.05))
def test_fk_ik_round_trip_over_the_workspace(limb, shoulder, upper, fore):
    angles = LimbAngles(shoulder, upper, fore)
    tip = forward_kinematics(limb, angles, GEOMETRY)
    solved = inverse_kinematics(limb, tip, GEOMETRY, LIMITS, near=angles)
    assert forward_kinematics(limb, solved, GEOMETRY) == pytest.approx(tip, abs=1e-9)
    assert solved == pytest.approx(angles, abs=1e-6)


def test_ik_refuses_a_target_out_of_reach():
    with pytest.raises(IKError, match="out of reach"):
        inverse_kinematics("front", (1.5, 0.0, 0.0), GEOMETRY)


def test_ik_refuses_a_target_needing_a_joint_outside_its_limits():
    # Reachable, but 90 deg to the side of the front limb: the shoulder limit is 30 deg.
    with pytest.raises(IKError, match="limits"):
        inverse_kinematics("front", (0.15, 0.35, -0.2), GEOMETRY, LIMITS)
    # Without limits the same target is solved.
    inverse_kinematics("front", (0.15, 0.35, -0.2), GEOMETRY)


def test_ik_refuses_non_finite_targets():
    with pytest.raises(IKError):
        inverse_kinematics("front", (float("nan"), 0.0, 0.0), GEOMETRY)


def paper_xi(tt, t1):
    return math.acos((2 * math.cos(tt) - 1) * math.cos(t1)) - t1


def corrected_xi(tt, t1, l_ua, l_sh):
    l_max = l_sh + l_ua * math.cos(t1)
    return math.acos(2 * (math.cos(tt) - 1) * l_max / l_ua + math.cos(t1)) - t1


@pytest.mark.parametrize("tt", [0.0, 0.1, 0.25, 0.4, math.pi / 6])
def test_xi_matches_the_paper_and_the_corrected_equations(tt):
    assert lift_compensation(tt, THETA1_INIT, 0.155) == pytest.approx(paper_xi(tt, THETA1_INIT))
    assert lift_compensation(tt, THETA1_INIT, 0.155, 0.095) == pytest.approx(
        corrected_xi(tt, THETA1_INIT, 0.155, 0.095))


def test_xi_is_zero_at_the_extremes_and_grows_towards_the_middle():
    assert lift_compensation(0.0, THETA1_INIT, 0.155) == pytest.approx(0.0, abs=1e-12)
    values = [lift_compensation(tt, THETA1_INIT, 0.155, 0.095) for tt in (0.1, 0.3, math.pi / 6)]
    assert values == sorted(values) and values[0] > 0
    # The paper's figure at theta_tilde = pi/6: arccos(0.634) - 30 deg = 20.6 deg.
    assert math.degrees(lift_compensation(math.pi / 6, THETA1_INIT, 0.155)) == pytest.approx(20.6, abs=0.1)


def test_paper_xi_keeps_the_paper_delta_horizontal():
    tt = 0.4
    xi = lift_compensation(tt, THETA1_INIT, 0.155)
    delta_horizontal = 0.155 * (math.cos(THETA1_INIT) - math.cos(THETA1_INIT + xi))
    assert delta_horizontal == pytest.approx(2 * (1 - math.cos(tt)) * 0.155 * math.cos(THETA1_INIT))


def test_xi_outside_its_domain_is_an_error():
    with pytest.raises(ValueError):
        lift_compensation(math.pi, THETA1_INIT, 0.155, 0.5)


def test_straight_line_compensation_keeps_the_foot_on_the_chord():
    extreme = math.pi / 6
    l_max = GEOMETRY.stance_reach()
    for shoulder in (-extreme, -0.3, 0.0, 0.2, extreme):
        xi = straight_line_compensation(shoulder, extreme, THETA1_INIT, 0.155, 0.095)
        reach = 0.095 + 0.155 * math.cos(THETA1_INIT + xi)
        assert reach * math.cos(shoulder) == pytest.approx(l_max * math.cos(extreme))


def test_theta_tilde():
    assert theta_tilde(math.pi / 6, math.pi / 6) == 0.0
    assert theta_tilde(-math.pi / 6, math.pi / 6) == 0.0
    assert theta_tilde(0.0, math.pi / 6) == pytest.approx(math.pi / 6)
    assert theta_tilde(0.1, math.pi / 6) == pytest.approx(math.pi / 6 - 0.1)


@pytest.mark.parametrize("limb", LIMBS)
def test_ik_of_many_targets_at_once_equals_ik_of_each(limb):
    """The planner's limit check and speed bound solve 257 targets per curve at once; each
    must be the solution (and the choice of elbow) of the one-target IK."""
    import numpy as np

    from morphoarms_ros.kinematics import inverse_kinematics_many

    rng = np.random.default_rng(7)
    angles = np.column_stack([rng.uniform(-1.2, 1.2, 200), rng.uniform(-1.4, 0.6, 200),
                              rng.uniform(-2.6, -0.2, 200)])
    targets = np.array([tuple(forward_kinematics(limb, a, GEOMETRY)) for a in angles])
    near = (0.1, -0.5, -1.0)
    many = inverse_kinematics_many(limb, targets, GEOMETRY, near)
    for target, solved in zip(targets, many):
        assert tuple(solved) == pytest.approx(
            tuple(inverse_kinematics(limb, tuple(target), GEOMETRY, None, near)), abs=1e-12)
    far = targets.copy()
    far[57] = (5.0, 5.0, 0.0)
    with pytest.raises(IKError, match="out of reach") as many_error:
        inverse_kinematics_many(limb, far, GEOMETRY, near)
    with pytest.raises(IKError) as one_error:
        inverse_kinematics(limb, tuple(far[57]), GEOMETRY, None, near)
    assert str(many_error.value) == str(one_error.value)
