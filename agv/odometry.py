"""Dead reckoning from the wheel encoder angles with the nominal wheel radius and base.

``update(left_rad, right_rad)`` integrates the exact arc of each step (midpoint heading).
``travel_m`` is the signed distance driven by the axle centre (forward positive), the
scale the navigator uses between code edges and for its manoeuvres.

``curvature_bias_1_m`` (rad per metre of signed travel) is added to the heading:
unequal wheel diameters ``(1 + w, 1 - w)`` turn the true axle by ``-2 w ds / b`` more
than the nominal geometry says, a bias linear in ``ds`` that in-place turns do not
excite. The navigator sets it from the bias its guide-path tracker learned, so that
the dead reckoning of a detour does not drift by that much.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.agv.kinematics import body_motion


@dataclass(frozen=True, slots=True)
class OdoPose:
    x_m: float
    y_m: float
    heading_rad: float


class Odometry:
    def __init__(self, wheel_radius_m: float, wheelbase_m: float) -> None:
        self.r = wheel_radius_m
        self.b = wheelbase_m
        self.x = self.y = self.heading = 0.0
        self.travel_m = 0.0
        self.speed_m_s = 0.0
        self.rate_rad_s = 0.0
        self.curvature_bias_1_m = 0.0
        self._last: tuple[float, float] | None = None

    @property
    def pose(self) -> OdoPose:
        return OdoPose(self.x, self.y, self.heading)

    def update(self, left_rad: float, right_rad: float, dt_s: float) -> float:
        """Integrate to the new wheel angles; returns the signed distance of this step."""
        if self._last is None:
            self._last = (left_rad, right_rad)
            return 0.0
        dl = (left_rad - self._last[0]) * self.r
        dr = (right_rad - self._last[1]) * self.r
        self._last = (left_rad, right_rad)
        ds, dth_wheels = body_motion(dl, dr, self.b)
        dth = dth_wheels + self.curvature_bias_1_m * ds
        mid = self.heading + 0.5 * dth
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.heading += dth
        self.travel_m += ds
        if dt_s > 0:
            self.speed_m_s, self.rate_rad_s = ds / dt_s, dth / dt_s
        return ds


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
