"""A one-line progress bar, drawn only when the stream is a terminal."""
from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    def __init__(self, total: float, label: str = "replay", stream: TextIO | None = None,
                 enabled: bool | None = None, width: int = 30, min_interval: float = 0.1):
        self.total = max(float(total), 1e-9)
        self.label = label
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.enabled = isatty() if enabled is None else enabled
        self.width = width
        self.min_interval = min_interval
        self._last_draw = 0.0
        self._drawn = False

    def update(self, done: float, note: str = "") -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last_draw < self.min_interval and done < self.total:
            return
        self._last_draw = now
        fraction = min(1.0, max(0.0, done / self.total))
        filled = int(fraction * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        self.stream.write(f"\r{self.label} [{bar}] {fraction * 100:5.1f}% {note}\x1b[K")
        self.stream.flush()
        self._drawn = True

    def clear(self) -> None:
        """Erase the bar so that the next printed line starts clean."""
        if self.enabled and self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
