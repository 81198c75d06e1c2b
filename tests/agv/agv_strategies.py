"""Shared hypothesis strategies and walk simulators for the agv tests.

Walk model (edge level): the head sits between two sync edges; gap ``j`` means
``(j - 1/2) q < x < (j + 1/2) q``. Moving +1 crosses the edge at ``(j + 1/2) q`` and
clocks cell ``j``; moving -1 crosses ``(j - 1/2) q`` and clocks cell ``j - 1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from rtloop.agv.design import candidate_polynomials
from rtloop.agv.layout import build_track
from rtloop.agv.lfsr import Lfsr, taps_from_poly
from rtloop.agv.track import Track

small_degrees = st.integers(min_value=4, max_value=9)


@st.composite
def lfsrs(draw: st.DrawFn, min_n: int = 2, max_n: int = 12) -> Lfsr:
    n = draw(st.integers(min_value=min_n, max_value=max_n))
    polys = candidate_polynomials(n, 6)
    return Lfsr(draw(st.sampled_from(polys)), draw(st.integers(1, (1 << n) - 1)))


@st.composite
def tracks(draw: st.DrawFn, kinds: tuple[str, ...] = ("open", "closed", "segments")) -> Track:
    """Small tracks of every kind, with random primitive polynomials."""
    kind = draw(st.sampled_from(kinds))
    n = draw(small_degrees)
    taps = taps_from_poly(draw(st.sampled_from(candidate_polynomials(n, 4))))
    period = (1 << n) - 1
    q = 0.01
    if kind == "open":
        cells = draw(st.integers(min_value=2 * n + 2, max_value=period + n - 1))
        return build_track([cells * q], q, poly=taps)
    if kind == "closed":
        cells = 2 * draw(st.integers(min_value=n + 1, max_value=period // 2))
        try:
            return build_track([cells * q], q, poly=taps, closed=True)
        except ValueError:  # no start of this polynomial closes uniquely: let n grow
            return build_track([cells * q], q, closed=True)
    count = draw(st.integers(min_value=2, max_value=3))
    lengths = draw(st.lists(st.integers(2 * n + 2, 6 * n), min_size=count, max_size=count))
    # a branch layout: segment 0 joins every other segment at both ends; n grows as needed
    junctions = [(0, i) for i in range(1, count)] + [(i, 0) for i in range(1, count)]
    return build_track([c * q for c in lengths], q, junctions=junctions)


@dataclass(frozen=True)
class Walk:
    """Edges of a walk: clocked cells (truth), directions and code bits."""

    cells: list[int]
    directions: list[int]
    bits: list[int]


def walk_from_moves(track: Track, start_gap: int, moves: list[int], bounce: bool = False) -> Walk:
    """Apply moves of +/-1; a move off an open track turns the head around instead
    (with ``bounce``, all later moves are mirrored too, so the head shuttles)."""
    j, cells, dirs = start_gap, [], []
    n_cells = track.cells
    sign = 1
    for move in moves:
        d = move * sign
        if not track.closed and ((d == 1 and j >= n_cells) or (d == -1 and j <= 0)):
            d = -d
            if bounce:
                sign = -sign
        if d == 1:
            cells.append(j % n_cells if track.closed else j)
            j += 1
        else:
            j -= 1
            cells.append(j % n_cells if track.closed else j)
        dirs.append(d)
    return Walk(cells, dirs, [track.code_level(c) for c in cells])


@st.composite
def segment_moves(draw: st.DrawFn, max_runs: int = 12, max_run: int = 60) -> list[int]:
    """Runs of constant direction (random speed is irrelevant at the edge level)."""
    runs = draw(st.lists(st.tuples(st.sampled_from([1, -1]), st.integers(1, max_run)),
                         min_size=1, max_size=max_runs))
    return [d for d, length in runs for _ in range(length)]


def single_segment_gap(track: Track, seg: int, frac: float) -> int:
    s = track.segments[seg]
    return s.first_cell + int(frac * (s.cells - 1))


@st.composite
def walks(draw: st.DrawFn, track: Track, min_len: int = 0) -> Walk:
    """A walk staying on one segment (junction crossings are a separate test)."""
    moves = draw(segment_moves())
    moves = [1] * min_len + moves
    seg = draw(st.integers(0, len(track.segments) - 1))
    sub = track if len(track.segments) == 1 else _segment_as_track(track, seg)
    start = draw(st.integers(0, sub.cells))
    w = walk_from_moves(sub, start, moves)
    base = track.segments[seg].first_cell
    return Walk([c + base for c in w.cells], w.directions, w.bits)


def _segment_as_track(track: Track, seg: int) -> Track:
    from rtloop.agv.track import Segment

    s = track.segments[seg]
    return Track(track.lfsr, track.q_m, (Segment(s.name, s.seq_start, s.cells, 0),))


def sample_walk(track: Track, x0_m: float, velocities: list[float]) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """Sample levels along x(t); returns sync, code, direction and (sample, true cell)
    for every sample at which an edge was crossed (the edge geometry of agv.track)."""
    q = track.q_m
    x = x0_m
    sync, code, direction, truth = [], [], [], []
    d = 1
    prev_x = x
    for i, v in enumerate([0.0, *velocities]):
        x = x + v
        if v:
            d = 1 if v > 0 else -1
        s, c = track.levels_at(x)
        if i and s != sync[-1]:
            cell = int(np.floor(max(prev_x, x) / q - 0.5))
            truth.append((i, cell % track.cells if track.closed else cell))
        sync.append(s)
        code.append(c)
        direction.append(d)
        prev_x = x
    return np.array(sync), np.array(code), np.array(direction), truth
