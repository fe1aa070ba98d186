"""Bags whose clock jumps (issue 21, item 4).

A recorder whose clock is set while it runs (a Raspberry Pi before its NTP sync: a few
messages stamped 1970, the rest today) leaves a bag whose log times jump by decades. A
replay ticks its pipeline through every second between two messages, so such a gap would
run at full CPU for as long as the gap is long. Every reader checks the bag first
(:func:`check_clock`): a gap between two consecutive messages longer than
:data:`MAX_GAP_S` is refused in one sentence that says where it is, unless the user asks
for the longest consistent span (``--longest-span``), which is then the only part
replayed or measured.

The check is cheap where it cannot matter: a bag whose whole duration is under the limit
cannot hold such a gap, nor can an indexed mcap whose chunks, two consecutive ones
together, each span less (:func:`no_gap_possible`); only other bags are scanned (log
times only, nothing is decoded).
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass
from typing import Iterable

from morphoarms_ros.session.bags import BagError, SessionBag

#: The longest pause between two consecutive messages of a session that is taken as the
#: same clock: 5 minutes (the hand poses stream at 100 Hz; a tracker that loses the gloves
#: still sends frames). A longer gap is a clock jump.
MAX_GAP_S = 300.0


class ClockJumpError(BagError):
    """The bag's clock jumps; the message says where and what to do."""


@dataclass(frozen=True)
class Span:
    """Messages ``first``..``last`` (0-based, in log-time order) with log times
    ``start_ns``..``end_ns`` and no gap over the limit between them."""
    first: int
    last: int
    start_ns: int
    end_ns: int

    @property
    def count(self) -> int:
        return self.last - self.first + 1

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9


def spans(log_times_ns: Iterable[int], max_gap_s: float = MAX_GAP_S) -> list[Span]:
    """The consistent spans of a sequence of log times (in order)."""
    limit = int(max_gap_s * 1e9)
    out: list[Span] = []
    first = start = previous = None
    index = -1
    for index, t in enumerate(log_times_ns):
        if previous is None:
            first, start = index, t
        elif t - previous > limit or t < previous:
            out.append(Span(first, index - 1, start, previous))
            first, start = index, t
        previous = t
    if previous is not None:
        out.append(Span(first, index, start, previous))
    return out


def no_gap_possible(chunks: list[tuple[int, int]] | None, max_gap_s: float = MAX_GAP_S) -> bool:
    """Whether the (first, last) log times of a bag's chunks, in reading order and each
    after the one before, rule out a gap over ``max_gap_s`` between consecutive messages:
    two consecutive messages lie in one chunk or in two consecutive ones, so they are at
    most one chunk's span, or two consecutive chunks' span together, apart."""
    if not chunks:
        return False
    limit = int(max_gap_s * 1e9)
    if len(chunks) == 1:
        return chunks[0][1] - chunks[0][0] <= limit
    return all(second[1] - first[0] <= limit for first, second in zip(chunks, chunks[1:]))


def longest(found: list[Span]) -> Span:
    """The span with the longest duration (then the most messages, then the first)."""
    return max(found, key=lambda s: (s.end_ns - s.start_ns, s.count, -s.first))


def _when(ns: int) -> str:
    moment = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return moment.strftime("%Y-%m-%d %H:%M:%S UTC")


def _length(seconds: float) -> str:
    for unit, size in (("years", 365.25 * 86400), ("days", 86400), ("hours", 3600),
                       ("minutes", 60)):
        if seconds >= 2 * size:
            return f"{seconds / size:.0f} {unit}"
    return f"{seconds:.0f} s"


def check_clock(bag: SessionBag, topics: Iterable[str] | None = None,
                longest_span: bool = False, max_gap_s: float = MAX_GAP_S) -> Span | None:
    """None when the bag's clock (of ``topics``, all when None) has no gap over
    ``max_gap_s``; else, with ``longest_span``, the longest consistent span to use, and
    without it a ClockJumpError naming the first gap and the way out."""
    info = bag.info
    assert info is not None
    if info.end_ns - info.start_ns <= max_gap_s * 1e9:
        return None
    if no_gap_possible(bag.chunk_time_ranges(topics), max_gap_s):
        return None
    found = spans(bag.log_times(topics), max_gap_s)
    if len(found) <= 1:
        return None
    best = longest(found)
    if longest_span:
        return best
    a, b = found[0], found[1]
    raise ClockJumpError(
        f"{info.path}: its clock jumps by {_length((b.start_ns - a.end_ns) / 1e9)} between "
        f"message {a.last + 1} ({_when(a.end_ns)}) and message {b.first + 1} "
        f"({_when(b.start_ns)}), {len(found) - 1} such gap(s) in all, as a recorder whose "
        "clock was set while it ran (a Pi before its NTP sync) leaves; pass --longest-span "
        f"to use only messages {best.first + 1}..{best.last + 1} "
        f"({_length(best.duration_s)} from {_when(best.start_ns)})")
