"""The shipped viewer layouts name what the suite publishes: config/foxglove/morphoarms.json
(Foxglove's layout format) and config/rviz/morphoarms.rviz (RViz 2's YAML)."""
from __future__ import annotations

import json
import re

import yaml

from firmware_bridge.joints import JOINT_NAMES
from morphoarms_ros import topics
from morphoarms_ros.config import config_dir
from morphoarms_ros.description import SCENES
from morphoarms_ros.description.tf_tree import TfTree, default_urdf, scene_origin

PUBLISHED = set(topics.SESSION_TOPICS) | {topics.TWIN_BODY_POSE, topics.TWIN_BALL_POSE,
                                          topics.TWIN_JOINT_TORQUES, topics.BODY_ODOM}


def frames() -> set[str]:
    tree = TfTree(default_urdf())
    origin = scene_origin(SCENES["paper_task"], "world", "odom")
    return set(tree.links) | {origin.parent, origin.child, "twin/base_link"}


def _leaves(node):
    if isinstance(node, str):
        yield node
    else:
        yield from _leaves(node["first"])
        yield from _leaves(node["second"])


def test_the_foxglove_layout_shows_the_robot_joints_gestures_and_gait():
    layout = json.loads((config_dir() / "foxglove/morphoarms.json").read_text())
    panels = layout["configById"]
    assert sorted(_leaves(layout["layout"])) == sorted(panels)
    three_d = panels["3D!robot"]
    assert three_d["topics"]["/robot_description"]["visible"] and three_d["followTf"] in frames()
    assert three_d["topics"]["/scene_markers"]["visible"]
    assert set(three_d["topics"]) <= PUBLISHED
    plotted = []
    for panel_id, panel in panels.items():
        if panel_id.startswith("Plot!"):
            for path in panel["paths"]:
                match = re.fullmatch(r"/joint_states\.(position|velocity|effort)\[(\d+)\]", path["value"])
                assert match, path
                assert path["label"] == JOINT_NAMES[int(match[2])]  # the bridge's name order
                plotted.append(path["label"])
        elif panel_id.startswith("RawMessages!"):
            assert panel["topicPath"] in PUBLISHED
        elif panel_id.startswith("StateTransitions!"):
            assert all(p["value"].split(".")[0] in PUBLISHED for p in panel["paths"])
    assert set(plotted) == set(JOINT_NAMES)
    assert {p["topicPath"] for i, p in panels.items() if i.startswith("RawMessages!")} == {
        topics.GESTURE_COMMANDS, topics.GAIT_STATUS}


def test_the_rviz_config_shows_the_robot_the_scene_and_the_frames():
    config = yaml.safe_load((config_dir() / "rviz/morphoarms.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] in frames()
    displays = {d["Class"]: d for d in manager["Displays"]}
    model = displays["rviz_default_plugins/RobotModel"]
    assert model["Description Source"] == "Topic"
    assert model["Description Topic"]["Value"] == topics.ROBOT_DESCRIPTION
    assert model["Description Topic"]["Durability Policy"] == "Transient Local"  # latched
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == topics.SCENE_MARKERS and set(markers["Namespaces"]) == {"ball", "box"}
    shown = {name for name in displays["rviz_default_plugins/TF"]["Frames"] if name != "All Enabled"}
    assert shown <= frames()
    for display in manager["Displays"]:
        topic = display.get("Topic", {}).get("Value")
        assert topic is None or topic in PUBLISHED
    assert manager["Views"]["Current"]["Target Frame"] in frames()
