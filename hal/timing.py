"""Loop-timing statistics from the recorded arrays: lateness, phase durations, misses, and
the age of the samples acted on (where the backend knows it: the CAN arm's ``sample_age_s``).

The percentiles are ``rtloop.timebase.percentiles``, the same as the firmware node reports.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rtloop.timebase import PERCENTILE_POINTS, percentiles

#: the keys of every ``*_us`` entry of the report (its JSON format)
KEYS = ("p50", "p99", "p99.9", "mean", "max")
#: the percentile names and points (kept for callers of the earlier spelling)
PERCENTILES = tuple(zip(KEYS[:3], PERCENTILE_POINTS))


def _us(a: np.ndarray) -> dict[str, float | None]:
    d = percentiles(a)
    if d is None:
        return dict.fromkeys(KEYS)
    return dict(zip(KEYS, (v * 1e6 for v in (d.p50, d.p99, d.p999, d.mean, d.max))))


def timing_stats(arrays: dict[str, np.ndarray], overruns: int, skipped_deadlines: int,
                 late_threshold_s: float) -> dict[str, Any]:
    """Lateness percentiles, phase durations (us), late/overrun/skip counts and miss rate.

    A miss is a cycle woken more than ``late_threshold_s`` after its deadline, or a
    deadline skipped; ``miss_rate`` is misses over deadlines due (run + skipped).
    """
    lat = arrays["lateness_s"]
    late = int(np.count_nonzero(lat > late_threshold_s))
    due = len(lat) + skipped_deadlines
    measured = arrays.get("measured_period_s", arrays["period_s"])  # wake-up to wake-up
    period = measured[1:] if len(lat) > 1 else measured
    return {
        "cycles": int(len(lat)),
        "overruns": int(overruns),
        "skipped_deadlines": int(skipped_deadlines),
        "late_cycles": late,
        "late_threshold_us": late_threshold_s * 1e6,
        "miss_rate": (late + skipped_deadlines) / due if due else 0.0,
        "lateness_us": _us(lat),
        "read_us": _us(arrays["read_s"]),
        "update_us": _us(arrays["update_s"]),
        "write_us": _us(arrays["write_s"]),
        "period_us": _us(period),
        "stale_cycles": int(np.count_nonzero(~arrays["fresh"])),
        "sample_age_us": _us(_known_ages(arrays)),
    }


def _known_ages(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The sample ages the backend knew (``sample_age_s``, fresh cycles, NaN dropped)."""
    ages = arrays.get("sample_age_s")
    if ages is None:
        return np.empty(0)
    ages = np.asarray(ages[arrays["fresh"]], dtype=float)
    known: np.ndarray = ages[np.isfinite(ages)]
    return known
