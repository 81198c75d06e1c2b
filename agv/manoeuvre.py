"""Odometric manoeuvres: the obstacle detour and the alignment fit of Figs. 7-8.

Detour (planned when the obstacle is seen, in the odometric frame): side-step by
``offset_m`` to side ``side`` (+1 left), drive parallel to the path past the obstacle to
beside the rejoin point ``T``, then face the path at ``T`` squarely. ``T`` and the path
direction there come from the track map when the position was LOCKED at the start of
the detour, otherwise the path is assumed straight ahead.

Alignment fit: creeping straight across the tape, head ``i`` (at ``(x_i, y_i)`` on the
vehicle) is over the tape centre-line at travel ``d_i = X0 - x_i + y_i tan(beta)``; the
least-squares line through ``(y_i, d_i + x_i)`` gives the travel ``X0`` at which the bar
centre is on the line and the angle ``beta`` the bar makes with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Step:
    """``kind``: 'brake', 'turn_to' (heading_rad) or 'drive_to' (x_m, y_m)."""

    kind: str
    x_m: float = 0.0
    y_m: float = 0.0
    heading_rad: float = 0.0


@dataclass(frozen=True)
class DetourPlan:
    steps: tuple[Step, ...]
    seek_heading_rad: float
    rejoin_x_m: float
    rejoin_y_m: float
    path_heading_rad: float  # travel direction along the path at T (odometric frame)
    side: int


def plan_detour(x0: float, y0: float, h0: float, side: int, offset_m: float,
                tx: float, ty: float, path_heading: float) -> DetourPlan:
    """Detour from pose ``(x0, y0, h0)`` to the rejoin point ``(tx, ty)`` (odometric frame)."""
    if side not in (1, -1):
        raise ValueError(f"side={side!r} must be +1 (left) or -1 (right)")
    nx, ny = -math.sin(h0) * side, math.cos(h0) * side
    ax, ay = x0 + offset_m * nx, y0 + offset_m * ny
    bnx, bny = -math.sin(path_heading) * side, math.cos(path_heading) * side
    bx, by = tx + offset_m * bnx, ty + offset_m * bny
    seek = path_heading - side * math.pi / 2
    steps = (Step("brake"), Step("turn_to", heading_rad=h0 + side * math.pi / 2),
             Step("drive_to", ax, ay), Step("turn_to", heading_rad=math.atan2(by - ay, bx - ax)),
             Step("drive_to", bx, by), Step("turn_to", heading_rad=seek), Step("brake"))
    return DetourPlan(steps, seek, tx, ty, path_heading, side)


def fit_alignment(heads_xy: Sequence[tuple[float, float]], centre_travel_m: Sequence[float]
                  ) -> tuple[float, float]:
    """``(X0, beta)`` from each head's centre-line travel (see module doc)."""
    ys = [y for _, y in heads_xy]
    zs = [d + x for (x, _), d in zip(heads_xy, centre_travel_m)]
    n = len(ys)
    my, mz = sum(ys) / n, sum(zs) / n
    syy = sum((y - my) ** 2 for y in ys)
    if syy <= 0:
        raise ValueError("heads all at the same y: the bar angle cannot be fitted")
    slope = sum((y - my) * (z - mz) for y, z in zip(ys, zs)) / syy
    return mz - slope * my, math.atan(slope)
