"""Quintic joint trajectories for tracking runs."""

from __future__ import annotations

import math
from typing import NamedTuple

from rtloop.control.robot import Vector


class TrajectoryPoint(NamedTuple):
    position_rad: Vector
    velocity_rad_s: Vector
    acceleration_rad_s2: Vector


class QuinticTrajectory:
    """Rest-to-rest quintic from q_start to q_end over ``duration_s``, then held.

        q_d(t) = q_a + (q_b - q_a) s(tau),  s = 10 tau^3 - 15 tau^4 + 6 tau^5,  tau = t / T

    Velocity and acceleration are zero at both ends; for t >= T the end is held.
    """

    def __init__(self, start_rad: Vector, end_rad: Vector, duration_s: float,
                 start_time_s: float = 0.0) -> None:
        if len(start_rad) != len(end_rad):
            raise ValueError(f"start has {len(start_rad)} joints, end has {len(end_rad)}: "
                             "they must have the same length")
        if not (math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"duration_s = {duration_s!r}: must be a finite time > 0 s")
        self.start = tuple(float(x) for x in start_rad)
        self.end = tuple(float(x) for x in end_rad)
        self.duration_s = float(duration_s)
        self.start_time_s = float(start_time_s)

    def __call__(self, t_s: float) -> TrajectoryPoint:
        T = self.duration_s
        tau = min(max((t_s - self.start_time_s) / T, 0.0), 1.0)
        s = tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau * tau * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        d = [b - a for a, b in zip(self.start, self.end)]
        return TrajectoryPoint(
            tuple(a + di * s for a, di in zip(self.start, d)),
            tuple(di * ds for di in d),
            tuple(di * dds for di in d),
        )

    def peak_speed_rad_s(self) -> float:
        """max_t ||qd_d(t)||, the bound M of eq. (30): reached at tau = 1/2, 15/8 |d| / T."""
        return 1.875 * math.dist(self.start, self.end) / self.duration_s
