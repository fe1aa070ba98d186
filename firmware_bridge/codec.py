"""What both wire profiles share: a decoded frame and the decoder's rejection counters."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Frame:
    """One complete, valid frame: its command byte, payload and (ticks only) sequence."""

    cmd: int
    data: bytes
    seq: int | None = None


@dataclass
class DecoderCounts:
    """What a decoder threw away: bytes outside any valid frame, and candidate frames
    whose header looked right but whose checksum / CRC (or, for ticks, payload check)
    failed. ``frames`` counts the valid frames returned."""

    checksum_errors: int = 0
    bytes_discarded: int = 0
    frames: int = 0
