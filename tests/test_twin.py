"""The physics twin core: servos limited by speed and torque, ground truth, the wire
adapter, the observer's report, and clear errors."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_bridge.joints import JOINT_NAMES, stance_pose
from firmware_bridge.link import BridgeConfig
from morphoarms_ros.description.model import servo_of
from morphoarms_ros.twin.observer import PhysicsObserver, convex_hull, stability_margin
from morphoarms_ros.twin.physics import Twin, TwinError
from morphoarms_ros.twin.servos import ServoUnits
from morphoarms_ros.twin.wired import WiredTwin, grasp_ball

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def standing() -> Twin:
    return Twin(scene="paper_task")


def test_the_twin_stands_in_the_papers_scene(standing):
    state = standing.state()
    assert state.t == 0.0
    assert all(state.feet_contact.values())
    assert (state.body.x, state.body.y) == pytest.approx((2.0, 1.0), abs=1e-3)
    assert state.body.yaw == pytest.approx(math.atan2(-1, -2), abs=1e-3)
    assert state.body.z == pytest.approx(0.155 * 0.5 + 0.275 + 0.006, abs=0.005)
    assert state.ball == pytest.approx((0.0, 0.0, 0.0335), abs=1e-3)
    assert not state.body_on_floor and not standing.tipped_over()
    for name, angle in stance_pose(0.0).items():
        assert state.joint_positions[name] == pytest.approx(angle, abs=math.radians(2))
    # Standing on four feet, every upper arm carries part of the 10.4 kg.
    assert all(abs(state.joint_torques[f"{l}_upper_arm"]) > 0.5 for l in ("front", "left", "back", "right"))
    assert standing.ball_in_box() is False


def ramp(twin: Twin, goals: dict[str, float], seconds: float) -> None:
    start = {n: float(v) for n, v in zip(JOINT_NAMES, twin.joint_positions()) if n in goals}
    steps = int(seconds / 0.02)
    t0 = twin.time
    for k in range(1, steps + 1):
        twin.set_targets({n: start[n] + (goals[n] - start[n]) * k / steps for n in goals})
        twin.advance(t0 + k * 0.02)


def test_a_goal_beyond_the_servos_speed_is_followed_at_its_real_speed():
    from morphoarms_ros.gait import GaitConfig
    from morphoarms_ros.gait.primitives import manipulation_pose

    twin = Twin(scene=None)
    pose = manipulation_pose(GaitConfig(), stance_pose(0.0))
    ramp(twin, {n: pose[n] for n in ("left_shoulder", "right_shoulder")}, 2.0)
    ramp(twin, {n: pose[n] for n in ("front_upper_arm", "front_forearm")}, 2.0)
    twin.advance(twin.time + 0.5)
    assert not twin.state().feet_contact["front"]
    twin.set_targets({"front_gripper": 1.5})  # an unloaded AX-12A asked to jump 1.5 rad
    t0 = twin.time
    speeds = []
    for k in range(1, 60):
        twin.advance(t0 + k * 0.005)
        speeds.append(abs(float(twin.joint_velocities()[JOINT_NAMES.index("front_gripper")])))
    no_load = servo_of("gripper").no_load_speed_rad_s
    assert max(speeds) <= no_load * 1.001
    assert max(speeds) > 0.8 * no_load  # and it does run at (nearly) full speed
    assert twin.joint_positions()[JOINT_NAMES.index("front_gripper")] > 1.2


def test_a_torque_above_stall_saturates_and_is_reported():
    twin = Twin(scene=None)
    observer = PhysicsObserver(twin).attach()
    # Turning all four shoulders at once with the feet on the floor asks the MX-28s for
    # more than their 2.5 N m (the feet must drag).
    twin.set_targets({f"{l}_shoulder": 0.5 for l in ("front", "left", "back", "right")})
    twin.advance(1.0)
    assert np.all(np.abs(twin.joint_torques()) <= twin.stall + 1e-9)
    report = observer.report()
    assert report["peak_torque_ratio"]["front_shoulder"] >= 0.999
    assert report["saturated_s"]["front_shoulder"] > 0.05


def test_lifting_two_neighbouring_limbs_tips_the_robot_over():
    twin = Twin(scene=None)
    observer = PhysicsObserver(twin).attach()
    for limb in ("front", "left"):
        twin.set_targets({f"{limb}_upper_arm": 0.78, f"{limb}_forearm": -0.3})
    twin.advance(3.0)
    report = observer.report([("lift", 0.0, 3.0)])
    assert report["tipped_over"] and 0.0 < report["tipped_at"] <= 3.0
    assert report["tipped_during"] == "lift"
    assert report["min_stability_margin_m"] < 0


def test_floor_contacts_equal_a_contact_by_contact_reading():
    def plain(twin: Twin):
        feet, by_geom, body_on_floor = {}, {}, False
        floor = twin.model.geom("floor").id
        for i in range(twin.data.ncon):
            contact = twin.data.contact[i]
            a, b = (int(g) for g in contact.geom)
            if floor not in (a, b):
                continue
            other = b if a == floor else a
            if other in twin.foot_limbs:
                point = (float(contact.pos[0]), float(contact.pos[1]))
                feet.setdefault(twin.foot_limbs[other], []).append(point)
                by_geom[other] = point
            body_on_floor = body_on_floor or other == twin.model.geom("body").id
        return feet, body_on_floor, by_geom

    twin = Twin(scene="paper_task")
    standing = twin.floor_contacts_by_geom()
    assert standing == plain(twin) and len(standing[0]) == 4 and not standing[1]
    for limb in ("front", "left"):  # tip it over: the body lands on the floor
        twin.set_targets({f"{limb}_upper_arm": 0.78, f"{limb}_forearm": -0.3})
    twin.advance(3.0)
    tipped = twin.floor_contacts_by_geom()
    assert tipped == plain(twin) and tipped[1]


def test_stability_margin_inside_outside_and_degenerate():
    square = [(1, 1), (-1, 1), (-1, -1), (1, -1), (0, 0)]
    assert len(convex_hull(square)) == 4
    assert stability_margin((0, 0), square) == pytest.approx(1.0)
    assert stability_margin((0.5, 0), square) == pytest.approx(0.5)
    assert stability_margin((3, 0), square) == pytest.approx(-2.0)
    assert stability_margin((0, 1), [(-1, 0), (1, 0)]) == pytest.approx(-1.0)
    assert stability_margin((0, 0), []) == -math.inf


def plain_margin(point, support):
    """The stability margin as first written (helper functions, no unrolling): the
    reference for the observer's unrolled one, which must give the very same floats."""
    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def segment_distance(p, a, b):
        ax, ay = b[0] - a[0], b[1] - a[1]
        length2 = ax * ax + ay * ay
        u = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * ax + (p[1] - a[1]) * ay) / length2))
        return math.hypot(p[0] - a[0] - u * ax, p[1] - a[1] - u * ay)

    pts = sorted(set(support))
    hull = pts
    if len(pts) > 2:
        lower, upper = [], []
        for chain, order in ((lower, pts), (upper, list(reversed(pts)))):
            for q in order:
                while len(chain) >= 2 and cross(chain[-2], chain[-1], q) <= 1e-12:
                    chain.pop()
                chain.append(q)
        hull = lower[:-1] + upper[:-1]
    if not hull:
        return -math.inf
    if len(hull) < 3:
        return -segment_distance(point, hull[0], hull[-1])
    inside, nearest = True, math.inf
    for i, a in enumerate(hull):
        b = hull[(i + 1) % len(hull)]
        if (b[0] - a[0]) * (point[1] - a[1]) - (b[1] - a[1]) * (point[0] - a[0]) < 0:
            inside = False
        nearest = min(nearest, segment_distance(point, a, b))
    return nearest if inside else -nearest


def test_the_unrolled_stability_margin_equals_the_plain_one_exactly():
    rng = np.random.default_rng(7)
    cases = 0
    for _ in range(400):
        count = int(rng.integers(0, 9))  # the twin's feet give at most 8 floor contacts
        support = [tuple(p) for p in rng.normal(0.0, 0.2, (count, 2)).tolist()]
        if rng.random() < 0.3:  # on a grid: duplicates and collinear points
            support = [(round(x, 1), round(y, 1)) for x, y in support]
        if support and rng.random() < 0.2:
            support.append(support[0])
        for point in [tuple(rng.normal(0.0, 0.2, 2).tolist()), (0.0, 0.0)] + support[:1]:
            assert stability_margin(point, support) == plain_margin(point, support), (point, support)
            cases += 1
    assert cases > 1000


def test_the_torque_peaks_reduced_in_blocks_equal_a_plain_per_period_record(monkeypatch):
    import morphoarms_ros.twin.observer as observer_module

    monkeypatch.setattr(observer_module, "TORQUE_BLOCK", 7)  # many block boundaries
    twin = Twin(scene=None)
    observer = PhysicsObserver(twin).attach()
    rows: list[np.ndarray] = []
    ends: list[int] = []  # len(rows) at each sample after attach's

    def record(twin: Twin) -> None:  # runs after the observer, as a plain reference
        rows.append(np.abs(twin.joint_torques()) / twin.stall)
        if len(observer.samples) - 1 > len(ends):
            ends.append(len(rows))

    twin.step_listeners.append(record)
    twin.set_targets({f"{l}_shoulder": 0.5 for l in ("front", "left", "back", "right")})
    for t in (0.013, 0.31, 0.5, 0.77, 1.0):  # slices of time across sample instants
        twin.advance(t)
    observer.report()  # takes a last sample
    ends.append(len(rows))
    expected = [np.zeros(len(JOINT_NAMES))]  # attach's sample: nothing before it
    start = 0
    for end in ends:
        expected.append(np.max(rows[start:end], axis=0) if end > start else np.zeros(len(JOINT_NAMES)))
        start = end
    assert len(observer.sample_peaks) == len(expected) > 40
    for got, want in zip(observer.sample_peaks, expected):
        assert np.array_equal(got, want)
    assert np.array_equal(observer.peak, np.max(expected, axis=0))
    assert np.array_equal(observer.saturated_steps,
                          np.sum(np.array(rows) >= observer_module.SATURATED, axis=0))
    assert observer.saturated_steps.max() > 0  # the shoulders did saturate


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_servo_units_round_trip_through_the_bridges_calibration(profile):
    config = BridgeConfig.from_params({})
    units = ServoUnits(profile, config)
    pose = dict(stance_pose(0.3), front_shoulder=0.2, back_forearm=-1.0)
    angles = np.array([pose[n] for n in JOINT_NAMES])
    assert np.allclose(units.to_angles(units.to_values(angles)), angles)
    if profile == "morphogear":
        values = config.morphogear.mx_values(pose, config.limits) + config.morphogear.ax_values(pose, config.limits)
        tolerance = math.radians(0.5)
    else:
        by_id = config.ticks.goal_ticks(pose)
        values = [by_id[i] for i in range(1, 17)]
        tolerance = config.ticks.joints["front_gripper"].model.rad_per_tick  # the coarsest
    assert np.allclose(units.to_angles(values), angles, atol=tolerance)


@pytest.mark.parametrize("profile", ["morphogear", "ticks"])
def test_the_wire_moves_the_twin_in_both_profiles(profile):
    from morphoarms_ros.session.core_replay import ReplaySettings

    wired = WiredTwin(ReplaySettings(profile=profile), scene=None)
    wired.run_until(2.0)  # past the bridge's start-up writes
    wired.run_commands(["step_forward"])
    report = wired.report()
    (step,) = report["primitives"]
    duration = wired.pipeline.gait_config["duration.step"]
    # The primitive's end is seen on the control tick after it (20 ms).
    assert step["name"] == "step_forward" and step["t_end"] - step["t_start"] == pytest.approx(duration, abs=0.021)
    # The paper's step walks: most of the kinematic 0.23 m forward, little aside, no tip.
    assert step["dx"] > 0.15 and abs(step["dy"]) < 0.05 and not report["tipped_over"]
    assert wired.servos.present().shape == (16,)
    assert report["final_body_pose"]["z"] > 0.3


def test_missing_mujoco_is_one_sentence():
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from morphoarms_ros.twin.physics import Twin, TwinError\n"
            "try:\n    Twin()\nexcept TwinError as exc:\n    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "needs MuJoCo" in out.stdout and "pip install mujoco" in out.stdout


def test_a_scene_or_parameter_the_model_cannot_build_is_a_clear_error():
    with pytest.raises(TwinError, match="unknown scene"):
        Twin(scene="moon")
    with pytest.raises(TwinError, match="timestep"):
        Twin(timestep=0.5)
    with pytest.raises(TwinError, match="cannot build the twin") as caught:
        Twin(robot=_robot_with_negative_body_mass())
    assert "Traceback" not in str(caught.value)


def _robot_with_negative_body_mass():
    """A robot MuJoCo refuses to compile."""
    import dataclasses

    from morphoarms_ros.description.model import build_robot

    robot = build_robot()
    body, *limbs = robot.links
    body = dataclasses.replace(body, inertial=dataclasses.replace(body.inertial, mass=-1.0))
    return dataclasses.replace(robot, links=(body, *limbs))


def test_replay_physics_of_the_demo_session_writes_the_physics_report():
    from morphoarms_ros.twin.replay import replay_physics

    result = replay_physics(REPO / "data" / "demo_session" / "bag")
    physics = result.physics
    assert set(physics) >= {"tipped_over", "tipped_at", "primitives", "peak_torque_ratio",
                            "min_stability_margin_m", "ball_in_box", "final_body_pose"}
    assert physics["tipped_over"] is False and physics["tipped_at"] is None
    assert result.tipped_sentence is None
    names = [p["name"] for p in physics["primitives"]]
    assert names == [p.name for p in result.result.report.primitives] and "switch_mode" in names
    for p in physics["primitives"]:
        assert set(p) >= {"name", "t_start", "dx", "dy", "dyaw"} and p["t_end"] >= p["t_start"]
    assert set(physics["peak_torque_ratio"]) == set(JOINT_NAMES)
    assert all(0.0 <= v <= 1.0 + 1e-9 for v in physics["peak_torque_ratio"].values())
    assert isinstance(physics["ball_in_box"], bool)
    assert set(physics["final_body_pose"]) == {"x", "y", "z", "yaw"}


def test_twin_yaml_holds_exactly_the_declared_parameters_at_their_defaults():
    from morphoarms_ros.config import load_node_params
    from morphoarms_ros.twin.serve import TWIN_DEFAULTS

    assert load_node_params("twin.yaml", "twin_node") == dict(TWIN_DEFAULTS)


def test_the_gripper_grasps_and_lifts_the_ball_by_contact_alone():
    from morphoarms_ros.description.mjcf import Scene

    # The robot placed 0.48 m east of the ball, facing it (west); the box 0.2 m north.
    wired = WiredTwin(twin=Twin(scene=Scene(robot_xy=(0.48, 0.0))))
    twin = wired.twin
    assert twin.model.neq == 4  # the four finger couplings: nothing attaches the ball
    wired.run_until(2.0)  # past the bridge's start-up writes
    wired.run_commands(["switch_mode", "gripper_open"])
    # The operator's grasp: reach the ball (aimed clear of the box), close, lift 10 cm.
    assert grasp_ball(twin, wired.say, twin.scene.box_xy) is not None  # within reach
    assert twin.ball()[2] > 0.1  # held up by the fingers' friction
    grip = twin.joint_positions()[JOINT_NAMES.index("front_gripper")]
    assert grip > 0.2  # the fingers stand open around the ball, squeezing it
    wired.run_commands(["gripper_open"], settle=2.0)
    assert twin.ball()[2] < 0.04  # let go, it falls
    assert not wired.report()["tipped_over"]


def test_the_sensitivity_knobs_move_the_centre_of_mass_and_soften_the_servos():
    twin = Twin(scene=None)
    twin.shift_body_com(0.02, -0.01)
    twin.advance(0.3)
    com = twin.centre_of_mass()
    assert (com[0], com[1]) == pytest.approx((0.02, -0.01), abs=1e-3)
    soft = Twin(scene=None)
    soft.set_stiffness(0.25)
    # A servo now reaches its stall torque at 0.25 rad of error instead of 0.05 rad.
    gains = soft.model.actuator_gainprm[:len(JOINT_NAMES), 0]
    assert gains * 0.25 == pytest.approx(soft.stall)
    soft.set_torque(False)
    soft.set_torque(True)  # the softer gain survives a torque off and on
    assert soft.model.actuator_gainprm[:len(JOINT_NAMES), 0] * 0.25 == pytest.approx(soft.stall)
    with pytest.raises(TwinError, match="saturation error"):
        soft.set_stiffness(0.0)
