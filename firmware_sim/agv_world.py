"""The AGV's world: the guide-path with its code and sync tracks, and obstacles.

The tracks are printed from a track manifest (agv.track.Track) along a GuidePath (lines
and arcs): cell ``k`` covers ``s`` in ``[k q, (k+1) q)``; the code track is inked where
the cell's bit is 1, the sync track where ``floor(s/q + 1/2)`` is odd (agv.track's law).
On an open track nothing is printed outside ``0 <= s <= length``.

Light-spot coverage: a head is a disc of radius ``rho``; the covered fraction of a strip
is computed in the path frame as the product of the disc's lateral fraction (the part of
the disc between the strip edges) and its longitudinal fraction (the part over inked
intervals along ``s``). The product is exact whenever either factor is 0 or 1 (the usual
case: heads sit well inside or well outside a strip) and a close approximation at a
corner of a cell.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.agv.path import GuidePath
from rtloop.agv.track import Track
from rtloop.agv.vehicle import TapeGeometry


@dataclass(frozen=True)
class Obstacle:
    """A round obstacle of ``radius_m`` centred at ``(x_m, y_m)``."""

    x_m: float
    y_m: float
    radius_m: float


def disc_fraction_below(u: float, rho: float) -> float:
    """Fraction of a disc of radius ``rho`` (centred at 0) with coordinate below ``u``."""
    if u <= -rho:
        return 0.0
    if u >= rho:
        return 1.0
    t = u / rho
    return 0.5 + (t * math.sqrt(1.0 - t * t) + math.asin(t)) / math.pi


class World:
    """Path, printed tracks and obstacles; answers what a spot at (x, y) covers."""

    def __init__(self, path: GuidePath, track: Track, tape: TapeGeometry,
                 obstacles: tuple[Obstacle, ...] = ()) -> None:
        if abs(path.length_m - track.length_m) > 1e-6:
            raise ValueError(f"path length {path.length_m:.6f} m differs from the track's "
                             f"{track.length_m:.6f} m; build the path from the track length")
        if path.closed != track.closed:
            raise ValueError("the path is closed but the track is not (or the reverse)")
        self.path = path
        self.track = track
        self.tape = tape
        self.obstacles = obstacles
        self._code = [int(b) for b in track.code]
        self._q = track.q_m
        self._len = track.length_m
        half = max(abs(tape.code_offset_m) + tape.code_width_m,
                   abs(tape.sync_offset_m) + tape.sync_width_m)
        self._reach = half

    def obstacle_on_path(self, s_m: float, radius_m: float) -> Obstacle:
        x, y, _ = self.path.pose_at(s_m)
        return Obstacle(x, y, radius_m)

    def coverage(self, x: float, y: float, rho: float) -> tuple[float, float, float]:
        """Covered fractions (guide, code, sync) of a spot of radius ``rho`` at (x, y)."""
        s, n, d = self.path.project(x, y)
        if d > self._reach + rho:
            return 0.0, 0.0, 0.0
        t = self.tape
        lat_g = self._lateral(n, 0.0, t.guide_width_m, rho)
        lat_c = self._lateral(n, t.code_offset_m, t.code_width_m, rho)
        lat_s = self._lateral(n, t.sync_offset_m, t.sync_width_m, rho)
        guide = lat_g * self._long_guide(s, rho) if lat_g else 0.0
        code = lat_c * self._long_code(s, rho) if lat_c else 0.0
        sync = lat_s * self._long_sync(s, rho) if lat_s else 0.0
        return guide, code, sync

    @staticmethod
    def _lateral(n: float, centre: float, width: float, rho: float) -> float:
        u = n - centre
        return disc_fraction_below(width / 2 - u, rho) - disc_fraction_below(-width / 2 - u, rho)

    def _clip(self, lo: float, hi: float) -> tuple[float, float]:
        if self.track.closed:
            return lo, hi
        return max(lo, 0.0), min(hi, self._len)

    def _interval(self, s: float, lo: float, hi: float, rho: float) -> float:
        lo, hi = self._clip(lo, hi)
        if hi <= lo:
            return 0.0
        return disc_fraction_below(hi - s, rho) - disc_fraction_below(lo - s, rho)

    def _long_guide(self, s: float, rho: float) -> float:
        if self.track.closed:
            return 1.0
        return self._interval(s, 0.0, self._len, rho)

    def _long_code(self, s: float, rho: float) -> float:
        q, cells, total = self._q, len(self._code), 0.0
        for k in range(math.floor((s - rho) / q), math.floor((s + rho) / q) + 1):
            if self.track.closed:
                bit = self._code[k % cells]
            else:
                bit = self._code[k] if 0 <= k < cells else 0
            if bit:
                total += self._interval(s, k * q, (k + 1) * q, rho)
        return total

    def _long_sync(self, s: float, rho: float) -> float:
        q, total = self._q, 0.0
        for j in range(math.floor((s - rho) / q + 0.5), math.floor((s + rho) / q + 0.5) + 1):
            if j % 2:
                total += self._interval(s, (j - 0.5) * q, (j + 0.5) * q, rho)
        return total

    def range_ahead(self, x: float, y: float, heading: float, max_m: float) -> float:
        """Distance along the ray from (x, y) to the first obstacle, or ``max_m``."""
        c, s = math.cos(heading), math.sin(heading)
        best = max_m
        for ob in self.obstacles:
            dx, dy = ob.x_m - x, ob.y_m - y
            along = dx * c + dy * s
            perp2 = dx * dx + dy * dy - along * along
            r2 = ob.radius_m * ob.radius_m
            if along <= 0.0 or perp2 > r2:
                continue
            hit = along - math.sqrt(r2 - perp2)
            if 0.0 <= hit < best:
                best = hit
        return best

    def collides(self, x: float, y: float, body_radius_m: float) -> bool:
        return any(math.hypot(ob.x_m - x, ob.y_m - y) < ob.radius_m + body_radius_m
                   for ob in self.obstacles)
