"""The pure gesture core on synthetic trajectories (no ROS)."""
from __future__ import annotations

import math
import sys

import pytest
import yaml

from morphoarms_ros.config import ConfigError, load_node_params
from morphoarms_ros.gestures import (DIRECTIONS, GESTURE_PARAMETERS, Bindings, GestureConfig,
                                     GestureRecognizer, default_params, direction_vector,
                                     load_gesture_config, replay)
from morphoarms_ros.hand_scripts import (DEFAULT_NEUTRAL, Motion, ScriptedGesture,
                                         gesture_trajectory)
from morphoarms_ros.vocabulary import COMMANDS, Mode

RATE = 100.0
DT = 1.0 / RATE
L, M, T = Mode.LOCOMOTION, Mode.MANIPULATION, Mode.TRANSITION


def config(**overrides) -> GestureConfig:
    return GestureConfig(**{"neutral_left": (0.0, 0.0, 0.0), "neutral_right": (0.0, 0.0, 0.0),
                            **overrides})


class Driver:
    """Feeds one hand at RATE on a running clock and collects what fires."""

    def __init__(self, recognizer: GestureRecognizer, hand: str = "right", mode: Mode = L):
        self.recognizer, self.hand, self.mode, self.t = recognizer, hand, mode, 0.0
        self.fired = []

    def hold(self, position, seconds: float, hand: str | None = None):
        for _ in range(int(round(seconds * RATE))):
            self.t += DT
            self.recognizer.tick(self.t)
            self.fired += self.recognizer.update(hand or self.hand, self.t, position, self.mode)
        return self

    def excursion(self, vector, reach=0.25, hold=0.4):
        self.hold((0.0, 0.0, 0.0), 0.1)
        self.hold(tuple(reach * v for v in vector), hold)
        return self.hold((0.0, 0.0, 0.0), 0.3)

    def commands(self):
        return [g.command for g in self.fired]


def physical(direction: str, mirror: bool = True):
    """Where the hand must go (before mirroring) to produce ``direction``."""
    x, y, z = direction_vector(direction)
    return (x, -y if mirror else y, z)


# ------------------------------------------------------------------ every binding

EXPECTED = {
    (L, "right"): {"+x": "step_forward", "-x": "step_backward", "+y": "step_left", "-y": "step_right"},
    (L, "left"): {"+y": "rotate_left", "-y": "rotate_right", "-x": "cancel_rotation", "+z": "switch_mode"},
    (M, "right"): {"+x": "arm_forward", "-x": "arm_backward", "+y": "arm_left", "-y": "arm_right",
                   "+z": "arm_up", "-z": "arm_down"},
    (M, "left"): {"+y": "gripper_open", "-y": "gripper_close", "+z": "switch_mode"},
}


def test_default_bindings_file_is_the_issue_table_and_transition_binds_nothing():
    bindings = Bindings.load()
    for (mode, hand), table in EXPECTED.items():
        assert dict(bindings.table[(mode, hand)]) == table
    for hand in ("left", "right"):
        for direction in DIRECTIONS:
            assert bindings.command(T, hand, direction) is None


@pytest.mark.parametrize("mode,hand,direction", [
    (mode, hand, direction) for (mode, hand) in EXPECTED for direction in DIRECTIONS])
def test_every_direction_fires_its_binding_exactly_once_per_excursion(mode, hand, direction):
    driver = Driver(GestureRecognizer(config()), hand, mode)
    driver.hold((0, 0, 0), 0.2)
    for _ in range(3):
        driver.excursion(physical(direction), hold=0.45)
    expected = EXPECTED[(mode, hand)].get(direction)
    assert driver.commands() == ([expected] * 3 if expected else [])
    for gesture in driver.fired:
        assert gesture.hand == hand and gesture.mode == mode
        axis = "xyz".index(direction[1])
        assert gesture.displacement[axis] == pytest.approx(0.25 * direction_vector(direction)[axis])


def test_arm_commands_repeat_while_held_and_others_do_not():
    driver = Driver(GestureRecognizer(config()), "right", M)
    driver.hold((0, 0, 0), 0.2)
    driver.hold((0.25, 0, 0), 1.3)  # fires at 0.15 s, repeats at 0.65 s and 1.15 s
    assert driver.commands() == ["arm_forward"] * 3
    assert [g.repeat for g in driver.fired] == [False, True, True]
    step = Driver(GestureRecognizer(config()), "right", L)
    step.hold((0, 0, 0), 0.2).hold((0.25, 0, 0), 1.3)
    assert step.commands() == ["step_forward"]
    no_repeat = Driver(GestureRecognizer(config(arm_repeat_period=0.0)), "right", M)
    no_repeat.hold((0, 0, 0), 0.2).hold((0.25, 0, 0), 1.3)
    assert no_repeat.commands() == ["arm_forward"]


def test_below_threshold_nothing_fires():
    driver = Driver(GestureRecognizer(config()))
    for direction in DIRECTIONS:
        driver.excursion(physical(direction), reach=0.149, hold=1.0)
    assert driver.fired == []


def test_hold_time_is_required():
    driver = Driver(GestureRecognizer(config()))
    driver.hold((0.25, 0, 0), 0.10).hold((0, 0, 0), 0.2)  # out for less than hold_time
    assert driver.fired == []
    driver.hold((0.25, 0, 0), 0.16)
    assert driver.commands() == ["step_forward"]


def test_jitter_around_the_threshold_does_not_double_fire():
    driver = Driver(GestureRecognizer(config()))
    driver.hold((0.25, 0, 0), 0.3)
    assert driver.fired == []  # starting out, before ever being at neutral: not armed
    driver.hold((0, 0, 0), 0.1).hold((0.25, 0, 0), 0.3)
    # Wobbling across the threshold but never back within release (0.075 m) of neutral.
    for i in range(200):
        driver.hold((0.15 + 0.02 * math.sin(i), 0.0, 0.0), DT)
    driver.hold((0.10, 0, 0), 0.3).hold((0.2, 0, 0), 0.5)
    assert driver.commands() == ["step_forward"]
    driver.hold((0.05, 0, 0), 0.05).hold((0.2, 0, 0), 0.5)  # re-armed at 0.05 m
    assert driver.commands() == ["step_forward", "step_forward"]


@pytest.mark.parametrize("position,expected", [
    ((0.25, 0.10, 0.0), ["step_forward"]),        # x is 2.5 times y: dominant
    ((0.25, 0.125, 0.0), ["step_forward"]),       # exactly the ratio
    ((0.25, 0.13, 0.0), []),                      # not clearly dominant
    ((0.20, 0.20, 0.0), []),                      # a true diagonal
    ((0.10, -0.25, 0.0), ["step_left"]),          # y dominant; mirrored -y is +y
    ((0.20, 0.0, 0.15), []),                      # x not twice z
])
def test_diagonal_reach_resolves_by_dominance_or_fires_nothing(position, expected):
    driver = Driver(GestureRecognizer(config()))
    driver.hold((0, 0, 0), 0.1).hold(position, 0.4)
    assert driver.commands() == expected


def test_mirror_flips_y():
    mirrored = Driver(GestureRecognizer(config()))
    mirrored.excursion((0, 1, 0))
    plain = Driver(GestureRecognizer(config(mirror=False)))
    plain.excursion((0, 1, 0))
    assert mirrored.commands() == ["step_right"]
    assert plain.commands() == ["step_left"]
    assert mirrored.fired[0].displacement[1] == pytest.approx(-0.25)


@pytest.mark.parametrize("bad", [None, (math.nan, 0, 0), (math.inf, 0, 0), (0, -math.inf, 0),
                                 ("a", 0, 0), (1, 2)])
def test_invalid_samples_never_fire_and_restart_the_hold(bad):
    recognizer = GestureRecognizer(config())
    driver = Driver(recognizer)
    driver.hold((0, 0, 0), 0.1)
    # Out beyond the threshold but every other sample invalid: never 0.15 s of valid data.
    for _ in range(50):
        driver.hold((0.25, 0, 0), DT)
        driver.hold(bad, DT)
    assert driver.fired == []
    assert recognizer.counters("right").invalid_samples == 50
    driver.hold(bad, 1.0)
    assert driver.fired == []


def test_zero_pose_is_a_plain_position_for_the_core_and_occlusion_is_the_relays_job():
    # The relay drops Vicon's zero pose + zero quaternion; the core sees positions only,
    # so an explicit origin is just the neutral here.
    driver = Driver(GestureRecognizer(config()))
    driver.hold((0.0, 0.0, 0.0), 1.0)
    assert driver.fired == []


def test_lost_hand_disarms_and_must_return_to_neutral():
    recognizer = GestureRecognizer(config())
    driver = Driver(recognizer)
    driver.hold((0, 0, 0), 0.2)
    driver.hold(None, 0.6)  # occluded for longer than lost_timeout
    assert recognizer.hand_state("right", driver.t).lost
    assert not recognizer.hand_state("right", driver.t).armed
    driver.hold((0.25, 0, 0), 0.5)  # reappears already out: not armed, nothing fires
    assert driver.fired == []
    driver.hold((0, 0, 0), 0.1).hold((0.25, 0, 0), 0.3)
    assert driver.commands() == ["step_forward"]


def test_silent_hand_goes_lost_on_tick_and_a_gap_in_samples_is_a_loss():
    recognizer = GestureRecognizer(config())
    recognizer.update("right", 0.0, (0, 0, 0), L)
    assert recognizer.tick(0.4) == []
    assert recognizer.tick(0.6) == ["right"]
    assert recognizer.tick(0.7) == []  # reported once
    # A forward time jump between samples (no tick in between) is a loss as well.
    other = GestureRecognizer(config())
    other.update("right", 0.0, (0, 0, 0), L)
    other.update("right", 0.1, (0.25, 0, 0), L)
    fired = other.update("right", 5.0, (0.25, 0, 0), L) + other.update("right", 5.2, (0.25, 0, 0), L)
    assert fired == []
    assert other.counters("right").losses == 1


def test_time_going_backwards_is_rejected_and_a_clock_reset_restarts():
    recognizer = GestureRecognizer(config())
    driver = Driver(recognizer)
    driver.hold((0, 0, 0), 0.2).hold((0.25, 0, 0), 0.1)
    # A sample slightly in the past is rejected (no hold progress from it).
    assert recognizer.update("right", driver.t - 0.05, (0.25, 0, 0), L) == []
    assert recognizer.counters("right").out_of_order == 1
    driver.hold((0.25, 0, 0), 0.1)
    assert driver.commands() == ["step_forward"]
    # The clock jumps back 100 s (a replay restarting): a loss, then normal behaviour.
    driver.t -= 100.0
    driver.hold((0.25, 0, 0), 0.5)
    assert driver.commands() == ["step_forward"]
    assert recognizer.counters("right").clock_resets == 1
    driver.hold((0, 0, 0), 0.1).hold((0.25, 0, 0), 0.3)
    assert driver.commands() == ["step_forward", "step_forward"]
    assert recognizer.update("right", math.nan, (0, 0, 0), L) == []


def test_mode_change_switches_bindings_and_transition_fires_nothing():
    recognizer = GestureRecognizer(config())
    driver = Driver(recognizer, "left", L)
    driver.excursion((0, 0, 1))
    driver.mode = T
    driver.excursion((0, 0, 1)).excursion((0, -1, 0))
    driver.mode = M
    driver.excursion((0, 0, 1)).excursion((0, -1, 0))
    assert driver.commands() == ["switch_mode", "switch_mode", "gripper_open"]
    assert [g.mode for g in driver.fired] == [L, M, M]


def test_hands_are_independent():
    recognizer = GestureRecognizer(config())
    fired = []
    t = 0.0
    recognizer.update("right", t, (0, 0, 0), L)
    recognizer.update("left", t, (0, 0, 0), L)
    for _ in range(40):
        t += DT
        fired += recognizer.update("right", t, (0.25, 0, 0), L)
        fired += recognizer.update("left", t, (0, 0, 0.25), L)
    assert sorted((g.hand, g.command) for g in fired) == [("left", "switch_mode"),
                                                           ("right", "step_forward")]


def test_automatic_calibration_uses_the_first_second_of_steady_samples():
    recognizer = GestureRecognizer(GestureConfig())
    driver = Driver(recognizer)
    driver.hold((0.5, 0.1, 1.0), 0.5).hold((0.9, 0.1, 1.0), 0.3)  # moved: window restarts
    assert not recognizer.hand_state("right", driver.t).calibrated
    driver.hold((0.9, 0.1, 1.0), 0.75)
    state = recognizer.hand_state("right", driver.t)
    assert state.calibrated and state.armed
    assert state.neutral == pytest.approx((0.9, 0.1, 1.0))
    assert driver.fired == []
    driver.hold((1.15, 0.1, 1.0), 0.3)
    assert driver.commands() == ["step_forward"]


def test_calibrate_service_semantics():
    recognizer = GestureRecognizer(config())
    with pytest.raises(ValueError, match="no recent valid sample"):
        recognizer.calibrate("left", 0.0)
    recognizer.update("left", 0.0, (0.3, 0.2, 1.0), L)
    assert recognizer.calibrate("left", 0.1) == (0.3, 0.2, 1.0)
    with pytest.raises(ValueError, match="no recent valid sample"):
        recognizer.calibrate_hands(["left", "right"], 0.1)
    assert recognizer.hand_state("right", 0.1).neutral == (0.0, 0.0, 0.0)  # untouched
    with pytest.raises(ValueError):
        recognizer.calibrate("right", 0.1, (math.nan, 0, 0))
    assert recognizer.calibrate_hands(["left", "right"], 0.1, (1, 2, 3)) == {
        "left": (1.0, 2.0, 3.0), "right": (1.0, 2.0, 3.0)}
    with pytest.raises(ValueError):
        recognizer.calibrate("both", 0.1)


def test_hand_state_reports_armed_firing_candidate_and_displacement():
    recognizer = GestureRecognizer(config())
    recognizer.update("right", 0.00, (0, 0, 0), L)
    state = recognizer.hand_state("right", 0.0)
    assert (state.calibrated, state.armed, state.firing, state.lost) == (True, True, False, False)
    recognizer.update("right", 0.05, (0.2, -0.01, 0), L)
    state = recognizer.hand_state("right", 0.05)
    assert state.firing and state.armed and state.candidate == "step_forward"
    assert state.displacement == pytest.approx((0.2, 0.01, 0.0))
    recognizer.update("right", 0.25, (0.2, 0, 0), L)
    state = recognizer.hand_state("right", 0.25)
    assert state.firing and not state.armed
    assert recognizer.hand_state("left", 0.25).lost


def test_reconfigure_lowers_the_threshold_at_run_time():
    recognizer = GestureRecognizer(config())
    driver = Driver(recognizer)
    driver.excursion((1, 0, 0), reach=0.10)
    assert driver.fired == []
    recognizer.reconfigure(GestureConfig.from_params({"threshold": 0.08}, base=recognizer.config))
    assert recognizer.config.threshold == 0.08
    assert recognizer.hand_state("right", driver.t).neutral == (0.0, 0.0, 0.0)
    driver.excursion((1, 0, 0), reach=0.10)
    assert driver.commands() == ["step_forward"]


# ---------------------------------------------------------------- config and bindings

def test_gestures_yaml_keys_are_the_declared_parameters_with_the_core_defaults():
    params = load_node_params("gestures.yaml", "gesture_node")
    defaults = default_params()
    assert set(params) == set(defaults) == {p.name for p in GESTURE_PARAMETERS}
    assert params == defaults
    assert load_gesture_config() == GestureConfig()


@pytest.mark.parametrize("params,match", [
    ({"threshold": 0.0}, "threshold"), ({"threshold": math.nan}, "threshold"),
    ({"hold_time": -1.0}, "hold_time"), ({"mirror": "yes"}, "mirror"),
    ({"neutral.from_config": True, "neutral.left": [0.0, 0.0]}, "neutral.left"),
    ({"threshold": "0.2"}, "threshold"),
])
def test_bad_parameters_raise_clear_errors(params, match):
    with pytest.raises(ValueError, match=match):
        GestureConfig.from_params(params)


def test_neutral_from_config():
    cfg = GestureConfig.from_params({"neutral.from_config": True, "neutral.left": [1, 2, 3],
                                     "neutral.right": [4.0, 5.0, 6.0]})
    assert cfg.neutral("left") == (1.0, 2.0, 3.0) and cfg.neutral("right") == (4.0, 5.0, 6.0)
    assert GestureRecognizer(cfg).hand_state("left", 0.0).calibrated


@pytest.mark.parametrize("document,match", [
    ({"flying": {}}, "unknown mode"),
    ({"locomotion": {"middle": {}}}, "unknown hand"),
    ({"locomotion": {"right": {"+w": "step_forward"}}}, "unknown direction"),
    ({"locomotion": {"right": {"+x": "jump"}}}, "unknown command"),
    ({"locomotion": {"right": {"+x": "step_forward", "-x": "step_forward"}}}, "two directions"),
    (["not", "a", "mapping"], "mapping"),
])
def test_bad_bindings_are_refused_with_the_entry_named(document, match):
    with pytest.raises(ConfigError, match=match):
        Bindings.from_mapping(document)


def test_bindings_are_overridable_from_a_file(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(yaml.safe_dump({"locomotion": {"right": {"+z": "step_forward"}}}))
    cfg = GestureConfig.from_params({"bindings_file": str(path), "neutral.from_config": True})
    driver = Driver(GestureRecognizer(cfg))
    driver.excursion((1, 0, 0)).excursion((0, 0, 1))
    assert driver.commands() == ["step_forward"]
    with pytest.raises(ConfigError, match="cannot read"):
        GestureConfig.from_params({"bindings_file": str(tmp_path / "missing.yaml")})


def test_core_does_not_import_rclpy():
    import subprocess

    code = ("import sys, morphoarms_ros.gestures, morphoarms_ros.mocap, "
            "morphoarms_ros.hand_scripts; sys.exit('rclpy' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


# ------------------------------------------------------------------- hand scripts

def test_scripted_trajectory_fires_exactly_the_scripted_commands():
    plan = [ScriptedGesture(1.5, "right", "step_forward"), ScriptedGesture(2.5, "left", "rotate_left"),
            ScriptedGesture(3.5, "right", "step_right"), ScriptedGesture(4.5, "left", "switch_mode"),
            ScriptedGesture(6.0, "right", "arm_up", M), ScriptedGesture(7.0, "left", "gripper_close")]
    frames = gesture_trajectory(plan, rate=RATE, noise=0.004, seed=3)
    modes = lambda t: L if t < 5.5 else M  # noqa: E731
    samples = [(f.t, hand, f.position(hand), modes(f.t)) for f in frames for hand in ("left", "right")]
    fired = replay(GestureRecognizer(GestureConfig()), samples)
    assert [(g.hand, g.command) for g in fired] == [(p.hand, p.command) for p in plan]
    for gesture, intended in zip(fired, plan):
        assert intended.t + 0.1 < gesture.t < intended.t + Motion().duration


def test_scripted_dropouts_and_bad_plans():
    frames = gesture_trajectory([(1.5, "right", "step_forward")], dropouts=[(1.6, 1.9, "right")])
    assert all(f.right is None for f in frames if 1.6 <= f.t < 1.9)
    assert frames[0].left == DEFAULT_NEUTRAL["left"]
    with pytest.raises(ValueError, match="not bound"):
        gesture_trajectory([(1.0, "left", "step_forward")])
    with pytest.raises(ValueError, match="overlaps"):
        gesture_trajectory([(1.0, "right", "step_forward"), (1.2, "right", "step_left")])
    assert set(COMMANDS) == {c for table in EXPECTED.values() for c in table.values()}


# ------------------------------------------------------------------ properties

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

coordinate = st.one_of(st.floats(-0.4, 0.4), st.just(math.nan), st.just(math.inf))
sample = st.tuples(st.floats(0.0, 0.2),  # time step, s (0.2 > hold_time; some > lost_timeout via sums)
                   st.sampled_from(["left", "right"]),
                   st.one_of(st.none(), st.tuples(coordinate, coordinate, coordinate)),
                   st.sampled_from([L, M, T]))


@settings(max_examples=150, deadline=None)
@given(st.lists(sample, max_size=300))
def test_any_input_fires_only_past_threshold_and_once_per_return_to_neutral(samples):
    cfg = config()
    recognizer = GestureRecognizer(cfg)
    t = 0.0
    near_neutral_since_fire = {"left": True, "right": True}
    for step, hand, position, mode in samples:
        t += step
        recognizer.tick(t)
        fired = recognizer.update(hand, t, position, mode)
        valid = position is not None and all(math.isfinite(v) for v in position)
        if valid and math.dist(position, (0, 0, 0)) <= cfg.release:
            near_neutral_since_fire[hand] = True
        assert len(fired) <= 1
        for gesture in fired:
            assert valid and mode != T
            assert max(abs(v) for v in gesture.displacement) > cfg.threshold
            assert cfg.bindings.command(mode, hand, _direction(gesture.displacement)) == gesture.command
            if not gesture.repeat:
                assert near_neutral_since_fire[hand], "fired twice without returning to neutral"
                near_neutral_since_fire[hand] = False
            else:
                assert gesture.command.startswith("arm_")


def _direction(d):
    axis = max(range(3), key=lambda i: abs(d[i]))
    return ("+" if d[axis] > 0 else "-") + "xyz"[axis]
