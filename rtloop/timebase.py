"""The time base shared by the host loop and the simulated firmware: the wait and the statistics.

Both sides of the bus pace themselves on absolute monotonic deadlines (t0 + k h, so errors do
not accumulate) and report how late they woke up. They share this module rather than each
other: the firmware may import nothing of ``hal`` but ``hal.wire``, and ``hal`` must not own
what the device needs. It imports only the standard library and numpy, and nothing of rtloop
(``tests/test_import_rules.py``), so any module may import it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

#: the percentiles every timing report quotes (p99.9 shows the rare long wake-ups)
PERCENTILE_POINTS: tuple[float, ...] = (50.0, 99.0, 99.9)


def wait_until(deadline_s: float, spin_s: float,
               clock: Callable[[], float] = time.monotonic,
               sleep: Callable[[float], None] = time.sleep) -> float:
    """Wait to the absolute time ``deadline_s`` of ``clock``; return the time of waking.

    Sleeps until ``spin_s`` before the deadline, then busy-waits on ``clock``: ``time.sleep``
    wakes late by the kernel's timer slack and scheduling latency (typically 50-100 us on a
    stock kernel), and the spin absorbs that at the cost of one core for ``spin_s``. Never
    returns before the deadline (the returned time is >= ``deadline_s``); a deadline already
    past returns at once.

    Args:
        deadline_s: absolute deadline on ``clock``, s.
        spin_s: busy-wait tail, s (>= 0; 0 sleeps all the way and then only checks).
        clock: monotonic time source, s (``time.monotonic``; injectable for tests).
        sleep: the blocking sleep, s (``time.sleep``).

    Raises:
        ValueError: ``spin_s`` is negative or not a number.
    """
    if not spin_s >= 0.0:  # also refuses NaN
        raise ValueError(f"spin_s = {spin_s!r}: the busy-wait tail must be a time >= 0 s")
    now = clock()
    remaining = deadline_s - now - spin_s
    if remaining > 0.0:
        sleep(remaining)
    while (now := clock()) < deadline_s:
        pass
    return now


@dataclass(frozen=True)
class Distribution:
    """The distribution of a sample of times, in the unit of the samples.

    Percentiles by numpy's default (linear interpolation between the closest ranks), at
    ``PERCENTILE_POINTS``.
    """

    n: int
    p50: float
    p99: float
    p999: float
    mean: float
    max: float


def percentiles(samples: npt.ArrayLike | Sequence[float]) -> Distribution | None:
    """p50, p99, p99.9, mean and max of ``samples``; None for no samples (nothing to report).

    Raises:
        ValueError: a sample is not finite (a NaN would silently poison every percentile).
    """
    a = np.asarray(samples, dtype=float).ravel()
    if a.size == 0:
        return None
    if not np.all(np.isfinite(a)):
        bad = a[~np.isfinite(a)][0]
        raise ValueError(f"samples: {float(bad)!r} is not a finite time; expected finite values")
    p50, p99, p999 = (float(x) for x in np.percentile(a, PERCENTILE_POINTS))
    return Distribution(int(a.size), p50, p99, p999, float(np.mean(a)), float(np.max(a)))


__all__ = ["PERCENTILE_POINTS", "Distribution", "percentiles", "wait_until"]
