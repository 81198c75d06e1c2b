"""Absolute position along the track from the serial decoder, refined by odometry.

The sync head's edges clock the code head's latched bit into a SerialDecoder, with the
direction along the code ``orientation * sign(travel)``. Between edges the position is the
clocked cell's mid-point edge ``(p + 1/2) q`` plus the odometric travel since that edge
(at most one cell). Only a LOCKED decoder yields a position (``position_m`` is None
otherwise): the navigator never acts on a non-LOCKED one. A jump of more than one edge
between two samples means code bits were missed, and odometric travel of more than 1.6 q
without an edge means the heads no longer read the tracks: either restarts the decoder.
"""

from __future__ import annotations

from collections.abc import Sequence

from rtloop.agv.decoder import DecoderState, DecoderStatus, SerialDecoder
from rtloop.agv.heads import HeadSample, edge_delta
from rtloop.agv.track import Track
from rtloop.agv.vehicle import HeadLayout


class AbsolutePosition:
    def __init__(self, track: Track, layout: HeadLayout, look_ahead: int | None = None) -> None:
        self.track = track
        self.layout = layout
        self.look_ahead = look_ahead
        self.orientation = 1
        self.missed_edge_resets = 0
        self.edge_timeouts = 0
        self.restart(1, None)

    def restart(self, orientation: int, heads: Sequence[HeadSample] | None) -> None:
        """Forget the fix (after leaving the path) and read facing ``orientation``."""
        if orientation not in (1, -1):
            raise ValueError(f"orientation={orientation!r} must be +1 or -1")
        self.orientation = orientation
        self.decoder = SerialDecoder(self.track, self.look_ahead)
        self._code = self.layout.index("code", orientation)
        self._sync = self.layout.index("sync", orientation)
        self._last_edges = None if heads is None else heads[self._sync].sync_edges
        self._edge_travel_m = 0.0
        self._dir = 1

    @property
    def sync_head(self) -> int:
        return self._sync

    @property
    def status(self) -> DecoderStatus:
        return self.decoder.status

    @property
    def locked(self) -> bool:
        return self.decoder.status.state is DecoderState.LOCKED

    def update(self, heads: Sequence[HeadSample], travel_m: float, speed_m_s: float) -> None:
        """One control sample: clock any new edge, keep the odometric travel reference."""
        if speed_m_s > 1e-4:
            self._dir = 1
        elif speed_m_s < -1e-4:
            self._dir = -1
        q = self.track.q_m
        if self.decoder.status.edges and abs(travel_m - self._edge_travel_m) > 1.6 * q:
            self.edge_timeouts += 1  # no edge where one must be: the reading is lost
            self.decoder = SerialDecoder(self.track, self.look_ahead)
            self._edge_travel_m = travel_m
        edges = heads[self._sync].sync_edges
        if self._last_edges is None:
            self._last_edges = edges
            return
        delta = edge_delta(self._last_edges, edges)
        self._last_edges = edges
        if delta == 0:
            return
        if delta > 1:
            self.missed_edge_resets += 1
            self.decoder = SerialDecoder(self.track, self.look_ahead)
            return
        bit = 1 if heads[self._code].code_latched else 0
        self.decoder.clock_bit(bit, self.orientation * self._dir)
        self._edge_travel_m = travel_m

    def position_m(self, travel_m: float) -> float | None:
        """Position along the track, m (None unless LOCKED)."""
        st = self.decoder.status
        if st.state is not DecoderState.LOCKED or st.position is None:
            return None
        q = self.track.q_m
        extra = max(-q, min(q, travel_m - self._edge_travel_m))
        x = (st.position + 0.5) * q + self.orientation * extra
        if self.track.closed:
            x %= self.track.length_m
        return x
