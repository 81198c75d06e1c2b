"""Joint trajectories for tracking runs: a rest-to-rest quintic, or tabulated samples."""

from __future__ import annotations

import bisect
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


class TabulatedTrajectory:
    """A joint trajectory through tabulated samples (t_k, q_k): a natural cubic spline.

    Between the samples q_d is the natural cubic spline through them, so q_d, qd_d and qdd_d
    are continuous (qdd_d is piecewise linear, zero at both ends); before the first sample
    the first point is held, after the last one the last point, at rest. Time is from the
    start of the run, s.
    """

    def __init__(self, t_s: Vector, q_rad: tuple[Vector, ...]) -> None:
        if len(t_s) < 2 or len(t_s) != len(q_rad):
            raise ValueError(f"a tabulated trajectory needs at least 2 samples with one time "
                             f"each: got {len(t_s)} times and {len(q_rad)} positions")
        n = len(q_rad[0])
        for k, (t, q) in enumerate(zip(t_s, q_rad)):
            if len(q) != n:
                raise ValueError(f"sample {k} has {len(q)} joint positions: expected {n}, as "
                                 "in the first sample")
            if not (math.isfinite(t) and all(math.isfinite(x) for x in q)):
                raise ValueError(f"sample {k} (t = {t!r}): times and positions must be finite")
            if k and not t > t_s[k - 1]:
                raise ValueError(f"sample {k}: t = {t!r} s is not after the previous "
                                 f"t = {t_s[k - 1]!r} s: times must increase")
        self.t_s = tuple(float(t) for t in t_s)
        self.q_rad = tuple(tuple(float(x) for x in q) for q in q_rad)
        self.n = n
        self.end = self.q_rad[-1]
        # second derivatives at the knots, one tuple per joint
        self._m = tuple(_natural_spline_moments(self.t_s, [q[j] for q in self.q_rad])
                        for j in range(n))

    def __call__(self, t_s: float) -> TrajectoryPoint:
        ts = self.t_s
        if t_s <= ts[0] or t_s >= ts[-1]:
            q = self.q_rad[0] if t_s <= ts[0] else self.q_rad[-1]
            return TrajectoryPoint(q, (0.0,) * self.n, (0.0,) * self.n)
        k = bisect.bisect_right(ts, t_s) - 1
        h = ts[k + 1] - ts[k]
        a, b = (ts[k + 1] - t_s) / h, (t_s - ts[k]) / h
        pos, vel, acc = [], [], []
        for j in range(self.n):
            y0, y1 = self.q_rad[k][j], self.q_rad[k + 1][j]
            m0, m1 = self._m[j][k], self._m[j][k + 1]
            pos.append(a * y0 + b * y1 + ((a ** 3 - a) * m0 + (b ** 3 - b) * m1) * h * h / 6.0)
            vel.append((y1 - y0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1)
                       * h / 6.0)
            acc.append(a * m0 + b * m1)
        return TrajectoryPoint(tuple(pos), tuple(vel), tuple(acc))


def _natural_spline_moments(t: Vector, y: list[float]) -> tuple[float, ...]:
    """The second derivatives M_k of the natural cubic spline through (t_k, y_k) (M = 0 at
    both ends), by the Thomas algorithm on the tridiagonal system."""
    n = len(t)
    if n < 3:
        return (0.0,) * n
    h = [t[k + 1] - t[k] for k in range(n - 1)]
    diag = [2.0 * (h[k - 1] + h[k]) for k in range(1, n - 1)]
    rhs = [6.0 * ((y[k + 1] - y[k]) / h[k] - (y[k] - y[k - 1]) / h[k - 1])
           for k in range(1, n - 1)]
    for i in range(1, len(diag)):  # forward sweep; the off-diagonals are h[1..n-3]
        w = h[i] / diag[i - 1]
        diag[i] -= w * h[i]
        rhs[i] -= w * rhs[i - 1]
    m = [0.0] * len(diag)
    for i in range(len(diag) - 1, -1, -1):
        m[i] = (rhs[i] - (h[i + 1] * m[i + 1] if i + 1 < len(diag) else 0.0)) / diag[i]
    return (0.0, *m, 0.0)
