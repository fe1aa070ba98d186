"""A recording that fails or is interrupted says so at once and leaves a bag marked as cut
short, and `metrics` and `replay` say so when they read it (issue 21, item 3)."""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.session.bags import CUT_SHORT_KEY, RECORDING_MARKER, BagWriter, cut_short

REPO = Path(__file__).resolve().parent.parent
DEMO_BAG = REPO / "data" / "demo_session" / "bag"

WRITE_UNTIL_FULL = textwrap.dedent("""
    import sys
    from morphoarms_ros.session.bags import BagError, BagWriter
    writer = BagWriter(sys.argv[1], "mcap")
    writer.add_topic("/hand/left/pose", "geometry_msgs/msg/PoseStamped")
    try:
        for i in range(20000):                # 20 MB: far past the limit
            writer.write("/hand/left/pose", 1_000_000_000 + i * 1000, bytes(1000))
    except BagError as exc:
        print(f"error: {exc}", file=sys.stderr)
        print(f"failed at message {i}")
        writer.close()                        # as a finally would: no second error
        sys.exit(1)
    writer.close()
    print("wrote everything")
""")


def test_a_full_disk_stops_the_recording_at_once_in_one_sentence(tmp_path):
    limit = 3 * 2 ** 20                       # the mcap writer flushes 1 MiB chunks

    def preexec():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    out = tmp_path / "bag"
    run = subprocess.run([sys.executable, "-c", WRITE_UNTIL_FULL, str(out)],
                         capture_output=True, text=True, timeout=120, preexec_fn=preexec,
                         env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    assert run.returncode == 1, run.stdout + run.stderr
    err = run.stderr.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in run.stderr, run.stderr
    assert "file size limit is reached" in err[0] and "cut short" in err[0]
    # it noticed within a chunk of the limit, not at the end of the run
    failed_at = int(run.stdout.split()[-1])
    assert failed_at < limit // 1000 + 2 ** 20 // 1000
    assert (out / RECORDING_MARKER).exists()
    assert "never finished" in cut_short(out)


def test_the_writer_flushes_once_a_second_so_a_full_disk_shows_at_once(tmp_path, monkeypatch):
    import errno

    out = tmp_path / "bag"
    writer = BagWriter(out, "mcap")
    writer.add_topic("/hand/left/pose", "geometry_msgs/msg/PoseStamped")
    writer.write("/hand/left/pose", 1, bytes(100))
    handle = writer._writer.storage.bio

    def full(*args):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(handle, "flush", full, raising=False)
    writer._flushed_at = 0.0                       # a second has passed
    from morphoarms_ros.session.bags import BagError

    with pytest.raises(BagError) as caught:        # far below the 1 MiB chunk
        writer.write("/hand/left/pose", 2, bytes(100))
    assert "the disk is full" in str(caught.value) and "after 1 messages" in str(caught.value)


def test_a_complete_bag_is_not_marked(tmp_path):
    out = tmp_path / "bag"
    with BagWriter(out, "mcap") as writer:
        writer.add_topic("/hand/left/pose", "geometry_msgs/msg/PoseStamped")
        assert (out / RECORDING_MARKER).exists()      # while it records
    assert not (out / RECORDING_MARKER).exists()
    assert cut_short(out) is None


def test_an_interrupted_replay_record_is_marked_and_read_as_partial(tmp_path, capsys):
    from morphoarms_ros.session.core_replay import replay_core

    out = tmp_path / "partial"

    def interrupt(event):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replay_core(DEMO_BAG, record=out, on_command=interrupt, trace=False)
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"][CUT_SHORT_KEY] == "interrupted by Ctrl-C"
    assert not (out / RECORDING_MARKER).exists()
    assert "cut short (interrupted by Ctrl-C)" in cut_short(out)

    morphoarms(["metrics", str(out)])
    err = capsys.readouterr().err
    assert f"warning: {out}: its recording was cut short (interrupted by Ctrl-C)" in err
    morphoarms(["replay", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert "cut short (interrupted by Ctrl-C); the replay covers only what was recorded" in err
    # a complete recording gets no such warning
    whole = tmp_path / "whole"
    replay_core(DEMO_BAG, record=whole, trace=False)
    assert cut_short(whole) is None
    morphoarms(["metrics", str(whole)])
    assert "cut short" not in capsys.readouterr().err
