"""Printable artwork: SVG tiles at 1:1 scale (user units are millimetres).

Each tile shows, along one segment, the guide-path band, the code track (a black
cell is a 1) and the sync track (black where ``floor(x/q + 1/2)`` is odd, so its
edges fall at mid-cell), registration crosses at both ends (a tile's end cross
overlays the next tile's start cross), the tile number and the position in metres
from the segment start printed at every whole metre. Pure: returns SVG text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.agv.track import Track

MARGIN_MM = 12.0
GAP_MM = 4.0


@dataclass(frozen=True)
class ArtworkStyle:
    """Band widths in mm and the tile length in metres (default fits A4 landscape)."""

    tile_length_m: float = 0.25
    guide_mm: float = 20.0
    code_mm: float = 10.0
    sync_mm: float = 10.0

    def __post_init__(self) -> None:
        for name in ("tile_length_m", "guide_mm", "code_mm", "sync_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value} must be a positive number")


def _rect(x: float, y: float, w: float, h: float) -> str:
    return f'<rect x="{x:.3f}" y="{y:.3f}" width="{w:.3f}" height="{h:.3f}"/>'


def _cross(x: float, y: float) -> str:
    return (f'<path d="M{x - 4:.3f} {y:.3f}H{x + 4:.3f}M{x:.3f} {y - 4:.3f}V{y + 4:.3f}" '
            'stroke="black" stroke-width="0.2" fill="none"/>'
            f'<circle cx="{x:.3f}" cy="{y:.3f}" r="2" stroke="black" stroke-width="0.2" '
            'fill="none"/>')


def tile_svg(track: Track, segment: int, tile: int, style: ArtworkStyle) -> str:
    """SVG of tile number ``tile`` (0-based) of ``segment``."""
    seg = track.segments[segment]
    q_mm = track.q_m * 1000.0
    per_tile = max(1, round(style.tile_length_m / track.q_m))
    c0 = tile * per_tile
    c1 = min(seg.cells, c0 + per_tile)
    if not 0 <= c0 < seg.cells:
        raise ValueError(f"tile={tile} is outside segment {seg.name!r} "
                         f"(0..{math.ceil(seg.cells / per_tile) - 1})")
    length_mm = (c1 - c0) * q_mm
    width = length_mm + 2 * MARGIN_MM
    y_guide = MARGIN_MM
    y_code = y_guide + style.guide_mm + GAP_MM
    y_sync = y_code + style.code_mm + GAP_MM
    y_text = y_sync + style.sync_mm + GAP_MM
    height = y_text + 14.0 + MARGIN_MM / 2

    def x_of(cell: float) -> float:
        return MARGIN_MM + (cell - c0) * q_mm

    parts = [_rect(x_of(c0), y_guide, length_mm, style.guide_mm)]
    code = track.code[seg.first_cell:seg.first_cell + seg.cells]
    c = c0
    while c < c1:  # runs of ones as single rectangles
        if code[c]:
            end = c
            while end < c1 and code[end]:
                end += 1
            parts.append(_rect(x_of(c), y_code, (end - c) * q_mm, style.code_mm))
            c = end
        else:
            c += 1
    first_odd = 2 * math.floor((c0 - 0.5) / 2) + 0.5  # sync is 1 on [2m + 1/2, 2m + 3/2)
    u = first_odd
    while u < c1:
        lo, hi = max(u, c0), min(u + 1, c1)
        if hi > lo:
            parts.append(_rect(x_of(lo), y_sync, (hi - lo) * q_mm, style.sync_mm))
        u += 2
    for x in (x_of(c0), x_of(c1)):
        parts += [_cross(x, MARGIN_MM / 2), _cross(x, y_text + 10)]
    m_first = math.ceil(c0 * track.q_m - 1e-9)
    m = m_first
    while m < c1 * track.q_m - 1e-9:
        xm = MARGIN_MM + (m / track.q_m - c0) * q_mm
        parts.append(f'<path d="M{xm:.3f} {y_sync + style.sync_mm:.3f}V{y_text + 2:.3f}" '
                     'stroke="black" stroke-width="0.3"/>')
        parts.append(f'<text x="{xm + 1:.3f}" y="{y_text + 5:.3f}" font-size="4">{m} m</text>')
        m += 1
    label = (f"segment {seg.name} tile {tile + 1}/{math.ceil(seg.cells / per_tile)} "
             f"cells {seg.first_cell + c0}..{seg.first_cell + c1 - 1} q={q_mm:g} mm n={track.n}")
    parts.append(f'<text x="{MARGIN_MM:.3f}" y="{y_text + 12:.3f}" font-size="3">{label}</text>')
    body = "\n".join(parts)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.3f}mm" '
            f'height="{height:.3f}mm" viewBox="0 0 {width:.3f} {height:.3f}">\n'
            f'<rect width="100%" height="100%" fill="white"/>\n<g fill="black">\n{body}\n</g>\n'
            '</svg>\n')


def all_tiles(track: Track, style: ArtworkStyle | None = None) -> list[tuple[str, str]]:
    """``(file name, svg)`` for every tile of every segment, in track order."""
    style = style or ArtworkStyle()
    per_tile = max(1, round(style.tile_length_m / track.q_m))
    out = []
    for i, seg in enumerate(track.segments):
        for t in range(math.ceil(seg.cells / per_tile)):
            out.append((f"tile_{seg.name}_{t + 1:04d}.svg", tile_svg(track, i, t, style)))
    return out
