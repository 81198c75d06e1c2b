"""Parallel reading: n code heads at pitch q read a whole window at each sync edge.

Heads are listed in physical order along the code (head 0 over the lowest cell); the
AGV maps its head roles to that order from its orientation along the code. The fix
is immediate (TENTATIVE at the first readable window); LOCKED once the readings
have consistently covered ``n + k`` cells (default k = 1: a single fault corrupts one
reading only, so two readings that continue each other by one step cannot both be
wrong). ``position`` is the cell under head 0. Edge geometry as in agv.decoder.
"""

from __future__ import annotations

from collections.abc import Sequence

from rtloop.agv.decoder import (DecoderCounters, DecoderState, DecoderStatus, check_direction,
                         check_level)
from rtloop.agv.track import Track


class ParallelDecoder:
    """Streaming decoder for n parallel code heads clocked by one sync head."""

    def __init__(self, track: Track, look_ahead: int = 1) -> None:
        if not 0 <= look_ahead <= 4 * track.n:
            raise ValueError(f"look_ahead={look_ahead} must be in 0..{4 * track.n}")
        self.track = track
        self.n = track.n
        self.look_ahead = look_ahead
        self._lut = track.lookup_table.tolist()
        self._wrap = track.cells if track.closed else 0
        self._last_sync: int | None = None
        self._prev_dir = 0
        self._expected: int | None = None
        self._span_lo = self._span_hi = 0
        self._state = DecoderState.NO_FIX
        self._edges = self._bit_errors = self._slips = self._off_track = 0
        self._locks = self._relocks = 0
        self._status = DecoderStatus(DecoderState.NO_FIX, None, 0, 0)

    @property
    def status(self) -> DecoderStatus:
        return self._status

    @property
    def counters(self) -> DecoderCounters:
        return DecoderCounters(self._edges, self._edges, self._bit_errors, self._slips,
                               self._off_track, self._locks, self._relocks)

    def feed(self, sync: int, codes: Sequence[int], direction: int) -> DecoderStatus:
        """One sample: sync level and the n code levels (physical order)."""
        check_level("sync", sync)
        if len(codes) != self.n:
            raise ValueError(f"codes has {len(codes)} levels; the track needs n={self.n} heads")
        if sync == self._last_sync or self._last_sync is None:
            self._last_sync = sync
            return self._status
        self._last_sync = sync
        window = 0
        for i, level in enumerate(codes):
            window |= check_level(f"codes[{i}]", level) << i
        return self.clock_window(window, direction)

    def _fail(self) -> None:
        self._state = (DecoderState.LOST if self._state in (DecoderState.LOCKED, DecoderState.LOST)
                       else DecoderState.ACQUIRING)
        self._expected = None

    def clock_window(self, window: int, direction: int) -> DecoderStatus:
        """One sync edge crossed moving ``direction``; ``window`` bit i = head i."""
        check_direction(direction)
        if not 0 <= window < 1 << self.n:
            raise ValueError(f"window={window} must be an n={self.n}-bit int")
        self._edges += 1
        step = direction if direction == self._prev_dir else 0
        self._prev_dir = direction
        cell = self._lut[window]
        if self._expected is not None:
            expected = self._expected + step
            if self._wrap:
                expected %= self._wrap
            if cell != expected:
                if cell < 0:
                    self._off_track += 1
                elif abs(cell - expected) == 1:
                    self._slips += 1
                else:
                    self._bit_errors += 1
                self._fail()
            else:
                self._expected = cell
                self._span_lo += min(step, 0)
                self._span_hi += max(step, 0)
                if (self._state is DecoderState.TENTATIVE
                        and self._span_hi - self._span_lo + self.n >= self.n + self.look_ahead):
                    self._enter_locked()
        elif cell >= 0:
            self._expected = cell
            self._span_lo = self._span_hi = 0
            self._state = DecoderState.TENTATIVE
            if self.look_ahead == 0:
                self._enter_locked()
        elif self._state is DecoderState.NO_FIX:
            self._state = DecoderState.ACQUIRING
        span = self._span_hi - self._span_lo + self.n if self._expected is not None else 0
        self._status = DecoderStatus(self._state, self._expected, self._edges, span)
        return self._status

    def _enter_locked(self) -> None:
        self._state = DecoderState.LOCKED
        self._locks += 1
        if self._locks > 1:
            self._relocks += 1
