"""The approach to the destination D along the code: remaining distance, speed, stop rule.

Positions ``P`` and ``D`` are arc lengths along the code (m); the vehicle faces
``orientation`` (+1: increasing cells). The remaining distance ``r`` is signed along the
heading (positive: D ahead)::

    r = orientation (D - P)                      open track
    r = orientation (D - P) mod L, minus L when within overshoot_window_m of a full lap
                                                 closed loop of length L

FOLLOW drives ``v = sign(r) max(v_creep, min(v_cruise, sqrt(2 a_brake |r|)))`` and stops
once ``|r| <= max(tolerance, v^2 / (2 a_wheel) + |v| dt)`` with D not behind the motion
(``r v >= 0``): the second term is where the drives would come to rest from the current
speed, so the stop is commanded early enough to land on D. Pure functions.
"""

from __future__ import annotations

import math


def remaining_m(destination_m: float, position_m: float, orientation: int,
                loop_length_m: float | None, overshoot_window_m: float) -> float:
    """Signed distance to D along the heading (see the module doc)."""
    r = orientation * (destination_m - position_m)
    if loop_length_m is not None:
        r %= loop_length_m
        if r > loop_length_m - overshoot_window_m:
            r -= loop_length_m
    return r


def at_destination(remaining: float, speed_m_s: float, dt_s: float, tolerance_m: float,
                   max_accel_m_s2: float) -> bool:
    """True when stopping now lands within ``tolerance_m`` (or the stopping distance) of D."""
    stop_dist = speed_m_s * speed_m_s / (2 * max_accel_m_s2) + abs(speed_m_s) * dt_s
    return abs(remaining) <= max(tolerance_m, stop_dist) and remaining * speed_m_s >= 0


def approach_speed(remaining: float, cruise_m_s: float, brake_m_s2: float,
                   creep_m_s: float) -> float:
    """Signed speed set point toward D: the braking profile, floored at the creep speed."""
    speed = min(cruise_m_s, math.sqrt(2 * brake_m_s2 * abs(remaining)))
    return math.copysign(max(speed, creep_m_s), remaining)
