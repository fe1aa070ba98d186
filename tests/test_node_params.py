"""A wrong ROS parameter at start is one line naming the node, the parameter and its range,
and a non-zero exit, for every node (morphoarms_ros/ros_params.py, ParamSpec.check)."""
from __future__ import annotations

import math
import subprocess

import pytest
import rclpy
from rclpy.parameter import Parameter

from firmware_bridge.params import ParameterError, ParamSpec
from helpers import console_script
from morphoarms_ros.nodes import gait_node, gesture_node, mocap_relay_node, serial_bridge_node
from morphoarms_ros.ros_params import declare_parameters

TABLES = {
    "gait_node": gait_node.PARAMETERS,
    "gesture_node": gesture_node.PARAMETERS,
    "mocap_relay_node": mocap_relay_node.RELAY_PARAMETERS,
    "serial_bridge_node": serial_bridge_node.PARAMETER_SPECS,
}


def refused(spec: ParamSpec, value) -> str:
    with pytest.raises(ParameterError) as caught:
        spec.check(value)
    message = str(caught.value)
    assert message.startswith(f"parameter {spec.name}: ") and "\n" not in message
    return message


@pytest.mark.parametrize("node", TABLES)
def test_every_default_passes_its_own_check(node):
    for spec in TABLES[node]:
        assert spec.check(spec.default) == spec.default, spec.name


@pytest.mark.parametrize("node", TABLES)
def test_every_range_and_type_is_enforced(node):
    """Each numeric parameter of each node: below, above, not finite, wrong type."""
    checked = 0
    for spec in TABLES[node]:
        example = spec.default[0] if isinstance(spec.default, list) and spec.default else spec.default
        wrap = ((lambda v: [v, *spec.default[1:]]) if isinstance(spec.default, list)
                else (lambda v: v))
        if isinstance(example, bool) or not isinstance(example, (int, float)):
            continue
        assert "must" in refused(spec, wrap("abc")) and "must" in refused(spec, wrap(True))
        if spec.range is None:
            continue
        lo, hi = spec.range
        interval = refused(spec, wrap(lo - 1)).split("outside its range ")[1]
        assert interval.startswith("[") and interval.endswith("]")
        assert "outside its range" in refused(spec, wrap(hi + 1))
        if isinstance(example, float):
            assert "finite" in refused(spec, wrap(math.nan))
        else:
            assert "integer" in refused(spec, wrap(float(lo)))
        checked += 1
    assert checked >= 3  # every node has ranged numbers


def test_issue_examples():
    bridge = {s.name: s for s in serial_bridge_node.PARAMETER_SPECS}
    relay = {s.name: s for s in mocap_relay_node.RELAY_PARAMETERS}
    gait = {s.name: s for s in gait_node.PARAMETERS}
    assert refused(bridge["baud"], -1) == "parameter baud: -1 is outside its range [1200, 4000000]"
    assert refused(gait["time_scale"], 0.0) == "parameter time_scale: 0.0 is outside its range [0.1, 10]"
    assert refused(relay["port"], 70000) == "parameter port: 70000 is outside its range [0, 65535]"
    assert gait["time_scale"].check(2) == 2.0 and isinstance(gait["time_scale"].check(2), float)


def test_strings_and_choices():
    spec = ParamSpec("profile", "ticks", "wire profile", choices=("morphogear", "ticks"))
    assert spec.check("tick") == "tick"  # choices are the core's to check and explain
    assert "must be a string" in refused(spec, 3)
    # rcl reads an unquoted y / on / yes as a boolean: say so.
    assert "quote the word" in refused(ParamSpec("frame_id", "operator", "frame"), True)
    assert "must hold only strings" in refused(ParamSpec("names", ["x", "y"], "names"), ["x", True])
    assert "must be a list of numbers" in refused(ParamSpec("limits", [0.0, 1.0], "limits"), 0.5)
    assert "must be a list of 2 numbers" in refused(ParamSpec("limits", [0.0, 1.0], "l"), [0.0])


def test_a_change_at_run_time_meets_the_same_check(ros_context):
    from rclpy.parameter import Parameter as P

    node = gait_node.GaitNode(context=ros_context)
    try:
        result = node.set_parameters([P("gait.type", value="nosuch")])[0]
        assert not result.successful
        assert result.reason == "gait.type must be one of paper, balanced, trajectory, got 'nosuch'"
        assert node.set_parameters([P("time_scale", value=2.0)])[0].successful
        # what needs a restart is declared read-only: rclpy says so, for the same value too
        for name in ("joint_limits.forearm", "control_rate"):
            assert node.describe_parameter(name).read_only
            result = node.set_parameters([P(name, value=node.get_parameter(name).value)])[0]
            assert not result.successful and "read-only" in result.reason
    finally:
        node.destroy_node()


@pytest.mark.parametrize("node, override, expected", [
    ("serial_bridge_node", Parameter("baud", value=-1), "baud: -1 is outside its range"),
    ("gait_node", Parameter("time_scale", value="fast"), "time_scale: 'fast' must be a number"),
    ("gesture_node", Parameter("threshold", value=[0.1]), "threshold: [0.1] must be a number"),
])
def test_declare_parameters_names_the_node(ros_context, node, override, expected):
    probe = rclpy.create_node(node, context=ros_context, parameter_overrides=[override])
    try:
        with pytest.raises(ParameterError) as caught:
            declare_parameters(probe, TABLES[node])
        assert str(caught.value).startswith(f"{node}: parameter ") and expected in str(caught.value)
    finally:
        probe.destroy_node()


def test_declare_parameters_takes_an_integer_for_a_float_and_warns_of_unknown_names(ros_context):
    probe = rclpy.create_node("gait_node", context=ros_context, parameter_overrides=[
        Parameter("time_scale", value=2), Parameter("time_scael", value=2.0)])
    try:
        values = declare_parameters(probe, TABLES["gait_node"])
        assert values["time_scale"] == 2.0 and isinstance(values["time_scale"], float)
        assert probe.get_parameter("time_scale").value == 2.0
        assert not probe.has_parameter("time_scael")
    finally:
        probe.destroy_node()


@pytest.mark.parametrize("node, args, expected", [
    ("serial_bridge_node", ["-p", "baud:=-1"],
     "error: serial_bridge_node: parameter baud: -1 is outside its range [1200, 4000000]"),
    ("gait_node", ["-p", "time_scale:=0.0"],
     "error: gait_node: parameter time_scale: 0.0 is outside its range [0.1, 10]"),
    ("mocap_relay_node", ["-p", "port:=70000"],
     "error: mocap_relay_node: parameter port: 70000 is outside its range [0, 65535]"),
    ("gesture_node", ["-p", "hold_time:=abc"],
     "error: gesture_node: parameter hold_time: 'abc' must be a number in [0, 5]"),
    ("gesture_node", ["--params-file", "/nonexistent/params.yaml"],
     "error: cannot start: failed to initialize rcl: Couldn't parse params file"),
    ("gait_node", ["-p", "use_sim_time:=abc"],
     "error: Trying to set parameter 'use_sim_time' to 'abc'"),
    ("serial_bridge_node", ["--bogus"], "error: cannot start: unknown ROS arguments ['--bogus']"),
    ("tf_publisher_node", ["-p", "scene:=moon"],
     "error: tf_publisher_node: scene 'moon' is not one of paper_task, none"),
    ("tf_publisher_node", ["-p", "robot_description:=<robot"],
     "error: the URDF is not valid XML"),
])
def test_a_node_started_with_a_wrong_parameter_says_one_line(node, args, expected):
    result = subprocess.run([console_script(node), "--ros-args", *args], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 1
    assert "Traceback" not in result.stderr + result.stdout
    errors = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and errors[0].startswith(expected), result.stderr
