"""The robot description: URDF (through yourdfpy) and MJCF (through MuJoCo) forward
kinematics equal kinematics.py; limits equal the paper's; masses add up; the command."""
from __future__ import annotations

import io
import math
import random
import subprocess
import sys

import mujoco
import numpy as np
import pytest
import yourdfpy

from firmware_bridge.joints import LIMB_KINDS, LIMBS, JOINT_NAMES, JointLimits, joint_name
from morphoarms_ros.description import (SCENES, DescriptionError, build_robot, model_from_config,
                                        to_mjcf, to_urdf)
from morphoarms_ros.description.model import TOTAL_MASS_KG, load_servo_specs
from morphoarms_ros.kinematics import LimbGeometry, forward_kinematics

MODEL = model_from_config()
GEOMETRY = MODEL.geometry
PAPER_LIMITS = {"shoulder": (-math.pi / 6, math.pi / 6), "upper_arm": (-math.pi / 2, math.pi / 4),
                "forearm": (-math.pi / 2, math.pi / 2)}


def random_poses(count: int, seed: int) -> list[dict[str, float]]:
    rng = random.Random(seed)
    limits = JointLimits()
    return [{name: rng.uniform(*limits[name]) for name in JOINT_NAMES} for _ in range(count)]


@pytest.fixture(scope="module")
def urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(io.BytesIO(to_urdf(MODEL).encode()), load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def test_urdf_fk_equals_kinematics_at_random_in_limit_poses(urdf):
    for pose in random_poses(60, seed=1):
        urdf.update_cfg({name: pose[name] for name in urdf.actuated_joint_names if name in pose})
        for limb in LIMBS:
            expected = forward_kinematics(limb, [pose[joint_name(limb, k)] for k in LIMB_KINDS], GEOMETRY)
            tip = urdf.get_transform(frame_to=f"{limb}_tip", frame_from="base_link")[:3, 3]
            assert np.allclose(tip, expected, atol=1e-6, rtol=0), (limb, pose)


def test_mjcf_fk_equals_kinematics_at_random_in_limit_poses():
    model = mujoco.MjModel.from_xml_string(to_mjcf(MODEL))
    data = mujoco.MjData(model)
    base = model.body("base_link").id
    for pose in random_poses(60, seed=2):
        for name, angle in pose.items():
            data.qpos[model.jnt_qposadr[model.joint(name).id]] = angle
        mujoco.mj_kinematics(model, data)
        rotation = data.xmat[base].reshape(3, 3)
        for limb in LIMBS:
            expected = forward_kinematics(limb, [pose[joint_name(limb, k)] for k in LIMB_KINDS], GEOMETRY)
            tip = rotation.T @ (data.site(f"{limb}_tip").xpos - data.xpos[base])
            assert np.allclose(tip, expected, atol=1e-6, rtol=0), (limb, pose)


def test_a_changed_geometry_changes_both_formats():
    geometry = LimbGeometry(body_radius=0.2, shoulder_link=0.1, upper_arm=0.16, forearm=0.3)
    model = build_robot(geometry)
    mj = mujoco.MjModel.from_xml_string(to_mjcf(model))
    data = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, data)
    base = data.xpos[mj.body("base_link").id]
    expected = forward_kinematics("left", (0.0, 0.0, 0.0), geometry)
    assert np.allclose(data.site("left_tip").xpos - base, expected, atol=1e-6)
    urdf = yourdfpy.URDF.load(io.BytesIO(to_urdf(model).encode()), load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)
    assert np.allclose(urdf.get_transform("left_tip", "base_link")[:3, 3], expected, atol=1e-6)


def test_limits_equal_the_papers_in_both_formats(urdf):
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL))
    for limb in LIMBS:
        for kind, (lo, hi) in PAPER_LIMITS.items():
            name = joint_name(limb, kind)
            joint = urdf.joint_map[name]
            assert (joint.limit.lower, joint.limit.upper) == pytest.approx((lo, hi), abs=1e-12)
            assert tuple(mj.jnt_range[mj.joint(name).id]) == pytest.approx((lo, hi), abs=1e-12)
            assert tuple(mj.actuator_ctrlrange[mj.actuator(name).id]) == pytest.approx((lo, hi), abs=1e-12)


def test_joint_names_and_base_link(urdf):
    assert urdf.base_link == "base_link"
    assert set(JOINT_NAMES) <= set(urdf.actuated_joint_names)
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL))
    assert {mj.actuator(i).name for i in range(mj.nu)} == set(JOINT_NAMES)


def test_masses_add_up_to_the_papers_and_torques_are_the_manufacturers(urdf):
    assert MODEL.total_mass == pytest.approx(TOTAL_MASS_KG, abs=1e-9)
    assert sum(link.inertial.mass for link in urdf.robot.links if link.inertial) == pytest.approx(10.4)
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL))
    assert sum(mj.body_mass) == pytest.approx(10.4)
    specs = load_servo_specs()
    assert [specs[n].stall_torque_nm for n in ("MX-28", "MX-106", "MX-64")] == [2.5, 8.4, 6.0]
    for limb in LIMBS:
        for kind, servo in (("shoulder", "MX-28"), ("upper_arm", "MX-106"), ("forearm", "MX-64"),
                            ("gripper", "AX-12A")):
            actuator = mj.actuator(joint_name(limb, kind))
            assert tuple(actuator.forcerange) == pytest.approx(
                (-specs[servo].stall_torque_nm, specs[servo].stall_torque_nm))
            assert urdf.joint_map[joint_name(limb, kind)].limit.effort == pytest.approx(
                specs[servo].stall_torque_nm)


def test_the_robot_collides_only_with_the_scene_and_only_the_manipulator_grasps():
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL, SCENES["paper_task"]))

    def collide(a: str, b: str) -> bool:
        ga, gb = mj.geom(a), mj.geom(b)
        return bool(ga.contype[0] & gb.conaffinity[0] or gb.contype[0] & ga.conaffinity[0])

    robot = [mj.geom(g).name for g in range(mj.ngeom)
             if mj.geom_bodyid[g] not in (0, mj.body("ball").id, mj.body("box").id)
             and mj.geom(g).name]
    assert not any(collide(a, b) for a in robot for b in robot)
    for limb in LIMBS:
        for scenery in ("floor", "box_floor", "box_north", "ball"):
            assert collide(f"{limb}_foot_a", scenery) and collide(f"{limb}_foot_b", scenery)
        assert collide(f"{limb}_finger_a_geom", "ball") and collide(f"{limb}_palm", "ball")
        assert not collide(f"{limb}_finger_a_geom", "floor") and not collide(f"{limb}_palm", "floor")
        pads_grasp = collide(f"{limb}_finger_a_pad_upper", "ball")
        assert pads_grasp == (limb == "front"), limb
    assert collide("body", "floor") and collide("ball", "floor") and collide("ball", "box_south")


def test_the_scene_holds_the_ball_and_the_box_where_the_paper_says():
    scene = SCENES["paper_task"]
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL, scene))
    data = mujoco.MjData(mj)
    mujoco.mj_kinematics(mj, data)
    assert data.body("ball").xpos[:2] == pytest.approx((0.0, 0.0))
    assert mj.geom("ball").size[0] == pytest.approx(0.0335)
    assert mj.body("ball").mass[0] == pytest.approx(0.057)
    assert data.body("box").xpos[:2] == pytest.approx((0.0, 0.2))
    assert data.body("base_link").xpos[:2] == pytest.approx((2.0, 1.0))
    front = data.site("front_tip").xpos - data.body("base_link").xpos
    heading = math.atan2(front[1], front[0])
    assert heading == pytest.approx(math.atan2(-1.0, -2.0))


def test_a_geometry_the_model_cannot_hold_is_a_clear_error():
    with pytest.raises(DescriptionError, match="forearm"):
        build_robot(LimbGeometry(forearm=0.05))
    with pytest.raises(DescriptionError, match="total mass"):
        build_robot(total_mass=1.0)


def run_cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "morphoarms_ros", "description", *args],
                          capture_output=True, text=True, timeout=120, **kwargs)


def test_command_prints_both_formats():
    urdf = run_cli("--format", "urdf")
    assert urdf.returncode == 0, urdf.stderr
    assert urdf.stdout.lstrip().startswith("<?xml") and "<robot" in urdf.stdout
    mjcf = run_cli("--format", "mjcf", "--scene", "paper_task")
    assert mjcf.returncode == 0, mjcf.stderr
    model = mujoco.MjModel.from_xml_string(mjcf.stdout)
    assert model.body("ball").id > 0


def test_command_refuses_a_scene_for_urdf_and_an_existing_output(tmp_path):
    bad = run_cli("--format", "urdf", "--scene", "paper_task")
    assert bad.returncode == 2 and "needs --format mjcf" in bad.stderr and "Traceback" not in bad.stderr
    existing = tmp_path / "robot.urdf"
    existing.write_text("keep me")
    refused = run_cli("--output", str(existing))
    assert refused.returncode == 1 and "exists" in refused.stderr
    assert existing.read_text() == "keep me"
    fresh = tmp_path / "new.urdf"
    assert run_cli("--output", str(fresh)).returncode == 0
    assert "<robot" in fresh.read_text()


def test_command_reports_a_bad_config_in_one_sentence(tmp_path):
    import shutil

    from morphoarms_ros.config import config_dir

    for name in ("gait.yaml", "robot.yaml"):
        shutil.copy(config_dir() / name, tmp_path / name)
    text = (tmp_path / "gait.yaml").read_text().replace("forearm: 0.275", "forearm: 0.05")
    (tmp_path / "gait.yaml").write_text(text)
    import os

    result = run_cli("--format", "mjcf", env=dict(os.environ, MORPHOARMS_CONFIG_DIR=str(tmp_path)))
    assert result.returncode == 2
    assert "cannot build the robot description" in result.stderr and "Traceback" not in result.stderr


def test_root_link_has_no_inertia_and_the_body_mass_sits_on_a_fixed_child(urdf):
    """KDL (robot_state_publisher) refuses an inertia on the root link."""
    assert urdf.robot.links[0].name == "base_link" and urdf.link_map["base_link"].inertial is None
    joint = urdf.joint_map["base_inertia_joint"]
    assert (joint.type, joint.parent, joint.child) == ("fixed", "base_link", "base_inertia")
    assert urdf.link_map["base_inertia"].inertial.mass == pytest.approx(MODEL.links[0].inertial.mass)


def test_gripper_limits_equal_the_mjcf_hard_stop_and_the_fingers_mimic(urdf):
    mj = mujoco.MjModel.from_xml_string(to_mjcf(MODEL))
    for limb in LIMBS:
        for name in (joint_name(limb, "gripper"), f"{limb}_finger_b"):
            joint = urdf.joint_map[name]
            assert (joint.limit.lower, joint.limit.upper) == pytest.approx(
                tuple(mj.jnt_range[mj.joint(name).id]), abs=1e-12)
            assert joint.limit.lower == 0.0
        mimic = urdf.joint_map[f"{limb}_finger_b"].mimic
        assert mimic.joint == joint_name(limb, "gripper") and mimic.multiplier == 1.0
