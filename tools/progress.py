"""A small progress bar on stderr: redrawn in place on a terminal, one line per task otherwise."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


class Progress:
    def __init__(self, label: str, width: int = 30) -> None:
        self.label, self.width = label, width
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self._last = -1

    def __call__(self, fraction: float) -> None:
        if not self.tty:
            return
        filled = int(fraction * self.width)
        if filled == self._last:
            return
        self._last = filled
        bar = "#" * filled + "-" * (self.width - filled)
        sys.stderr.write(f"\r{self.label:<28} [{bar}] {100 * fraction:5.1f}%")
        sys.stderr.flush()

    def done(self, note: str = "") -> None:
        elapsed = time.perf_counter() - self.t0
        if self.tty:
            sys.stderr.write("\r" + " " * (self.width + 40) + "\r")
        sys.stderr.write(f"{self.label:<28} done in {elapsed:6.2f} s {note}\n")
        sys.stderr.flush()


def progress_for(label: str) -> tuple[Progress, Callable[[float], None]]:
    p = Progress(label)
    return p, p
