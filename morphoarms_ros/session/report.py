"""The replay report: what a session did, in a form that is compared, stored and printed.

Times ``t`` are seconds from the bag's first message. The JSON layout is the issue's:
``commands``, ``primitives``, ``frames_sent``, ``serial_sha256``, ``final_body_pose``,
``metrics`` (plus ``source`` and ``mode``, which say where it came from).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Mapping

HANDS = ("left", "right")
#: Times are rounded to this many decimals in the report, so that the JSON is stable.
TIME_DECIMALS = 6


class ReportError(ValueError):
    """A report (or golden) file is not in the report's layout."""


def _t(value: float) -> float:
    return round(float(value), TIME_DECIMALS)


@dataclass(frozen=True)
class CommandEvent:
    t: float
    hand: str
    command: str
    accepted: bool
    reason: str = ""

    def __post_init__(self):
        if self.hand not in HANDS:
            raise ReportError(f"command hand must be left or right, got {self.hand!r}")
        object.__setattr__(self, "t", _t(self.t))


@dataclass(frozen=True)
class PrimitiveEvent:
    name: str
    t_start: float
    t_end: float
    #: The servos' speed made it longer than its duration parameter asks.
    stretched: bool = False

    def __post_init__(self):
        object.__setattr__(self, "t_start", _t(self.t_start))
        object.__setattr__(self, "t_end", _t(self.t_end))


@dataclass(frozen=True)
class BodyPose2D:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass
class SessionReport:
    commands: list[CommandEvent] = field(default_factory=list)
    primitives: list[PrimitiveEvent] = field(default_factory=list)
    frames_sent: int = 0
    serial_sha256: str = ""
    final_body_pose: BodyPose2D = field(default_factory=BodyPose2D)
    metrics: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    mode: str = ""
    duration: float = 0.0
    #: The gait types the session's steps were planned with (gait.type), in order.
    gait_types: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["final_body_pose"] = {k: round(v, TIME_DECIMALS) for k, v in data["final_body_pose"].items()}
        data["duration"] = _t(self.duration)
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=False) + "\n"

    def write(self, path: str | Path, option: str = "report", force: bool = False):
        """Write the report whole or not at all (morphoarms_ros.outputs.write_output: a
        symlink only with ``force``); returns the file written (a symlink's target).
        Raises OutputError with one sentence when it cannot."""
        from morphoarms_ros.outputs import write_output

        return write_output(path, self.to_json(), option, force).target

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "SessionReport":
        try:
            return cls(
                commands=[CommandEvent(**c) for c in data.get("commands", [])],
                primitives=[PrimitiveEvent(**p) for p in data.get("primitives", [])],
                frames_sent=int(data.get("frames_sent", 0)),
                serial_sha256=str(data.get("serial_sha256", "")),
                final_body_pose=BodyPose2D(**data.get("final_body_pose", {})),
                metrics=dict(data.get("metrics", {})),
                source=str(data.get("source", "")),
                mode=str(data.get("mode", "")),
                duration=float(data.get("duration", 0.0)),
                gait_types=[str(g) for g in data.get("gait_types", [])],
            )
        except (TypeError, ValueError, AttributeError) as exc:
            raise ReportError(f"not a session report: {exc}") from None

    @classmethod
    def read(cls, path: str | Path) -> "SessionReport":
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as exc:
            raise ReportError(f"cannot read {path}: {exc}") from None
        except json.JSONDecodeError as exc:
            raise ReportError(f"{path} is not JSON: {exc}") from None
        if not isinstance(data, dict):
            raise ReportError(f"{path}: expected a JSON object")
        return cls.from_dict(data)

    # --- for people ----------------------------------------------------------------------
    def summary(self) -> str:
        accepted = sum(c.accepted for c in self.commands)
        pose = self.final_body_pose
        lines = [
            f"commands:   {len(self.commands)} recognised, {accepted} accepted, "
            f"{len(self.commands) - accepted} rejected",
            f"primitives: {len(self.primitives)} executed"
            + (f" ({', '.join(_counts(p.name for p in self.primitives))})" if self.primitives else ""),
            f"frames:     {self.frames_sent} sent to the STM32, sha256 {self.serial_sha256[:16]}",
            f"final pose: x {pose.x:+.3f} m, y {pose.y:+.3f} m, yaw {pose.yaw:+.3f} rad",
        ]
        if self.gait_types:
            stretched = sum(p.stretched for p in self.primitives)
            lines.insert(2, f"gait:       {', '.join(self.gait_types)}"
                         + (f"; {stretched} primitives stretched to the servos' speed" if stretched else ""))
        if self.metrics:
            from morphoarms_ros.session.metrics import format_metrics

            lines.append("metrics:    " + format_metrics(self.metrics))
        return "\n".join(lines)


def _counts(names) -> list[str]:
    counts: dict[str, int] = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    return [f"{n} x{c}" if c > 1 else n for n, c in counts.items()]


def format_command(event: CommandEvent) -> str:
    verdict = "accepted" if event.accepted else f"rejected: {event.reason}"
    return f"[{event.t:8.2f} s] {event.hand:<5} {event.command:<16} {verdict}"
