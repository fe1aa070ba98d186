"""Comparing a replay report with a golden one: the regression gate for recorded sessions.

Commands and primitives are compared as lines (so the diff reads like the session), with
times equal within ``time_tolerance``; the serial stream by its frame count and SHA-256.
Core mode and lockstep ros mode are deterministic and give the same report, serial stream
included, so two reports of those modes are compared exactly, serial stream too. A
``realtime`` report (the nodes paced on wall time) is compared within ROS_TOLERANCE and
without the serial stream, which is not reproducible under real timing.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Sequence

from morphoarms_ros.session.report import CommandEvent, PrimitiveEvent, SessionReport

CORE_TOLERANCE = 1e-6
#: Realtime mode stamps commands on the nodes' clock, one pose period or a timer tick late.
ROS_TOLERANCE = 0.25
#: The modes whose reports are reproducible byte for byte.
DETERMINISTIC_MODES = ("core", "ros")


@dataclass(frozen=True)
class Comparison:
    equal: bool
    diff: str
    notes: tuple[str, ...] = ()


def _command_line(c: CommandEvent) -> str:
    verdict = "accepted" if c.accepted else f"rejected ({c.reason})"
    return f"{c.hand} {c.command} {verdict}"


def _primitive_line(p: PrimitiveEvent) -> str:
    return f"primitive {p.name}" + (" (stretched)" if p.stretched else "")


def _aligned(expected: Sequence, actual: Sequence, label, times, tolerance: float,
             title: str) -> list[str]:
    """A unified diff of the labelled lines; lines with equal labels must also have times
    within tolerance, else both are shown with their times."""
    exp_lines = [label(e) for e in expected]
    act_lines = [label(a) for a in actual]
    out: list[str] = []
    matcher = difflib.SequenceMatcher(a=exp_lines, b=act_lines, autojunk=False)
    for tag, i1, i2, j1, j2 in matcher.get_opcodes():
        if tag == "equal":
            for e, a in zip(expected[i1:i2], actual[j1:j2]):
                te, ta = times(e), times(a)
                if any(abs(x - y) > tolerance for x, y in zip(te, ta)):
                    out.append(f"- {_stamp(te)} {label(e)}")
                    out.append(f"+ {_stamp(ta)} {label(a)}   (time moved)")
            continue
        for e in expected[i1:i2]:
            out.append(f"- {_stamp(times(e))} {label(e)}")
        for a in actual[j1:j2]:
            out.append(f"+ {_stamp(times(a))} {label(a)}")
    if out:
        out.insert(0, f"{title}: (- golden, + this replay)")
    return out


def _stamp(times: Sequence[float]) -> str:
    return "[" + "..".join(f"{t:.3f}" for t in times) + " s]"


def compare(actual: SessionReport, golden: SessionReport,
            time_tolerance: float | None = None) -> Comparison:
    both_core = actual.mode in DETERMINISTIC_MODES and golden.mode in DETERMINISTIC_MODES
    tolerance = time_tolerance if time_tolerance is not None else (
        CORE_TOLERANCE if both_core else ROS_TOLERANCE)
    lines = _aligned(golden.commands, actual.commands, _command_line, lambda c: (c.t,),
                     tolerance, "commands")
    lines += _aligned(golden.primitives, actual.primitives, _primitive_line,
                      lambda p: (p.t_start, p.t_end), tolerance, "primitives")
    if golden.gait_types != actual.gait_types:
        lines += ["gait types:", f"- {', '.join(golden.gait_types) or '(none)'}",
                  f"+ {', '.join(actual.gait_types) or '(none)'}"]
    notes = []
    if both_core:
        if (golden.frames_sent, golden.serial_sha256) != (actual.frames_sent, actual.serial_sha256):
            lines.append("serial stream:")
            lines.append(f"- {golden.frames_sent} frames, sha256 {golden.serial_sha256}")
            lines.append(f"+ {actual.frames_sent} frames, sha256 {actual.serial_sha256}")
    else:
        notes.append(f"serial stream not compared ({golden.mode or '?'} golden, "
                     f"{actual.mode or '?'} replay): it is reproducible in core mode only")
    return Comparison(not lines, "\n".join(lines), tuple(notes))
