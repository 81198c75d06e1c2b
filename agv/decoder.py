"""Serial decoder of the encoded guide-path: a pure streaming state machine.

One head reads the code track and one the sync track; every sync edge clocks the
code bit of the cell whose mid-point it marks (see agv.track). The caller supplies
the direction of travel *along the code* (+1 towards higher cells): an m-sequence
cannot reveal which way the vehicle faces, because every reversed window is also a
valid forward window somewhere else (docs/agv.md explains how the AGV supplies it).

Edge geometry. Consecutive edges are neighbours or the same edge: if the direction
at this edge equals the direction at the previous one, the clocked cell is the
previous cell ``+ direction``; if it differs, the vehicle reversed between them and
crossed the same edge back, so the same cell is clocked again (a re-read).

Register. Bits are kept in physical order (bit ``i`` = cell ``vlo + i`` in the
decoder's own frame); moving +1 a new bit enters at the high end, moving -1 at the
low end. A re-read is compared with the stored bit.

States and transitions (``k`` = look-ahead, default ``n``):

* NO_FIX: nothing clocked yet.
* ACQUIRING: fewer than n bits since the last reset, or the window is not printed
  on the track (e.g. straddling a junction).
* TENTATIVE: the window decodes absolutely; position reported but not trusted.
* LOCKED: every window over a span of ``n + k`` cells decoded to the same frame
  offset, i.e. each continued the previous position by exactly one step.
* LOST: a lock was broken; acts as ACQUIRING until the next TENTATIVE.

Every new window is decoded absolutely with the flat lookup table and must agree
with the current offset. A disagreement, a re-read mismatch or an off-track window
while TENTATIVE/LOCKED resets the register to the bit of this edge alone (every
bit read before the fault was detected is dropped, so none can seed a wrong fix). With
``k >= n`` a span of ``n + k >= 2n`` cells around one flipped, missing or extra bit always
holds n clean consecutive bits on one side, which fixes the offset; so after a single fault
a wrong position is reported LOCKED for fewer than n edges, and the decoder never locks onto
a wrong one.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from rtloop.agv.lfsr import windows
from rtloop.agv.track import NOT_ON_TRACK, Track

NO_POSITION = -1  # position value in batch arrays while there is no fix
CHUNK = 4096  # edges per vectorised block
IntArray = npt.NDArray[np.int64]


class DecoderState(enum.IntEnum):
    """Decoder states; the int values are stable (used in batch arrays)."""

    NO_FIX = 0
    ACQUIRING = 1
    TENTATIVE = 2
    LOCKED = 3
    LOST = 4


class DecoderStatus(NamedTuple):
    """Decoder output after a sample or edge (a NamedTuple: one is built per edge, and it
    costs half of a frozen dataclass).

    ``position`` is the track cell whose bit the latest edge clocked, or None unless
    TENTATIVE or LOCKED; ``edges`` counts sync edges so far (a new edge changes it);
    ``span`` is the number of consecutive cells consistently decoded.
    """

    state: DecoderState
    position: int | None
    edges: int
    span: int


#: the states the per-edge path compares with, as module constants (an enum member read
#: through its class costs four times a global's on Python 3.11)
_TENTATIVE, _LOCKED = DecoderState.TENTATIVE, DecoderState.LOCKED

#: _new(DecoderStatus, (state, position, edges, span)): the status without the NamedTuple's
#: Python-level __new__ (half the cost; the decoder builds one per edge), called directly
#: (through a functools.partial: 30 ns more a call)
_new = tuple.__new__


@dataclass(frozen=True)
class DecoderCounters:
    """Statistics. ``bit_errors``: re-read mismatches and breaks whose offset jumped
    by more than one cell; ``slips``: breaks by exactly one cell (a missed or extra
    edge); ``off_track``: windows not printed on the track while TENTATIVE/LOCKED;
    ``relocks``: LOCKED entered again after the first lock; ``new_bits``: edges that
    shifted a new cell into the register (the rest were re-reads)."""

    edges: int
    new_bits: int
    bit_errors: int
    slips: int
    off_track: int
    locks: int
    relocks: int


def check_direction(direction: int) -> int:
    if direction != 1 and direction != -1:
        raise ValueError(
            f"direction={direction!r} must be +1 (towards higher cells) or -1 (towards lower)"
        )
    return direction


def check_level(name: str, level: int) -> int:
    if level != 0 and level != 1:
        raise ValueError(f"{name}={level!r} must be a level 0 or 1")
    return level


class SerialDecoder:
    """Streaming decoder for one code head clocked by one sync head.

    Args: ``track`` (its lookup table is built once), ``look_ahead`` = k (default n).
    Use ``feed(sync, code, direction)`` per sample, or ``clock_bit(bit, direction)``
    per sync edge from a firmware that latches the code bit at the edge.
    """

    def __init__(self, track: Track, look_ahead: int | None = None) -> None:
        n = track.n
        k = n if look_ahead is None else look_ahead
        if not 0 <= k <= 4 * n:
            raise ValueError(f"look_ahead={look_ahead} must be in 0..{4 * n}; default is n={n}")
        self.track = track
        self.n = n
        self.look_ahead = k
        self._lock_span = n + k
        self._lut = track.lookup_table.tolist()  # list indexing is faster than numpy scalars
        self._wrap = track.cells if track.closed else 0
        self._mask = (1 << n) - 1
        self._last_sync: int | None = None
        self._prev_dir = 0
        self._cur = 0
        self._edges = self._bit_errors = self._slips = self._off_track = 0
        self._locks = self._relocks = 0
        self._rereads = 0  # edges that re-read a cell in the register (new_bits: the rest)
        self._state = DecoderState.NO_FIX
        self._reset_register()
        self._status = DecoderStatus(DecoderState.NO_FIX, None, 0, 0)

    def _reset_register(self) -> None:
        self._bits = 0
        self._len = 0
        self._vlo = 0
        self._offset: int | None = None
        self._span_lo = self._span_hi = 0

    @property
    def status(self) -> DecoderStatus:
        return self._status

    @property
    def counters(self) -> DecoderCounters:
        return DecoderCounters(self._edges, self._edges - self._rereads, self._bit_errors,
                               self._slips,
                               self._off_track, self._locks, self._relocks)

    def feed(self, sync: int, code: int, direction: int) -> DecoderStatus:
        """One sample of the sync and code levels; a sync level change clocks ``code``."""
        if sync == self._last_sync:
            if code != 0 and code != 1:
                check_level("code", code)
            return self._status
        check_level("sync", sync)
        if self._last_sync is None:
            check_level("code", code)
            self._last_sync = sync
            return self._status
        self._last_sync = sync
        return self.clock_bit(code, direction)

    def _fail(self, bit: int) -> None:
        """Drop the fix and every bit read before this edge; keep this edge's ``bit``."""
        self._state = (DecoderState.LOST if self._state in (DecoderState.LOCKED, DecoderState.LOST)
                       else DecoderState.ACQUIRING)
        self._reset_register()
        self._bits, self._len, self._vlo = bit, 1, self._cur

    def clock_bit(self, bit: int, direction: int) -> DecoderStatus:
        """One sync edge crossed moving ``direction`` (+1/-1) that latched code ``bit``."""
        # Runs once per edge: the register fields are read once into locals, and the
        # common case (a new bit whose window continues the fix) is decided and published
        # here, without the detour through _check_window (same results); every other way
        # out is _publish.
        if bit != 0 and bit != 1:
            check_level("bit", bit)
        if direction != 1 and direction != -1:
            check_direction(direction)
        self._edges += 1
        prev, cur = self._prev_dir, self._cur
        if direction == prev or prev == 0:
            cur += direction
            self._cur = cur
        self._prev_dir = direction
        length = self._len
        if length == 0:
            self._bits, self._len, self._vlo = bit, 1, cur
            if self._state is DecoderState.NO_FIX:
                self._state = DecoderState.ACQUIRING
            return self._publish()
        vlo = self._vlo
        rel = cur - vlo
        if 0 <= rel < length:  # re-read of a cell still in the register
            self._rereads += 1
            if (self._bits >> rel) & 1 != bit:
                self._bit_errors += 1
                self._fail(bit)
            return self._publish()
        n = self.n
        if rel == length:  # new bit at the high end
            bits = self._bits | bit << rel
            if length == n:
                bits >>= 1
                vlo += 1
            else:
                self._len = length = length + 1
        else:  # rel == -1: new bit at the low end
            bits = (self._bits << 1 | bit) & self._mask
            vlo -= 1
            if length < n:
                self._len = length = length + 1
        self._bits, self._vlo = bits, vlo
        if length != n:
            return self._publish()
        offset = self._offset
        cell = self._lut[bits]
        if offset is None or cell < 0 or cell - vlo != offset:
            self._check_window(bit)  # a first fix, a break, or an offset across the wrap
            return self._publish()
        # the window decodes to the current offset: extend the span, lock when it is long
        vhi = vlo + n - 1
        lo, hi = self._span_lo, self._span_hi
        if vlo < lo:
            self._span_lo = lo = vlo
        if vhi > hi:
            self._span_hi = hi = vhi
        state = self._state
        if state is _TENTATIVE and hi - lo + 1 >= self._lock_span:
            self._state = state = _LOCKED
            self._locks += 1
            if self._locks > 1:
                self._relocks += 1
        pos = cur + offset  # _publish, in line: this is the path of every edge in motion
        if self._wrap:
            pos %= self._wrap
        self._status = st = _new(DecoderStatus, (state, pos, self._edges, hi - lo + 1))
        return st

    def _check_window(self, bit: int) -> None:
        cell = self._lut[self._bits]
        if cell < 0:
            if self._offset is not None:
                self._off_track += 1
                self._fail(bit)
            return
        vlo = self._vlo
        candidate = cell - vlo
        vhi = vlo + self.n - 1
        offset = self._offset
        if offset is None:
            self._offset = candidate
            self._span_lo, self._span_hi = vlo, vhi
            self._state = DecoderState.TENTATIVE
        else:
            jump = candidate - offset
            if jump and self._wrap:
                jump = (jump + self._wrap // 2) % self._wrap - self._wrap // 2
            if jump:
                if jump == 1 or jump == -1:
                    self._slips += 1
                else:
                    self._bit_errors += 1
                self._fail(bit)
                return
            if vlo < self._span_lo:
                self._span_lo = vlo
            if vhi > self._span_hi:
                self._span_hi = vhi
        if (self._state is DecoderState.TENTATIVE
                and self._span_hi - self._span_lo + 1 >= self._lock_span):
            self._state = DecoderState.LOCKED
            self._locks += 1
            if self._locks > 1:
                self._relocks += 1

    def _publish(self) -> DecoderStatus:
        offset = self._offset
        if offset is None:
            self._status = st = _new(DecoderStatus, (self._state, None, self._edges, 0))
            return st
        pos = self._cur + offset
        if self._wrap:
            pos %= self._wrap
        self._status = st = _new(DecoderStatus, (self._state, pos, self._edges,
                                                 self._span_hi - self._span_lo + 1))
        return st

    # ---- batch path: same results as the streaming calls, vectorised where trivial ----

    def clock_bits(self, bits: npt.ArrayLike, directions: npt.ArrayLike
                   ) -> tuple[npt.NDArray[np.uint8], IntArray]:
        """``clock_bit`` over arrays of edges; returns per-edge states and positions.

        Identical to calling ``clock_bit`` edge by edge (positions NO_POSITION while
        there is no fix). Runs of edges in one direction that extend a full, fixed
        register are checked with numpy; anything else goes through ``clock_bit``.
        """
        b = np.asarray(bits, dtype=np.int64)
        d = np.asarray(directions, dtype=np.int64)
        if b.shape != d.shape or b.ndim != 1:
            raise ValueError(f"bits {b.shape} and directions {d.shape} must be 1-D, same length")
        _first_bad("bits", b, (b != 0) & (b != 1), "0 or 1")
        _first_bad("directions", d, (d != 1) & (d != -1), "+1 or -1")
        m = len(b)
        states = np.empty(m, dtype=np.uint8)
        positions = np.empty(m, dtype=np.int64)
        run_end = np.empty(m, dtype=np.int64)  # first index after i's constant-direction run
        if m:
            change = np.flatnonzero(np.diff(d)) + 1
            ends = np.append(change, m)
            starts = np.insert(change, 0, 0)
            run_end = np.repeat(ends, ends - starts)
        i = 0
        while i < m:
            if self._fast_ready(int(d[i])):
                stop = min(int(run_end[i]), i + CHUNK)
                i += self._fast_run(b[i:stop], int(d[i]), states, positions, i)
                if i >= stop:
                    continue
            st = self.clock_bit(int(b[i]), int(d[i]))
            states[i] = st.state
            positions[i] = NO_POSITION if st.position is None else st.position
            i += 1
        self._publish()
        return states, positions

    def feed_many(self, sync: npt.ArrayLike, code: npt.ArrayLike, directions: npt.ArrayLike
                  ) -> tuple[npt.NDArray[np.uint8], IntArray]:
        """``feed`` over arrays of samples; returns per-sample states and positions."""
        sy = np.asarray(sync, dtype=np.int64)
        co = np.asarray(code, dtype=np.int64)
        di = np.broadcast_to(np.asarray(directions, dtype=np.int64), sy.shape)
        if sy.shape != co.shape or sy.ndim != 1:
            raise ValueError(f"sync {sy.shape} and code {co.shape} must be 1-D, same length")
        _first_bad("sync", sy, (sy != 0) & (sy != 1), "0 or 1")
        _first_bad("code", co, (co != 0) & (co != 1), "0 or 1")
        m = len(sy)
        before = self._status
        if m == 0:
            return np.empty(0, dtype=np.uint8), np.empty(0, dtype=np.int64)
        prev = np.empty(m, dtype=np.int64)
        prev[0] = sy[0] if self._last_sync is None else self._last_sync
        prev[1:] = sy[:-1]
        edge_idx = np.flatnonzero(sy != prev)
        self._last_sync = int(sy[-1])
        edge_states, edge_pos = self.clock_bits(co[edge_idx], di[edge_idx])
        # sample i shows the status after the last edge at or before it
        which = np.searchsorted(edge_idx, np.arange(m), side="right") - 1
        states = np.where(which >= 0, edge_states[np.maximum(which, 0)] if len(edge_idx) else 0,
                          int(before.state)).astype(np.uint8)
        pos_before = NO_POSITION if before.position is None else before.position
        positions = np.where(which >= 0, edge_pos[np.maximum(which, 0)] if len(edge_idx) else 0,
                             pos_before).astype(np.int64)
        return states, positions

    def _fast_ready(self, direction: int) -> bool:
        if self._len != self.n or self._offset is None or direction != self._prev_dir:
            return False
        return self._cur == (self._vlo + self.n - 1 if direction == 1 else self._vlo)

    def _fast_run(self, new: IntArray, direction: int, states: npt.NDArray[np.uint8],
                  positions: IntArray, at: int) -> int:
        """Consume the leading edges of ``new`` that keep the fix; return how many."""
        n, m = self.n, len(new)
        assert self._offset is not None
        reg = (self._bits >> np.arange(n, dtype=np.int64)) & 1
        if direction == 1:
            w = windows(np.concatenate((reg, new)), n)[1:]
            vlo = self._vlo + 1 + np.arange(m, dtype=np.int64)
        else:
            w = windows(np.concatenate((new[::-1], reg)), n)[::-1][1:]
            vlo = self._vlo - 1 - np.arange(m, dtype=np.int64)
        cells = self.track.lookup_table[w]
        expected = vlo + self._offset
        if self._wrap:
            expected %= self._wrap
        # An open track's frame can expect cell -1 (just below cell 0), which equals the
        # NOT_ON_TRACK sentinel: an off-track window must stop the run, never match it.
        bad = np.flatnonzero((cells != expected) | (cells == NOT_ON_TRACK))
        f = int(bad[0]) if len(bad) else m
        if f == 0:
            return 0
        vlo, w = vlo[:f], w[:f]
        cur = vlo + n - 1 if direction == 1 else vlo
        pos = cur + self._offset
        if self._wrap:
            pos %= self._wrap
        span_lo = np.minimum(self._span_lo, vlo)
        span_hi = np.maximum(self._span_hi, vlo + n - 1)
        st = np.full(f, int(self._state), dtype=np.uint8)
        if self._state is DecoderState.TENTATIVE:
            locked = np.flatnonzero(span_hi - span_lo + 1 >= self._lock_span)
            if len(locked):
                st[locked[0]:] = DecoderState.LOCKED
                self._state = DecoderState.LOCKED
                self._locks += 1
                if self._locks > 1:
                    self._relocks += 1
        states[at:at + f] = st
        positions[at:at + f] = pos
        self._edges += f
        self._cur, self._vlo, self._bits = int(cur[-1]), int(vlo[-1]), int(w[-1])
        self._span_lo, self._span_hi = int(span_lo[-1]), int(span_hi[-1])
        return f


def _first_bad(name: str, values: IntArray, bad: npt.NDArray[np.bool_], valid: str) -> None:
    idx = np.flatnonzero(bad)
    if len(idx):
        raise ValueError(f"{name}[{idx[0]}] = {values[idx[0]]} must be {valid}")
