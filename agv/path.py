"""Guide-path geometry: a chain of straight lines and circular arcs, by arc length.

The path starts at ``(0, 0)`` heading along +x. ``s`` is the arc length from the start
(metres, the same coordinate as the code track: cell ``k`` covers ``[k q, (k+1) q)``);
the lateral offset ``n`` is positive to the left of the direction of increasing ``s``.
A closed path wraps ``s`` modulo its length. Shapes used by the simulation and the
navigator (both need the same map):

* ``line``: one straight line;
* ``bend``: straight, a 90-degree left arc of radius ``radius_m``, straight (equal halves);
* ``stadium``: closed: straight, half circle, straight, half circle (``radius_m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SHAPES = ("line", "bend", "stadium")


@dataclass(frozen=True, slots=True)
class Primitive:
    """A line (``curvature_1_m`` 0) or arc from ``(x0_m, y0_m)`` at ``heading0_rad``."""

    s0_m: float
    length_m: float
    x0_m: float
    y0_m: float
    heading0_rad: float
    curvature_1_m: float

    def pose(self, u_m: float) -> tuple[float, float, float]:
        """Point and heading at ``u_m`` metres into the primitive."""
        k, h0 = self.curvature_1_m, self.heading0_rad
        if k == 0.0:
            return (self.x0_m + u_m * math.cos(h0), self.y0_m + u_m * math.sin(h0), h0)
        h = h0 + k * u_m
        return (self.x0_m + (math.sin(h) - math.sin(h0)) / k,
                self.y0_m - (math.cos(h) - math.cos(h0)) / k, h)

    def project(self, x: float, y: float) -> tuple[float, float, float]:
        """``(u, n, distance)``: unclamped local arc length, lateral offset, distance
        to the nearest point of the primitive (clamped to its ends)."""
        k, h0 = self.curvature_1_m, self.heading0_rad
        if k == 0.0:
            c, s = math.cos(h0), math.sin(h0)
            dx, dy = x - self.x0_m, y - self.y0_m
            u = dx * c + dy * s
            n = dy * c - dx * s
            over = u - self.length_m if u > self.length_m else (-u if u < 0.0 else 0.0)
            return u, n, math.hypot(over, n)
        r = 1.0 / abs(k)
        side = 1.0 if k > 0 else -1.0
        cx = self.x0_m - side * r * math.sin(h0)
        cy = self.y0_m + side * r * math.cos(h0)
        dx, dy = x - cx, y - cy
        rho = math.hypot(dx, dy)
        phi0 = math.atan2(self.y0_m - cy, self.x0_m - cx)
        dphi = side * (math.atan2(dy, dx) - phi0)
        sweep = self.length_m / r
        dphi = (dphi + math.pi - sweep / 2) % (2 * math.pi) - math.pi + sweep / 2
        u = dphi * r
        n = side * (r - rho)
        if 0.0 <= u <= self.length_m:
            return u, n, abs(n)
        ex, ey, _ = self.pose(0.0 if u < 0.0 else self.length_m)
        return u, n, math.hypot(x - ex, y - ey)


@dataclass(frozen=True)
class GuidePath:
    """The chain of primitives; ``closed`` paths end where they start."""

    primitives: tuple[Primitive, ...]
    closed: bool

    @property
    def length_m(self) -> float:
        last = self.primitives[-1]
        return last.s0_m + last.length_m

    def _find(self, s_m: float) -> tuple[Primitive, float]:
        if self.closed:
            s_m %= self.length_m
        for p in self.primitives:
            if s_m < p.s0_m + p.length_m:
                return p, s_m - p.s0_m
        last = self.primitives[-1]
        return last, s_m - last.s0_m

    def pose_at(self, s_m: float) -> tuple[float, float, float]:
        """``(x, y, heading)`` at arc length ``s_m`` (open paths extend straight)."""
        if not self.closed and s_m < 0.0:
            first = self.primitives[0]
            x, y, h = first.pose(0.0)
            return x + s_m * math.cos(h), y + s_m * math.sin(h), h
        p, u = self._find(s_m)
        if u > p.length_m:
            x, y, h = p.pose(p.length_m)
            extra = u - p.length_m
            return x + extra * math.cos(h), y + extra * math.sin(h), h
        return p.pose(u)

    def curvature_at(self, s_m: float) -> float:
        p, u = self._find(s_m)
        return p.curvature_1_m if 0.0 <= u <= p.length_m else 0.0

    def project(self, x: float, y: float) -> tuple[float, float, float]:
        """``(s, n, distance)`` of the nearest point; on an open path ``s`` runs past the
        ends (below 0 or above the length) when the point lies beyond them."""
        best: tuple[float, float, float] | None = None
        for p in self.primitives:
            u, n, d = p.project(x, y)
            if best is None or d < best[2]:
                best = (p.s0_m + u, n, d)
        assert best is not None
        s, n, d = best
        if self.closed:
            s %= self.length_m
        return s, n, d


def build_path(shape: str, length_m: float, closed: bool, radius_m: float = 1.0) -> GuidePath:
    """The path of ``shape`` (see module doc) with total length ``length_m``."""
    if shape not in SHAPES:
        raise ValueError(f"shape={shape!r} must be one of {list(SHAPES)}")
    if not (math.isfinite(radius_m) and radius_m > 0):
        raise ValueError(f"radius_m={radius_m} must be a positive radius in metres")
    if closed != (shape == "stadium"):
        raise ValueError(f"shape={shape!r} does not fit a {'closed' if closed else 'open'} "
                         "track: use 'stadium' for a loop, 'line' or 'bend' for an open track")
    half_turn = math.pi * radius_m
    if shape == "line":
        parts = [(length_m, 0.0)]
    elif shape == "bend":
        straight = (length_m - half_turn / 2) / 2
        if straight < 0.5:
            raise ValueError(f"bend of radius_m={radius_m} needs length_m >= "
                             f"{half_turn / 2 + 1:.3f}; got {length_m}")
        parts = [(straight, 0.0), (half_turn / 2, 1 / radius_m), (straight, 0.0)]
    else:
        straight = (length_m - 2 * half_turn) / 2
        if straight < 0.0:
            raise ValueError(f"stadium of radius_m={radius_m} needs length_m >= "
                             f"{2 * half_turn:.3f}; got {length_m}: reduce radius_m")
        parts = [(straight, 0.0), (half_turn, 1 / radius_m), (straight, 0.0),
                 (half_turn, 1 / radius_m)]
    prims: list[Primitive] = []
    x = y = h = s = 0.0
    for length, k in parts:
        if length <= 0.0:
            continue
        p = Primitive(s, length, x, y, h, k)
        prims.append(p)
        x, y, h = p.pose(length)
        s += length
    return GuidePath(tuple(prims), closed)
