"""An encoded guide-path: code cells from ranges of one m-sequence, and its lookup table.

Geometry (the law every reader of the tape relies on): with the head at distance
``x`` metres along a segment and cells of length ``q``, the code level is the bit of
cell ``floor(x / q)`` and the sync level is ``floor(x / q + 1/2) mod 2``. Sync edges
therefore fall at mid-cell, ``x = (k + 1/2) q``, and the edge there (rising or
falling, in either direction) clocks the bit of cell ``k``.

Cells are numbered along the track: segment 0 first, then segment 1, and so on.
Segment ``i`` prints the m-sequence bits ``s(seq_start) .. s(seq_start + cells - 1)``.
A window (n consecutive cells) identifies its lowest cell only if it lies wholly on
one segment; on a closed loop (one segment) windows wrap around. Windows that
straddle a junction between segments are not in the lookup table, so they never
decode to a position on any segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from rtloop.agv.lfsr import Bits, Lfsr, Words, windows

NOT_ON_TRACK = -1
TABLE_CHUNK = 1 << 16


@dataclass(frozen=True)
class Segment:
    """Cells ``first_cell .. first_cell + cells - 1`` print ``s(seq_start ..)``."""

    name: str
    seq_start: int
    cells: int
    first_cell: int


@dataclass(frozen=True)
class Location:
    """Where a track cell is: segment, cell offset in it, metres to the cell centre."""

    segment: int
    name: str
    offset: int
    metres: float


@dataclass(frozen=True)
class Track:
    """A guide-path code track. Validated at construction (ValueError naming the field).

    ``junctions`` lists ``(a, b)``: the end of segment ``a`` joins the start of ``b``.
    A closed loop has one segment, an even number of cells (so the sync square wave
    closes on itself) and wraps from its last cell to cell 0.
    """

    lfsr: Lfsr
    q_m: float
    segments: tuple[Segment, ...]
    closed: bool = False
    junctions: tuple[tuple[int, int], ...] = field(default=())

    def __post_init__(self) -> None:
        n = self.lfsr.n
        if not (math.isfinite(self.q_m) and self.q_m > 0):
            raise ValueError(f"q_m={self.q_m} must be a positive cell length in metres")
        if not self.segments:
            raise ValueError("segments is empty; a track needs at least one segment")
        next_cell, used = 0, []
        for seg in self.segments:
            if seg.first_cell != next_cell:
                raise ValueError(
                    f"segment {seg.name!r} has first_cell={seg.first_cell}; segments must "
                    f"be numbered contiguously, expected {next_cell}"
                )
            if seg.cells < n:
                raise ValueError(
                    f"segment {seg.name!r} has {seg.cells} cells; it needs at least n={n}"
                )
            if seg.seq_start < 0 or seg.seq_start + seg.cells > self.lfsr.period + n - 1:
                raise ValueError(
                    f"segment {seg.name!r} uses sequence range {seg.seq_start}.."
                    f"{seg.seq_start + seg.cells - 1}; it must lie in 0..{self.lfsr.period + n - 2}"
                )
            used.append((seg.seq_start, seg.seq_start + seg.cells))
            next_cell += seg.cells
        used.sort()
        for (_, end), (start, _) in zip(used, used[1:]):
            if start < end:
                raise ValueError("segments use overlapping sequence ranges; make them disjoint")
        if self.closed and (len(self.segments) != 1 or self.cells % 2):
            raise ValueError(
                f"closed loop with {len(self.segments)} segment(s) and {self.cells} cells: a "
                "loop must be one segment with an even number of cells; adjust length or q_m"
            )
        for a, b in self.junctions:
            if not (0 <= a < len(self.segments) and 0 <= b < len(self.segments)):
                raise ValueError(
                    f"junction ({a}, {b}) names a segment outside 0..{len(self.segments) - 1}"
                )

    @property
    def n(self) -> int:
        return self.lfsr.n

    @property
    def cells(self) -> int:
        return sum(seg.cells for seg in self.segments)

    @property
    def length_m(self) -> float:
        return self.cells * self.q_m

    @cached_property
    def code(self) -> Bits:
        """Code bit of every track cell, cell 0 first (uint8)."""
        top = max(seg.seq_start + seg.cells for seg in self.segments)
        s = self.lfsr.sequence(top)
        return np.concatenate([s[seg.seq_start:seg.seq_start + seg.cells] for seg in self.segments])

    def segment_windows(self, index: int) -> Words:
        """Windows lying wholly on segment ``index`` (wrapping on a loop), lowest cell first."""
        seg = self.segments[index]
        bits = self.code[seg.first_cell:seg.first_cell + seg.cells]
        if self.closed:
            bits = np.concatenate((bits, bits[:self.n - 1]))
        return windows(bits, self.n)

    @cached_property
    def lookup_table(self) -> npt.NDArray[np.int32]:
        """Flat table of ``2**n`` int32: window -> its lowest track cell, or NOT_ON_TRACK.

        Filled in chunks of TABLE_CHUNK windows so the build needs little more memory
        than the table itself. Raises ValueError if a window is printed twice.
        """
        n = self.n
        table = np.full(1 << n, NOT_ON_TRACK, dtype=np.int32)
        expected = 0
        for seg in self.segments:
            bits = self.code[seg.first_cell:seg.first_cell + seg.cells]
            if self.closed:
                bits = np.concatenate((bits, bits[:n - 1]))
            count = len(bits) - n + 1
            expected += count
            for c0 in range(0, count, TABLE_CHUNK):
                c1 = min(count, c0 + TABLE_CHUNK)
                table[windows(bits[c0:c1 + n - 1], n)] = np.arange(
                    seg.first_cell + c0, seg.first_cell + c1, dtype=np.int32)
        if np.count_nonzero(table != NOT_ON_TRACK) != expected:  # a repeat overwrote an entry
            raise ValueError(
                "the track prints some window twice, so it is ambiguous: use disjoint "
                "sequence ranges within one period, or a larger n"
            )
        return table

    def junction_windows(self, a: int, b: int) -> Words:
        """The n - 1 windows straddling the junction from segment ``a``'s end to ``b``'s start."""
        sa, sb = self.segments[a], self.segments[b]
        tail = self.code[sa.first_cell + sa.cells - (self.n - 1):sa.first_cell + sa.cells]
        head = self.code[sb.first_cell:sb.first_cell + self.n - 1]
        return windows(np.concatenate((tail, head)), self.n)

    def junction_conflicts(self) -> list[tuple[int, int]]:
        """Junctions any of whose straddling windows decode to a cell on the track."""
        return [
            (a, b) for a, b in self.junctions
            if np.any(self.lookup_table[self.junction_windows(a, b)] != NOT_ON_TRACK)
        ]

    def window_at(self, cell: int) -> int:
        """The window whose lowest cell is ``cell`` (must lie wholly on one segment)."""
        seg = self.locate(cell)
        if not self.closed and seg.offset + self.n > self.segments[seg.segment].cells:
            raise ValueError(
                f"cell {cell}: the window of n={self.n} cells from it runs off segment "
                f"{seg.name!r}; use a cell <= {self.segments[seg.segment].first_cell}"
                f" + {self.segments[seg.segment].cells - self.n}"
            )
        idx = (cell + np.arange(self.n)) % self.cells if self.closed else cell + np.arange(self.n)
        return int(sum(int(self.code[c]) << i for i, c in enumerate(idx)))

    def decode_window(self, window: int) -> int | None:
        """Lowest track cell of ``window``, or None when it is not printed on the track."""
        cell = int(self.lookup_table[window])
        return None if cell == NOT_ON_TRACK else cell

    def locate(self, cell: int) -> Location:
        """Map a track cell to (segment, offset, metres to the cell centre)."""
        if not 0 <= cell < self.cells:
            raise ValueError(f"cell {cell} is outside the track; valid cells are "
                             f"0..{self.cells - 1}")
        for i, seg in enumerate(self.segments):
            if cell < seg.first_cell + seg.cells:
                off = cell - seg.first_cell
                return Location(i, seg.name, off, (off + 0.5) * self.q_m)
        raise AssertionError("unreachable: cell checked against the track length")

    def cell_of_sequence_position(self, p: int) -> int | None:
        """Track cell printing m-sequence position ``p``, or None if no segment uses it."""
        for seg in self.segments:
            if seg.seq_start <= p < seg.seq_start + seg.cells:
                return seg.first_cell + p - seg.seq_start
        return None

    def code_level(self, cell: int) -> int:
        """Code bit of a cell; cells off an open track read 0 (no ink)."""
        if self.closed:
            return int(self.code[cell % self.cells])
        return int(self.code[cell]) if 0 <= cell < self.cells else 0

    def levels_at(self, x_m: float) -> tuple[int, int]:
        """``(sync, code)`` levels of a head at ``x_m`` metres along the track (see module doc)."""
        u = x_m / self.q_m
        return math.floor(u + 0.5) % 2, self.code_level(math.floor(u))

