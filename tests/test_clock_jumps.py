"""A bag whose clock jumps, as a Pi records before its NTP sync (a few messages in 1970,
the rest today), is refused in one sentence that says where the gap is, fast, or with
--longest-span replayed over its longest consistent span only (issue 21, item 4)."""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import pytest

from morphoarms_ros.cli import main as morphoarms
from morphoarms_ros.session.bags import BagWriter, SessionBag
from morphoarms_ros.session.clock import (ClockJumpError, Span, check_clock, longest,
                                          no_gap_possible, spans)
from morphoarms_ros.session.scripted import (SHORT_SESSION, SHORT_SESSION_PARAMS,
                                             write_scripted_session)

TODAY_NS = 1_797_500_000 * 10**9        # 2026-12-17
EARLY = 5                               # messages stamped before the NTP sync


@pytest.fixture(scope="module")
def sessions(tmp_path_factory):
    root = tmp_path_factory.mktemp("clock")
    original = write_scripted_session(root / "original", SHORT_SESSION, rate=50, duration=21,
                                      **SHORT_SESSION_PARAMS)
    jumped = _shifted(original, root / "jumped")
    return Path(original), jumped


def _shifted(source: Path, out: Path) -> Path:
    """A copy of ``source`` whose first messages are stamped in 1970 (seconds after the
    epoch), the rest moved to today."""
    with SessionBag(source) as bag:
        start = bag.info.start_ns
        messages = list(bag.messages())
    with BagWriter(out, "mcap") as writer:
        for i, m in enumerate(messages):
            writer.add_topic(m.topic, m.msgtype)
            offset = m.log_time_ns - start
            stamp = 10**9 + i if i < EARLY else TODAY_NS + offset
            writer.write(m.topic, stamp, m.raw)
    for extra in source.iterdir():
        if extra.suffix in (".yaml",) and extra.name != "metadata.yaml":
            shutil.copy(extra, out / extra.name)
    return out


def test_spans_split_at_a_gap_and_at_a_step_back():
    found = spans([0, 10, 20, 10**12, 10**12 + 5, 3], max_gap_s=1)
    assert found == [Span(0, 2, 0, 20), Span(3, 4, 10**12, 10**12 + 5), Span(5, 5, 3, 3)]
    assert longest(found) == Span(0, 2, 0, 20)
    assert spans([]) == []


def test_the_chunks_time_ranges_rule_out_a_gap_only_when_they_can(sessions):
    second = 10**9
    assert no_gap_possible([(0, second)], max_gap_s=1)
    assert not no_gap_possible([(0, second + 1)], max_gap_s=1)
    # consecutive messages may be the first of one chunk and the last of the next
    assert no_gap_possible([(0, 4 * second), (5 * second, 10 * second)], max_gap_s=10)
    assert not no_gap_possible([(0, 4 * second), (5 * second, 10 * second + 1)], max_gap_s=10)
    assert not no_gap_possible([], max_gap_s=1) and not no_gap_possible(None, max_gap_s=1)
    original, jumped = sessions
    with SessionBag(jumped) as bag:   # the 1970 messages share a chunk with today's
        assert not no_gap_possible(bag.chunk_time_ranges(), max_gap_s=300)
    with SessionBag(original) as bag:
        assert no_gap_possible(bag.chunk_time_ranges(), max_gap_s=30)
        assert len(spans(bag.log_times(), max_gap_s=30)) == 1


def test_a_jumped_bag_is_refused_at_once_saying_where(sessions, capsys):
    _, jumped = sessions
    started = time.monotonic()
    assert morphoarms(["replay", str(jumped), "--quiet"]) == 1
    assert time.monotonic() - started < 60          # not weeks of ticks
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    line = err[0]
    assert "its clock jumps by 57 years between message 5 (1970-01-01 00:00:01 UTC)" in line
    assert "message 6 (2026-12-17" in line and "--longest-span" in line
    assert morphoarms(["metrics", str(jumped)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "clock jumps" in err[0]
    with SessionBag(jumped) as bag, pytest.raises(ClockJumpError):
        check_clock(bag)


def test_longest_span_replays_only_the_consistent_part(sessions, tmp_path, capsys):
    original, jumped = sessions
    assert morphoarms(["metrics", str(original), "--replay", "--json",
                       str(tmp_path / "a.json")]) == 0
    assert morphoarms(["metrics", str(jumped), "--longest-span", "--json",
                       str(tmp_path / "b.json")]) == 0
    a = json.loads((tmp_path / "a.json").read_text())[str(original)]
    b = json.loads((tmp_path / "b.json").read_text())[str(jumped)]
    # the first EARLY poses are left out; the task's figures are the same
    assert a == b
    assert morphoarms(["replay", str(jumped), "--longest-span", "--quiet", "--json",
                       str(tmp_path / "r.json")]) == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["duration"] < 3600
    assert morphoarms(["replay", str(jumped), "--longest-span", "--mode", "ros"]) == 2
    assert "--longest-span applies to --mode core" in capsys.readouterr().err


def test_a_bag_without_a_gap_is_not_scanned(sessions):
    original, _ = sessions
    with SessionBag(original) as bag:
        assert check_clock(bag) is None
