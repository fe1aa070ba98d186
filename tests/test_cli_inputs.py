"""Every path and number a user types into ``morphoarms``: one sentence for a mistake,
never a traceback, and nothing overwritten that the command did not create."""
from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from firmware_bridge.joints import stance_pose
from firmware_bridge.stm32_sim import PtySimulator, Stm32Sim
from helpers import console_script, process
from morphoarms_ros.cli import build_parser, main
from morphoarms_ros.gait import GaitConfig


def refused(capsys, argv, code=2) -> str:
    assert main(argv) == code
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return captured.err


def argparse_refused(capsys, argv) -> str:
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


# -- output paths -------------------------------------------------------------------

def test_gait_plot_paths(tmp_path, capsys):
    assert "'.xyz' is not supported" in refused(capsys, ["gait", "step_forward", "--plot", "x.xyz"])
    assert "is a folder" in refused(capsys, ["gait", "step_forward", "--plot", str(tmp_path)])
    assert "does not exist" in refused(
        capsys, ["gait", "step_forward", "--plot", str(tmp_path / "no" / "p.png")])
    existing = tmp_path / "p.png"
    existing.write_bytes(b"mine")
    assert "--force" in refused(capsys, ["gait", "step_forward", "--plot", str(existing)])
    assert existing.read_bytes() == b"mine"
    assert main(["gait", "step_forward", "--plot", str(existing), "--force"]) == 0
    assert existing.read_bytes()[:4] == b"\x89PNG"


def test_metrics_json_is_checked_before_any_work(tmp_path, capsys):
    existing = tmp_path / "m.json"
    existing.write_text("keep")
    # The bag does not exist either: the output is refused first, so no replay runs.
    err = refused(capsys, ["metrics", str(tmp_path / "nothing"), "--json", str(existing)])
    assert "exists already" in err and "no bag" not in err and existing.read_text() == "keep"
    assert "is a folder" in refused(capsys, ["metrics", "x", "--json", str(tmp_path)])
    assert "'.txt'" in refused(capsys, ["metrics", "x", "--json", str(tmp_path / "m.txt")])


def test_record_refuses_an_existing_or_unreachable_folder(tmp_path, capsys):
    (tmp_path / "bag").mkdir()
    assert "exists already" in refused(capsys, ["record", str(tmp_path / "bag")])
    assert "does not exist" in refused(capsys, ["record", str(tmp_path / "a" / "bag")])
    assert "cannot write in /proc" in refused(capsys, ["record", "/proc/morphoarms-bag"])
    assert list(tmp_path.iterdir()) == [tmp_path / "bag"]


def test_stm32_sim_link_never_replaces_what_it_did_not_make(tmp_path, capsys):
    mine = tmp_path / "notes.txt"
    mine.write_text("precious")
    assert "not a symlink" in refused(capsys, ["stm32-sim", "--link", str(mine), "--force"])
    os.symlink("/dev/pts/9999", tmp_path / "old")
    assert "--force" in refused(capsys, ["stm32-sim", "--link", str(tmp_path / "old")])
    assert mine.read_text() == "precious" and os.readlink(tmp_path / "old") == "/dev/pts/9999"


def test_stm32_sim_force_replaces_a_stale_symlink_and_removes_its_own(tmp_path):
    link = tmp_path / "ttySIM"
    os.symlink("/dev/pts/9999", link)  # left by a simulator that was killed
    with process([console_script("morphoarms"), "stm32-sim", "--link", str(link),
                  "--force"]) as proc:
        assert proc.stdout.readline().strip() == str(link)
        assert os.readlink(link).startswith("/dev/pts/") and os.readlink(link) != "/dev/pts/9999"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    assert not os.path.lexists(link)


def test_pty_simulator_leaves_a_path_taken_while_it_was_away(tmp_path):
    link = str(tmp_path / "ttySIM")
    now = [0.0]
    runner = PtySimulator(Stm32Sim("ticks"), link=link, clock=lambda: now[0])
    try:
        runner.vanish(1.0)
        assert not os.path.lexists(link)
        with open(link, "w") as taken:
            taken.write("someone else's")
        now[0] = 2.0
        with pytest.raises(FileExistsError, match="did not make it"):
            runner.poll(0.0)
    finally:
        runner.stop()
    assert open(link).read() == "someone else's"


# -- numbers ------------------------------------------------------------------------

@pytest.mark.parametrize("argv, option", [
    (["gait", "step_forward", "--json", "--rate", "1e9"], "--rate"),
    (["gait", "step_forward", "--rate", "nan"], "--rate"),
    (["gait", "step_forward", "--rate", "0"], "--rate"),
    (["record", "x", "--duration", "inf"], "--duration"),
    (["record", "x", "--duration", "-1"], "--duration"),
    (["stm32-sim", "--drop", "1.5"], "--drop"),
    (["stm32-sim", "--speed-scale", "0"], "--speed-scale"),
    (["stm32-sim", "--vanish-every", "0"], "--vanish-every"),
    (["stm32-sim", "--delay", "1e300"], "--delay"),
    (["stm32-sim", "--seed", "-1"], "--seed"),
    (["frames", "encode", "--profile", "ticks", "--joints", "{}", "--seq", "256"], "--seq"),
    (["doctor", "--timeout", "-3"], "--timeout"),
])
def test_every_number_has_a_range(capsys, argv, option):
    line = argparse_refused(capsys, argv)
    assert f"argument {option}" in line and ("outside" in line or "not a finite" in line), line


def test_rate_within_the_range_is_honoured(capsys):
    assert main(["gait", "step_forward", "--json", "--rate", "500"]) == 0
    step = GaitConfig.from_files()["duration.step"]
    assert len(capsys.readouterr().out.splitlines()) == round(step * 500) + 1  # every 2 ms


# -- frames -------------------------------------------------------------------------

@pytest.mark.parametrize("digits", [400, 5000])
def test_frames_encode_huge_values(capsys, digits):
    goals = json.dumps(stance_pose()).replace('"front_shoulder": 0.0',
                                              f'"front_shoulder": {"9" * digits}')
    assert goals.count("9" * digits) == 1
    err = refused(capsys, ["frames", "encode", "--profile", "morphogear", "--joints", goals])
    assert err.strip() == "error: front_shoulder: the value is not a finite number of radians"


def test_frames_encode_large_but_finite_value_is_a_limit_error(capsys):
    goals = dict(stance_pose(), front_shoulder=1e300)
    err = refused(capsys, ["frames", "encode", "--profile", "ticks", "--joints", json.dumps(goals)])
    assert "front_shoulder" in err and len(err.strip().splitlines()) == 1


def test_frames_encode_nan_is_refused(capsys):
    err = refused(capsys, ["frames", "encode", "--profile", "ticks",
                           "--joints", '{"front_shoulder": NaN}'])
    assert "not a finite number" in err


@pytest.mark.parametrize("text, expected", [
    ("", "no bytes given"),
    ("   ", "no bytes given"),
    ("ffff0", "5 hex digits is an odd number"),
    ("a55a 110", "7 hex digits is an odd number"),
    ("ffzz", "'z' (character 3"),
])
def test_frames_decode_bad_hex_is_one_sentence(capsys, text, expected):
    err = refused(capsys, ["frames", "decode", "--profile", "ticks", text])
    assert expected in err and len(err.strip().splitlines()) == 1, err


def test_gait_set_with_a_broken_value(capsys):
    assert "not a YAML scalar" in refused(capsys, ["gait", "step_forward", "--set", "time_scale=["])
    assert "time_scale" in refused(capsys, ["gait", "step_forward", "--set", "time_scale=1e9"])


@pytest.mark.parametrize("action", ["encode", "decode"])
def test_frames_config_that_cannot_be_read(capsys, tmp_path, action):
    broken = tmp_path / "bridge.yaml"
    broken.write_text("serial_bridge_node: [\n")
    extra = (["--joints", json.dumps(stance_pose())] if action == "encode"
             else ["ffff0a0296009600960096009b"])
    for config, expected in ((tmp_path, "is a folder, not a regular file"), (broken, "is not valid YAML (line 2")):
        err = refused(capsys, ["frames", action, "--profile", "morphogear", "--config", str(config),
                               *extra])
        assert expected in err and len(err.strip().splitlines()) == 1, err


# -- help ---------------------------------------------------------------------------

def subcommand_parsers():
    parser = build_parser()
    found = {}

    def walk(prefix, p):
        for action in p._actions:
            if action.__class__.__name__ == "_SubParsersAction":
                for name, sub in action.choices.items():
                    found[f"{prefix} {name}".strip()] = sub
                    walk(f"{prefix} {name}", sub)

    walk("", parser)
    return found


def test_a_command_alone_has_the_parser_it_has_among_them_all():
    full = subcommand_parsers()
    for name in [n for n in full if " " not in n]:
        alone = build_parser(name)
        assert alone is not None, name
        [sub] = [a for a in alone._actions if a.__class__.__name__ == "_SubParsersAction"]
        assert list(sub.choices) == [name]
        assert sub.choices[name].format_help() == full[name].format_help(), name
    # no such command (mocap_sim is a module, the command is mocap-sim): the parser of all
    assert build_parser("bogus") is None and build_parser("mocap_sim") is None


def test_help_states_each_default_once_and_every_argument_has_help():
    parsers = subcommand_parsers()
    assert {"gait", "frames encode", "frames decode", "record", "doctor", "replay"} <= set(parsers)
    for name, sub in parsers.items():
        text = sub.format_help()
        assert "(default: None)" not in text, name
        for action in sub._actions:
            if action.help is None and not action.__class__.__name__ == "_SubParsersAction":
                pytest.fail(f"morphoarms {name}: {action.dest} has no help")
        for line in text.replace("\n                        ", " ").splitlines():
            assert line.lower().count("default") <= 1, f"morphoarms {name}: {line}"


def test_doctor_help_is_plain_text_and_encode_help_has_an_example():
    parsers = subcommand_parsers()
    assert "``" not in parsers["doctor"].format_help()
    encode = parsers["frames encode"].format_help()
    assert "morphoarms frames encode --profile morphogear --joints '{" in encode


def example_commands(text: str) -> list[list[str]]:
    """The ``morphoarms frames ...`` commands in ``text`` (continued lines joined)."""
    import shlex

    joined = text.replace("\\\n", " ")
    commands, current = [], None
    for line in joined.splitlines():
        stripped = line.strip()
        if stripped.startswith("morphoarms frames"):
            current = [stripped]
            commands.append(current)
        elif current is not None and stripped and not stripped.startswith(("```", "example")):
            current.append(stripped)
        else:
            current = None
    return [shlex.split(" ".join(parts))[1:] for parts in commands]


def test_the_frames_examples_in_help_and_readme_run(capsys):
    from morphoarms_ros.commands.frames import DECODE_EXAMPLE, ENCODE_EXAMPLE

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    examples = example_commands(ENCODE_EXAMPLE + "\n\n" + DECODE_EXAMPLE) + example_commands(readme)
    assert sum(argv[1] == "encode" for argv in examples) >= 3, examples
    for argv in examples:
        assert main(argv) == 0, argv
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("name, content", [
    ("x.mcap", b"garbage"), ("y.db3", b"garbage"),
    ("metadata.yaml", b"rosbag2_bagfile_information: [\n"),
])
def test_metrics_of_a_broken_bag_is_one_line(tmp_path, capsys, name, content):
    (tmp_path / name).write_bytes(content)
    bag = tmp_path if name == "metadata.yaml" else tmp_path / name
    err = refused(capsys, ["metrics", str(bag)], code=1)
    assert err.startswith(f"{bag}: error: cannot read bag") and len(err.strip().splitlines()) == 1, err


DEEP = "[" * 60000 + "]" * 60000


@pytest.mark.parametrize("argv, expected", [
    (["frames", "encode", "--profile", "ticks", "--joints", DEEP], "nested too deeply"),
    (["gait", "step_forward", "--set", f"time_scale={DEEP}"], "not a YAML scalar"),
    (["gait", "step_forward", "--set", "time_scale=" + "1" * 6000], "is too large"),
    (["gait", "step_forward", "--set", "duration.step=" + "1" * 400], "the number is too large"),
])
def test_absurd_values_are_one_line(capsys, argv, expected):
    err = refused(capsys, argv)
    assert expected in err and len(err.strip().splitlines()) == 1 and len(err) < 300, err
