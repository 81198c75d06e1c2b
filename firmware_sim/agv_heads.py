"""The four reading heads as the drive electronics see them.

Each head is a light spot over the floor (agv_world.World.coverage gives its covered
fraction of the guide-path, code and sync tracks). Per track the drive adds Gaussian
noise (``noise_std``, seeded) to the fraction and thresholds it with hysteresis (level 1
above ``on_fraction``, 0 below ``off_fraction``, unchanged between). At every change of
head k's sync level the drive counts an edge for head k (mod ``agv.heads.EDGE_MODULO``)
and latches the code level of head k's partner (the head mirrored across the bar) into the
partner's ``code_latched``: the sync head clocks the code head beside it, in either
orientation. ``samples()`` returns ``agv.heads.HeadSample``s, the one type of a head sample
from here to the navigator.
"""

from __future__ import annotations

import math
import random

from rtloop.agv.heads import EDGE_MODULO, HeadSample
from rtloop.agv.vehicle import HeadLayout
from rtloop.firmware_sim.agv_world import World


class ReadingHeads:
    """Levels, latches and edge counters of the four heads."""

    def __init__(self, layout: HeadLayout, world: World, noise_std: float = 0.0,
                 seed: int = 0) -> None:
        if not (math.isfinite(noise_std) and 0.0 <= noise_std <= 0.3):
            raise ValueError(f"noise_std={noise_std} must be in 0..0.3 (covered fraction)")
        self.layout = layout
        self.world = world
        self.noise_std = noise_std
        self._rng = random.Random(seed + 7919)
        self._rho = layout.spot_diameter_m / 2
        self._on, self._off = layout.on_fraction, layout.off_fraction
        self._levels = [[0, 0, 0] for _ in layout.heads]
        self._latched = [0] * len(layout.heads)
        self._edges = [0] * len(layout.heads)
        self._true_edges = [0] * len(layout.heads)
        self._partner = [layout.partner(i) for i in range(len(layout.heads))]
        self._offsets = [(h.x_m, h.y_m) for h in layout.heads]

    def head_points(self, x: float, y: float, heading: float) -> list[tuple[float, float]]:
        c, s = math.cos(heading), math.sin(heading)
        return [(x + hx * c - hy * s, y + hx * s + hy * c) for hx, hy in self._offsets]

    def update(self, x: float, y: float, heading: float) -> None:
        """Sample the floor under every head once (one drive sampling instant)."""
        noise, rng = self.noise_std, self._rng
        on, off = self._on, self._off
        for i, (hx, hy) in enumerate(self.head_points(x, y, heading)):
            fr = self.world.coverage(hx, hy, self._rho)
            lv = self._levels[i]
            for t in range(3):
                f = fr[t] + (rng.gauss(0.0, noise) if noise else 0.0)
                if lv[t]:
                    if f < off:
                        lv[t] = 0
                        if t == 2:
                            self._edge(i)
                elif f > on:
                    lv[t] = 1
                    if t == 2:
                        self._edge(i)

    def _edge(self, i: int) -> None:
        self._edges[i] = (self._edges[i] + 1) % EDGE_MODULO
        p = self._partner[i]
        if p is not None:
            self._latched[p] = self._levels[p][1]

    def samples(self) -> tuple[HeadSample, ...]:
        """The four heads now, as the drive reports them (and READING_HEADS carries them)."""
        return tuple(HeadSample(lv[0], lv[1], lv[2], self._latched[i], self._edges[i])
                     for i, lv in enumerate(self._levels))
