"""The loop's two clocks: stepped (simulated time) and paced (real monotonic time).

Both give ``now()`` in seconds and ``sleep_until(deadline_s)`` to an absolute deadline.
The stepped clock jumps to the deadline at once, so a run goes as fast as the CPU allows
and every cycle is exactly on time; the paced clock sleeps on ``time.monotonic`` and spins
for the last ``spin_s`` before the deadline (the wake-up of ``time.sleep`` is late by the
kernel's timer slack and scheduling latency; the spin absorbs that). The wait itself is
``rtloop.timebase.wait_until``, shared with the simulated firmware's loop.
"""

from __future__ import annotations

import time
from typing import Protocol

from rtloop.timebase import wait_until


class Clock(Protocol):
    paced: bool

    def now(self) -> float:
        """Current time, s."""

    def sleep_until(self, deadline_s: float) -> None:
        """Return at (or as soon as possible after) ``deadline_s``."""


class SteppedClock:
    """Simulated time: ``sleep_until`` advances the time to the deadline without waiting."""

    paced = False

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def sleep_until(self, deadline_s: float) -> None:
        if deadline_s > self._t:
            self._t = deadline_s


class PacedClock:
    """Real time on ``time.monotonic``: sleep to ``deadline - spin_s``, then spin."""

    paced = True

    def __init__(self, spin_s: float = 300e-6) -> None:
        if not 0.0 <= spin_s <= 0.01:
            raise ValueError(f"spin_s = {spin_s!r}: the busy-wait tail must be in "
                             "[0, 0.01] s (default 300e-6)")
        self.spin_s = spin_s

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, deadline_s: float) -> None:
        wait_until(deadline_s, self.spin_s)
