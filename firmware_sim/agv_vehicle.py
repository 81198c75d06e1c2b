"""Differential-drive AGV base: wheel drives with speed and acceleration limits, true
kinematics with systematic odometry errors and random slip, wheel encoders.

The drive receives wheel surface speed set points (m/s, as in WHEEL_CMD) and converts them
with the *nominal* wheel radius to shaft speeds; each shaft speed slews toward its set
point at the acceleration limit and is clamped to the speed limit. The ground moves by
the *true* wheel radius (nominal times ``left/right_diameter_factor``) times the shaft
rotation, times ``1 + N(0, slip_std)`` per step; the true wheelbase is nominal times
``wheelbase_factor``. Integration: exact arc per step (midpoint heading). The encoders
report shaft angles quantized to ``encoder_counts_per_rev``; an odometry computed from
them with the nominal geometry therefore drifts, as a real one does.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from rtloop.agv.vehicle import VehicleConfig


@dataclass(frozen=True)
class OdometryErrors:
    """Systematic factors (1.0 = exact) and random slip standard deviation per step."""

    left_diameter_factor: float = 1.0
    right_diameter_factor: float = 1.0
    wheelbase_factor: float = 1.0
    slip_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("left_diameter_factor", "right_diameter_factor", "wheelbase_factor"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.8 <= v <= 1.2):
                raise ValueError(f"{name}={v} must be within 0.8..1.2 (a few percent error)")
        if not (math.isfinite(self.slip_std) and 0.0 <= self.slip_std <= 0.2):
            raise ValueError(f"slip_std={self.slip_std} must be in 0..0.2")


@dataclass(frozen=True, slots=True)
class Pose:
    x_m: float
    y_m: float
    heading_rad: float


class DiffDriveBase:
    """True state of the base; ``step(dt)`` advances it with the held set points."""

    def __init__(self, config: VehicleConfig, pose: Pose, errors: OdometryErrors,
                 seed: int = 0) -> None:
        self.config = config
        self.errors = errors
        self.x, self.y, self.heading = pose.x_m, pose.y_m, pose.heading_rad
        self.shaft_rad = [0.0, 0.0]
        self.shaft_rad_s = [0.0, 0.0]
        self.setpoint_rad_s = [0.0, 0.0]
        r = config.wheel_radius_m
        self._true_r = (r * errors.left_diameter_factor, r * errors.right_diameter_factor)
        self._true_b = config.wheelbase_m * errors.wheelbase_factor
        self._max_w = config.max_wheel_speed_m_s / r
        self._max_a = config.max_wheel_accel_m_s2 / r
        self._rng = random.Random(seed)
        cpr = config.encoder_counts_per_rev
        self._tick_rad = 2 * math.pi / cpr if cpr else 0.0

    @property
    def pose(self) -> Pose:
        return Pose(self.x, self.y, self.heading)

    def set_surface_speeds(self, left_m_s: float, right_m_s: float) -> None:
        r = self.config.wheel_radius_m
        self.set_shaft_speeds(left_m_s / r, right_m_s / r)

    def set_shaft_speeds(self, left_rad_s: float, right_rad_s: float) -> None:
        m = self._max_w
        self.setpoint_rad_s = [max(-m, min(m, left_rad_s)), max(-m, min(m, right_rad_s))]

    def stop(self) -> None:
        self.setpoint_rad_s = [0.0, 0.0]

    def step(self, dt_s: float) -> tuple[float, float]:
        """Advance ``dt_s``; returns the true ground distances (left, right), m."""
        dmax = self._max_a * dt_s
        dist = [0.0, 0.0]
        slip = self.errors.slip_std
        for i in (0, 1):
            w0 = self.shaft_rad_s[i]
            w1 = w0 + max(-dmax, min(dmax, self.setpoint_rad_s[i] - w0))
            self.shaft_rad_s[i] = w1
            dphi = 0.5 * (w0 + w1) * dt_s
            self.shaft_rad[i] += dphi
            d = dphi * self._true_r[i]
            if slip and d:
                d *= 1.0 + slip * self._rng.gauss(0.0, 1.0)
            dist[i] = d
        ds = 0.5 * (dist[0] + dist[1])
        dth = (dist[1] - dist[0]) / self._true_b
        mid = self.heading + 0.5 * dth
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.heading += dth
        return dist[0], dist[1]

    def encoder_rad(self) -> tuple[float, float]:
        """Shaft angles as the encoders report them (quantized)."""
        t = self._tick_rad
        if not t:
            return self.shaft_rad[0], self.shaft_rad[1]
        return math.floor(self.shaft_rad[0] / t) * t, math.floor(self.shaft_rad[1] / t) * t

    def encoder_ticks(self) -> tuple[int, int]:
        t = self._tick_rad or 2 * math.pi / 4096
        return math.floor(self.shaft_rad[0] / t), math.floor(self.shaft_rad[1] / t)
