"""The robot on the graph: description.tf_tree (pure) and tf_publisher_node (real rclpy),
with the bridge on a simulated STM32 pty: transforms on /tf and /tf_static compose to
kinematics.py's forward kinematics at random poses driven through the wire."""
from __future__ import annotations

import glob
import json
import math
import random
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from firmware_bridge.joints import JOINT_NAMES, LIMB_KINDS, LIMBS, JointLimits, joint_name
from morphoarms_ros.description import SCENES, model_from_config, to_urdf
from morphoarms_ros.description.tf_tree import (IDENTITY, TfTree, Transform, compose, default_urdf,
                                                pose_transform, scene_markers)
from morphoarms_ros.kinematics import forward_kinematics
from morphoarms_ros.station.robot_model import ModelError

GEOMETRY = model_from_config().geometry


def chain_to(frame: str, transforms: dict[str, Transform], root: str = "base_link") -> Transform:
    """``frame`` in ``root`` from transforms keyed by child frame."""
    chain = []
    while frame != root:
        transform = transforms[frame]
        chain.append(transform)
        frame = transform.parent
    total = Transform(root, root, (0.0, 0.0, 0.0), IDENTITY)
    for transform in reversed(chain):
        total = compose(total, transform)
    return total


def tips_error(transforms: dict[str, Transform], pose: dict[str, float]) -> float:
    worst = 0.0
    for limb in LIMBS:
        tip = chain_to(f"{limb}_tip", transforms).translation
        expected = forward_kinematics(limb, [pose[joint_name(limb, k)] for k in LIMB_KINDS], GEOMETRY)
        worst = max(worst, *(abs(a - b) for a, b in zip(tip, expected)))
    return worst


def random_pose(rng: random.Random) -> dict[str, float]:
    limits = JointLimits()
    return {name: rng.uniform(*limits[name]) for name in JOINT_NAMES}


# --- the pure core ---------------------------------------------------------------------------
def test_tree_transforms_compose_to_the_forward_kinematics():
    tree = TfTree(default_urdf())
    assert tree.root == "base_link" and set(tree.actuated_joints) == set(JOINT_NAMES)
    rng = random.Random(7)
    for _ in range(50):
        pose = random_pose(rng)
        transforms = {t.child: t for t in tree.static_transforms() + tree.joint_transforms(pose)}
        assert tips_error(transforms, pose) < 1e-6


def test_the_mimic_finger_follows_the_gripper_and_unknown_joints_are_left_out():
    tree = TfTree(default_urdf())
    moving = {t.child: t for t in tree.joint_transforms({"front_gripper": 0.5, "left_shoulder": math.nan})}
    assert set(moving) == {"front_finger_a", "front_finger_b"}
    a, b = moving["front_finger_a"].rotation, moving["front_finger_b"].rotation
    # Axes +z and -z at the same angle: mirror images.
    assert a[2] == pytest.approx(math.sin(0.25)) and b[2] == pytest.approx(-math.sin(0.25))


@pytest.mark.parametrize("text, message", [
    ("<robot", "not valid XML"),
    ("<robot><link name='a'/><link name='b'/></robot>", "exactly one root"),
    ("<robot><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='b'/><axis xyz='0 0 0'/></joint></robot>", "zero vector"),
    ("<robot><link name='a'/><link name='b'/><joint name='j' type='revolute'><parent link='a'/>"
     "<child link='b'/><mimic joint='k'/></joint></robot>", "mimics 'k'"),
])
def test_a_urdf_it_cannot_use_is_one_sentence(text, message):
    with pytest.raises(ModelError, match=message):
        TfTree(text)


def test_a_pose_that_cannot_be_a_transform_is_refused():
    with pytest.raises(ValueError, match="quaternion is zero"):
        pose_transform("odom", "base_link", (0, 0, 0), (0, 0, 0, 0))
    with pytest.raises(ValueError, match="not finite"):
        pose_transform("odom", "base_link", (math.nan, 0, 0), (0, 0, 0, 1))
    assert pose_transform("a", "b", (1, 2, 3), (0, 0, 0, 2)).rotation == (0, 0, 0, 1)


def test_scene_markers_are_the_ball_and_the_box():
    markers = scene_markers(SCENES["paper_task"])
    assert [(m.ns, m.shape) for m in markers][:2] == [("ball", "sphere"), ("box", "cube")]
    assert len(markers) == 6 and markers[0].position[:2] == (0.0, 0.0)
    assert scene_markers(SCENES["paper_task"], ball_xyz=(1.0, 2.0, 0.5))[0].position == (1.0, 2.0, 0.5)


def test_tf_publisher_yaml_holds_exactly_the_declared_parameters_at_their_defaults():
    from firmware_bridge.params import defaults
    from morphoarms_ros.config import load_node_params
    from morphoarms_ros.description.tf_tree import TF_PUBLISHER_PARAMETERS

    assert load_node_params("tf_publisher.yaml", "tf_publisher_node") == defaults(TF_PUBLISHER_PARAMETERS)


def test_built_tf2_msgs_is_the_type_of_a_real_ros_install():
    """Its RIHS01 hash (rosidl's, installed with the package) equals the Jazzy one that
    rosbags ships, so /tf from here is the type RViz and Foxglove subscribe to."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for package, name in (("tf2_msgs", "TFMessage"), ("visualization_msgs", "MarkerArray")):
        [path] = glob.glob(f"{sys.prefix}/share/{package}/msg/{name}.json")
        installed = json.loads(Path(path).read_text())["type_hashes"][0]["hash_string"]
        assert installed == store.hash_rihs01(f"{package}/msg/{name}")


# --- the node, with the bridge on a simulated STM32 pty -----------------------------------
import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from firmware_bridge.link import BridgeConfig  # noqa: E402
from firmware_bridge.stm32_sim import PtySimulator, SimConfig, Stm32Sim  # noqa: E402
from helpers import spinning, wait_for  # noqa: E402
from morphoarms_ros import topics  # noqa: E402
from morphoarms_ros.nodes.serial_bridge_node import SerialBridgeNode  # noqa: E402
from morphoarms_ros.nodes.tf_publisher_node import LATCHED, TfPublisherNode  # noqa: E402


def _transform(msg) -> Transform:
    t, q = msg.transform.translation, msg.transform.rotation
    return Transform(msg.header.frame_id, msg.child_frame_id, (t.x, t.y, t.z), (q.x, q.y, q.z, q.w))


def _stamp(header) -> int:
    return header.stamp.sec * 10**9 + header.stamp.nanosec


class Probe:
    """A viewer (RViz): subscribes late to the latched topics, keeps /tf and /joint_states."""

    def __init__(self, context):
        self.node = rclpy.create_node("tf_probe", context=context)
        self.lock = threading.Condition()
        self.tf: dict[int, list[Transform]] = {}
        self.tf_static: list[Transform] = []
        self.states: list[JointState] = []
        self.description: list[str] = []
        self.markers: list[MarkerArray] = []
        self.commands = self.node.create_publisher(JointState, topics.JOINT_COMMANDS, 10)
        self.odom = self.node.create_publisher(Odometry, topics.BODY_ODOM, 10)
        self.twin = self.node.create_publisher(PoseStamped, topics.TWIN_BODY_POSE, 10)
        self.ball = self.node.create_publisher(PoseStamped, topics.TWIN_BALL_POSE, 10)
        self.node.create_subscription(TFMessage, topics.TF, self._on_tf, 100)
        self.node.create_subscription(TFMessage, topics.TF_STATIC, self._on_static, LATCHED)
        self.node.create_subscription(String, topics.ROBOT_DESCRIPTION,
                                      lambda m: self._keep(self.description, m.data), LATCHED)
        self.node.create_subscription(MarkerArray, topics.SCENE_MARKERS,
                                      lambda m: self._keep(self.markers, m), LATCHED)
        self.node.create_subscription(JointState, topics.JOINT_STATES,
                                      lambda m: self._keep(self.states, m), 100)

    def _keep(self, where: list, item) -> None:
        with self.lock:
            where.append(item)
            self.lock.notify_all()

    def _on_tf(self, msg) -> None:
        with self.lock:
            for t in msg.transforms:
                self.tf.setdefault(_stamp(t.header), []).append(_transform(t))
            self.lock.notify_all()

    def _on_static(self, msg) -> None:
        with self.lock:
            self.tf_static.extend(_transform(t) for t in msg.transforms)
            self.lock.notify_all()

    def wait(self, predicate, timeout: float = 30.0):
        with self.lock:
            return self.lock.wait_for(predicate, timeout)


@pytest.fixture
def robot(ros_context, tmp_path):
    """The bridge on a pty with the simulated STM32 (ticks: present positions come back),
    the TF publisher, and a probe that joins after them."""
    link = str(tmp_path / "ttyMORPHO")
    runner = PtySimulator(Stm32Sim("ticks", SimConfig(speed_scale=50)), link=link).start()
    bridge = SerialBridgeNode(context=ros_context, parameter_overrides=[
        Parameter("port", value=link), Parameter("profile", value="ticks")])
    publisher = TfPublisherNode(context=ros_context)
    probe = Probe(ros_context)
    try:
        with spinning(ros_context, bridge, publisher, probe.node):
            yield bridge, publisher, probe, runner
    finally:
        bridge.close()
        runner.stop()


@pytest.mark.ros
def test_transforms_through_the_wire_compose_to_the_forward_kinematics(robot):
    bridge, publisher, probe, runner = robot
    assert probe.wait(lambda: probe.tf_static and probe.description)
    assert probe.description[0] == to_urdf(model_from_config())
    static = {t.child: t for t in probe.tf_static}
    assert static["odom"].parent == "world" and "front_tip" in static and "base_inertia" in static
    calibration = BridgeConfig.from_params({}).ticks.joints
    rng = random.Random(19)
    for index in range(20):
        goal = random_pose(rng)
        probe.commands.publish(JointState(name=list(goal), position=list(goal.values())))
        wire = {n: calibration[n].to_angle(calibration[n].to_ticks(v)) for n, v in goal.items()}

        def arrived():
            if not probe.states:
                return False
            last = probe.states[-1]
            reached = all(abs(p - wire[n]) < 1e-9 for n, p in zip(last.name, last.position))
            return reached and len(last.name) == 16 and _stamp(last.header) in probe.tf
        assert probe.wait(arrived), f"pose {index} did not come back on /tf"
        with probe.lock:
            state = probe.states[-1]
            moving = probe.tf[_stamp(state.header)]
        pose = dict(zip(state.name, state.position))
        transforms = dict(static)
        transforms.update({t.child: t for t in moving})
        assert tips_error(transforms, pose) < 1e-6, index
        assert set(state.name) == set(publisher.tree.actuated_joints)  # the URDF's names
        # REP 103 on the same message: rad/s velocities (finite once two replies came),
        # no effort from the ticks profile (it reports no load).
        assert len(state.velocity) == 16 and list(state.effort) == []


@pytest.mark.ros
def test_body_frames_markers_and_bad_input(robot):
    bridge, publisher, probe, runner = robot
    assert probe.wait(lambda: probe.markers)
    assert {m.ns for m in probe.markers[0].markers} == {"ball", "box"}
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = "odom", "base_link"
    odom.header.stamp.sec = 1
    odom.pose.pose.position.x, odom.pose.pose.orientation.w = 0.25, 1.0
    probe.odom.publish(odom)
    twin = PoseStamped()
    twin.header.frame_id = "world"
    twin.header.stamp.sec = 2
    twin.pose.position.y, twin.pose.orientation.z = 1.0, 1.0
    probe.twin.publish(twin)
    assert probe.wait(lambda: 10**9 in probe.tf and 2 * 10**9 in probe.tf)
    assert probe.tf[10**9][0] == Transform("odom", "base_link", (0.25, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
    assert probe.tf[2 * 10**9][0].child == "twin/base_link"
    ball = PoseStamped()
    ball.pose.position.x = 0.5
    probe.ball.publish(ball)
    assert probe.wait(lambda: len(probe.markers) > 1)
    assert probe.markers[-1].markers[0].pose.position.x == 0.5
    bad = PoseStamped()
    bad.header.stamp.sec = 3
    bad.pose.orientation.w = 0.0  # a zero quaternion
    probe.twin.publish(bad)
    probe.commands.publish(JointState())  # the bridge refuses it: nothing reaches /tf
    assert wait_for(lambda: publisher.rejected == 1, 10)
    assert 3 * 10**9 not in probe.tf


@pytest.mark.ros
@pytest.mark.slow
def test_with_up_sim_running_tf_composes_to_the_forward_kinematics(ros_context, tmp_path):
    """``morphoarms up --sim`` as processes (the simulator on a pty, the bridge, the gait
    and tf_publisher_node): 20 random goals go through the wire and each /joint_states
    that comes back, with its /tf and /tf_static, puts the tips where kinematics.py does
    (the gait's idle stance goals interleave; every pose that arrives must compose)."""
    from up_helpers import Output, free_ports_config, start_up

    proc = start_up("--sim", "--profile", "ticks",
                    env={"MORPHOARMS_CONFIG_DIR": str(free_ports_config(tmp_path))}, cwd=tmp_path)
    out = Output(proc)
    probe = Probe(ros_context)
    try:
        with spinning(ros_context, probe.node):
            assert out.wait_for(r"\[up *\] running: "), out.text()
            assert probe.wait(lambda: any(t.child == "front_tip" for t in probe.tf_static), 60), \
                out.text()
            static = {t.child: t for t in probe.tf_static}
            rng = random.Random(20)
            checked = []
            for index in range(20):
                goal = random_pose(rng)
                with probe.lock:
                    seen = len(probe.states)
                probe.commands.publish(JointState(name=list(goal), position=list(goal.values())))

                def fresh():
                    return next((s for s in probe.states[seen:]
                                 if len(s.name) == 16 and _stamp(s.header) in probe.tf
                                 and (not checked or list(s.position) != checked[-1])), None)
                assert probe.wait(lambda: fresh() is not None, 60), (index, out.text()[-2000:])
                with probe.lock:
                    state = fresh()
                    moving = list(probe.tf[_stamp(state.header)])
                transforms = dict(static)
                transforms.update({t.child: t for t in moving})
                assert tips_error(transforms, dict(zip(state.name, state.position))) < 1e-6, index
                checked.append(list(state.position))
            assert len(checked) == 20
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
