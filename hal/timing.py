"""Loop-timing statistics from the recorded arrays: lateness, phase durations, misses."""

from __future__ import annotations

from typing import Any

import numpy as np

PERCENTILES = (("p50", 50.0), ("p99", 99.0), ("p99.9", 99.9))


def _us(a: np.ndarray) -> dict[str, float | None]:
    if len(a) == 0:
        return {name: None for name, _ in PERCENTILES} | {"mean": None, "max": None}
    out: dict[str, float | None] = {name: float(np.percentile(a, q)) * 1e6
                                    for name, q in PERCENTILES}
    out["mean"] = float(np.mean(a)) * 1e6
    out["max"] = float(np.max(a)) * 1e6
    return out


def timing_stats(arrays: dict[str, np.ndarray], overruns: int, skipped_deadlines: int,
                 late_threshold_s: float) -> dict[str, Any]:
    """Lateness percentiles, phase durations (us), late/overrun/skip counts and miss rate.

    A miss is a cycle woken more than ``late_threshold_s`` after its deadline, or a
    deadline skipped; ``miss_rate`` is misses over deadlines due (run + skipped).
    """
    lat = arrays["lateness_s"]
    late = int(np.count_nonzero(lat > late_threshold_s))
    due = len(lat) + skipped_deadlines
    period = arrays["period_s"][1:] if len(lat) > 1 else arrays["period_s"]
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
    }
