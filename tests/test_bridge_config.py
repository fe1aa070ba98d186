"""config/bridge.yaml holds exactly the node's declared parameters, at their defaults."""
from __future__ import annotations

import pytest

from firmware_bridge.joints import DEFAULT_LIMITS
from firmware_bridge.link import PARAMETERS, BridgeConfig, default_params
from firmware_bridge.params import SERVO_SPEED_PARAMS
from morphoarms_ros.config import load_node_params


def test_yaml_keys_are_declared_and_values_are_the_defaults():
    params = load_node_params("bridge.yaml", "serial_bridge_node")
    shared_names = {spec.name for spec in SERVO_SPEED_PARAMS}  # robot.yaml, with the gait's
    defaults = {k: v for k, v in default_params().items() if k not in shared_names}
    robot = {k for k in params if k.startswith("joint_limits.")}
    own = {k: v for k, v in params.items() if k not in robot}
    assert set(own) == set(defaults)
    for name, value in own.items():
        assert value == defaults[name], name
    shared = load_node_params("robot.yaml", "serial_bridge_node")
    for name in shared_names:
        assert shared[name] == default_params()[name], name
    for kind, (lo, hi) in DEFAULT_LIMITS.items():
        assert shared[f"joint_limits.{kind}"] == pytest.approx([lo, hi])


def test_the_node_declares_every_config_key_with_the_same_default():
    from morphoarms_ros.nodes import serial_bridge_node as node_module
    declared = {spec.name: spec.default for spec in node_module.PARAMETER_SPECS}
    params = load_node_params("bridge.yaml", "serial_bridge_node")
    params.update(load_node_params("robot.yaml", "serial_bridge_node"))
    assert set(params) == set(declared)
    for name, value in params.items():
        assert value == pytest.approx(declared[name]) if name.startswith("joint_limits.") \
            else value == declared[name], name


def test_numeric_parameters_have_ranges():
    for spec in PARAMETERS:
        assert spec.description
        if isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool):
            assert spec.range is not None, spec.name
            assert spec.range[0] <= spec.default <= spec.range[1], spec.name


def test_the_node_declares_every_parameter_read_only():
    from morphoarms_ros.nodes import serial_bridge_node as node_module
    assert all(spec.read_only for spec in node_module.PARAMETER_SPECS)


def test_bad_values_are_named():
    with pytest.raises(ValueError, match="profile"):
        BridgeConfig.from_params({"profile": "rs485"})
    with pytest.raises(ValueError, match="write_rate"):
        BridgeConfig.from_params({"write_rate": 0.0})
    with pytest.raises(ValueError, match="slot"):
        BridgeConfig.from_params({"morphogear.slots.front": 1})
    with pytest.raises(ValueError, match="watchdog_hold"):
        BridgeConfig.from_params({"ticks.watchdog_hold": 3.0})


def test_config_reads_the_shared_limits():
    params = load_node_params("robot.yaml", "serial_bridge_node")
    params["joint_limits.upper_arm"] = [-1.5708, 0.5236]  # the authors' code's variant
    config = BridgeConfig.from_params(params)
    assert config.limits["front_upper_arm"] == (-1.5708, 0.5236)


def test_bridge_modules_do_not_import_rclpy():
    import subprocess
    import sys

    code = ("import sys, firmware_bridge.link, firmware_bridge.stm32_sim, firmware_bridge.transport, "
            "morphoarms_ros.commands.frames, morphoarms_ros.commands.stm32_sim; "
            "assert 'rclpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
