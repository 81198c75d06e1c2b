"""Guide-path tracking: a PD on the lateral offset and heading error, from two guide heads.

Sensing. The two guide heads sit at ``y = +-g`` on the bar, just inside the tape edges
(tape half-width ``w``). With lateral offset ``e`` of the bar centre (positive: vehicle
left of the line, looking along its heading) the left head sees the tape for
``e < w - g`` and the right one for ``e > -(w - g)``: a ternary measurement with bins
``e < -b``, ``|e| < b``, ``e > b`` (``b = w - g``) and "lost" beyond ``w + g``.

Estimation. Between bin changes ``(e, psi)`` are predicted from the odometric speed and
turn rate, ``e' = v sin(psi)``, ``psi' = omega - v kappa``; at a bin change ``e`` is set to
the crossed boundary and the innovation ``r`` corrects ``psi`` by ``r / d`` (``d``: the
distance since the previous correction, at least ``min_fix_distance_m``); inside a bin a
prediction leaving the bin is clamped to it and corrects ``psi`` the same way (with
``d = min_fix_distance_m``). Each
correction also feeds ``beta``, the curvature odometry misses (unequal wheel diameters),
``beta += g_beta dpsi / d``, which enters the prediction ``psi' = omega - v (kappa - beta)``.

Control law (distance domain, stable in both directions of travel)::

    omega = v kappa - k_e v e_hat - k_psi |v| psi_hat

i.e. ``e'' + k_psi e' + k_e e = 0`` per metre travelled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

LOST, RIGHT_OF_LINE, CENTRE, LEFT_OF_LINE = 0, -1, 2, 1


@dataclass(frozen=True)
class GuidanceGains:
    k_e_1_m2: float = 400.0
    k_psi_1_m: float = 40.0
    max_rate_rad_s: float = 1.5
    psi_gain: float = 0.3
    min_fix_distance_m: float = 0.05
    max_psi_rad: float = 0.35
    beta_gain: float = 0.1
    max_beta_1_m: float = 0.3


class GuideTracker:
    """Estimator and PD law; ``reset()`` when the vehicle is (re)placed on the path."""

    def __init__(self, bin_half_width_m: float, lost_half_width_m: float,
                 gains: GuidanceGains | None = None) -> None:
        if not 0 < bin_half_width_m < lost_half_width_m:
            raise ValueError(f"bin_half_width_m={bin_half_width_m} must be in "
                             f"(0, lost_half_width_m={lost_half_width_m})")
        self.b = bin_half_width_m
        self.lost_m = lost_half_width_m
        self.gains = gains or GuidanceGains()
        self.beta_1_m = 0.0
        self.reset()

    def reset(self, guide_left: int = 1, guide_right: int = 1) -> None:
        """Restart the estimate on the path (the learned odometry bias ``beta`` is kept)."""
        self.bin = self.measure(guide_left, guide_right)
        self.e_m = {CENTRE: 0.0, LEFT_OF_LINE: self.b, RIGHT_OF_LINE: -self.b}.get(self.bin, 0.0)
        self.psi_rad = 0.0
        self.since_fix_m = 0.0
        self.lost_travel_m = 0.0

    @staticmethod
    def measure(guide_left: int, guide_right: int) -> int:
        if guide_left and guide_right:
            return CENTRE
        if guide_right:
            return LEFT_OF_LINE  # only the right head on tape: vehicle left of the line
        if guide_left:
            return RIGHT_OF_LINE
        return LOST

    def update(self, guide_left: int, guide_right: int, ds_m: float, dtheta_rad: float,
               kappa_1_m: float) -> None:
        """Predict over a step of ``ds_m`` metres and ``dtheta_rad`` turn, then correct."""
        self.e_m += ds_m * math.sin(self.psi_rad)
        self.psi_rad += dtheta_rad - ds_m * (kappa_1_m - self.beta_1_m)
        self.since_fix_m += abs(ds_m)
        m = self.measure(guide_left, guide_right)
        if m == LOST:
            self.lost_travel_m += abs(ds_m)
            self.bin = LOST
            return
        self.lost_travel_m = 0.0
        lo, hi = {CENTRE: (-self.b, self.b), LEFT_OF_LINE: (self.b, self.lost_m),
                  RIGHT_OF_LINE: (-self.lost_m, -self.b)}[m]
        if m != self.bin and self.bin != LOST:
            boundary = self.b if (m == LEFT_OF_LINE or self.bin == LEFT_OF_LINE) else -self.b
            self._correct(boundary - self.e_m, ds_m, self.since_fix_m)
            self.e_m = boundary
            self.since_fix_m = 0.0
        elif not lo <= self.e_m <= hi:
            clamped = max(lo, min(hi, self.e_m))
            self._correct(clamped - self.e_m, ds_m, 0.0)
            self.e_m = clamped
        self.bin = m

    def _correct(self, r_m: float, ds_m: float, since_m: float) -> None:
        g = self.gains
        d = max(since_m, g.min_fix_distance_m)
        dpsi = g.psi_gain * (1.0 if ds_m >= 0 else -1.0) * r_m / d
        self.psi_rad = max(-g.max_psi_rad, min(g.max_psi_rad, self.psi_rad + dpsi))
        self.beta_1_m = max(-g.max_beta_1_m, min(g.max_beta_1_m,
                                                 self.beta_1_m + g.beta_gain * dpsi / d))

    def rate(self, v_m_s: float, kappa_1_m: float) -> float:
        """Turn rate command (rad/s) for travel at ``v_m_s`` (signed)."""
        g = self.gains
        w = (v_m_s * (kappa_1_m - self.beta_1_m) - g.k_e_1_m2 * v_m_s * self.e_m
             - g.k_psi_1_m * abs(v_m_s) * self.psi_rad)
        return max(-g.max_rate_rad_s, min(g.max_rate_rad_s, w))
