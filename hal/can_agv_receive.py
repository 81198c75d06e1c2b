"""The AGV's half of a CAN cycle: its cyclic frames through E2E, into one ``Measurement``.

Per cycle AGV_DRIVE sends READING_HEADS, WHEEL_ODOMETRY and RANGE_SENSOR, each checked by
its own ``E2EReceiver``; a measurement is fresh only when all three are fresh in the cycle.
:class:`AgvCycleReceiver` has the interface of ``hal.can_receive.CycleReceiver`` (the arm's):
``receive`` takes frames until each stream has one or the wait is over, then drains what is
queued (the newest wins); AGV_FAULT / AGV_HEARTBEAT update ``device_fault`` /
``device_state`` and one that must stop an active run is raised after the cycle.

Conversion (:func:`agv_measurement`):

- ``heads``: the four ``HeadReading``s as ``HeadSample``s (levels 0/1, latched code bit,
  sync edge count mod 256, passed on unchanged: the navigator differences it).
- ``position_rad`` / ``velocity_rad_s`` (the wheels are the AGV's two joints): the free-running
  16-bit tick counters are unwrapped by ``tick_delta`` from the first frame on (the first
  reading is taken as the absolute count; the navigator uses differences only), times
  2 pi / counts_per_rev; the speed is the tick change over the stamp change between fresh
  measurements (0 on the first).
- ``range_m``: the RANGE_SENSOR distance, or None when its Valid bit is 0.

No python-can here (messages come from ``hal.can_link``; only id, data and flags are read).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from hal.can_faults import FaultKind, can_error
from hal.can_receive import CanCounters
from hal.errors import HalError
from hal.records import HeadSample, Measurement
from hal.wire import (
    AGV_FAULT_ID,
    AGV_HEARTBEAT_ID,
    CONTROL_ID,
    FRESH,
    HOST_HEARTBEAT_ID,
    RANGE_SENSOR_ID,
    READING_HEADS_ID,
    WHEEL_CMD_ID,
    WHEEL_ODOMETRY_ID,
    E2EReceiver,
    E2EStatus,
    FaultCode,
    NodeState,
    decode_fault,
    decode_heartbeat,
    decode_range_sensor,
    decode_reading_heads,
    decode_wheel_odometry,
    tick_delta,
)

STATE_IDS = (READING_HEADS_ID, WHEEL_ODOMETRY_ID, RANGE_SENSOR_ID)
STATE_NAMES = "READING_HEADS, WHEEL_ODOMETRY, RANGE_SENSOR"
N_STREAMS = len(STATE_IDS)
_SLOT_OF_ID = {fid: k for k, fid in enumerate(STATE_IDS)}
_OWN_IDS = frozenset({WHEEL_CMD_ID, CONTROL_ID, HOST_HEARTBEAT_ID})
_BAD_STATES = frozenset({NodeState.FAULT, NodeState.ESTOP})
_ACCEPTED = FRESH | {E2EStatus.WRONG_SEQUENCE}
_E2E_NAMES = ("initial", "ok", "ok_some_lost", "repeated", "wrong_sequence", "error",
              "lost_frames")
_CHANNELS = {1: "the left wheel", 2: "the right wheel"}


def decode_state(slot: int, data: bytes) -> Any:
    """Decode the cyclic frame of ``slot`` (0 heads, 1 odometry, 2 range); no E2E check."""
    if slot == 0:
        return decode_reading_heads(data).heads
    if slot == 1:
        return decode_wheel_odometry(data)
    return decode_range_sensor(data).distance_m


class AgvOdometry:
    """Unwraps the 16-bit tick counters into wheel angles and speeds (see the module doc)."""

    def __init__(self, counts_per_rev: int) -> None:
        self.rad_per_tick = math.tau / counts_per_rev
        self._ticks: list[int] | None = None
        self._raw = (0, 0)
        self._stamp = 0.0
        self._speed = (0.0, 0.0)

    def update(self, left_raw: int, right_raw: int, stamp_s: float
               ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Wheel angles (rad) and speeds (rad/s) after a fresh odometry frame at ``stamp_s``."""
        k = self.rad_per_tick
        if self._ticks is None:
            self._ticks = [left_raw, right_raw]
        else:
            dl = tick_delta(self._raw[0], left_raw)
            dr = tick_delta(self._raw[1], right_raw)
            self._ticks[0] += dl
            self._ticks[1] += dr
            dt = stamp_s - self._stamp
            if dt > 0.0:
                self._speed = (dl * k / dt, dr * k / dt)
        self._raw, self._stamp = (left_raw, right_raw), stamp_s
        return (self._ticks[0] * k, self._ticks[1] * k), self._speed


def agv_measurement(samples: list[Any], odometry: AgvOdometry, stamp_s: float,
                    sequence: int) -> Measurement:
    """The Measurement of one complete cycle, ``samples`` = [heads, odometry, range]."""
    odo = samples[1]
    angles, speeds = odometry.update(odo.left_ticks, odo.right_ticks, stamp_s)
    heads = tuple(HeadSample(int(h.guide), int(h.code), int(h.sync), int(h.code_latched),
                             h.sync_edges) for h in samples[0])
    return Measurement(stamp_s, angles, speeds, heads, True, sequence, samples[2])


class AgvCycleReceiver:
    """Per-cycle reception for the AGV base (see the module docstring)."""

    def __init__(self, description: str, max_delta_counter: int, stats: CanCounters) -> None:
        self.description = description
        self.stats = stats
        self.streams = tuple(E2EReceiver.for_frame(fid, max_delta_counter) for fid in STATE_IDS)
        self._fault_rx = E2EReceiver.for_frame(AGV_FAULT_ID, 14)
        self._heartbeat_rx = E2EReceiver.for_frame(AGV_HEARTBEAT_ID, 14)
        self.device_state: NodeState | None = None
        self.device_fault: FaultCode | None = None

    def restart_sequence(self) -> None:
        """Forget the streams' last counters (after dropping a backlog)."""
        for rx in self.streams:
            rx.reset()

    def e2e_counts(self) -> dict[str, int]:
        """State-frame E2E totals over the three streams, ``state_<status>``."""
        out = {f"state_{n}": sum(getattr(rx.counts, n) for rx in self.streams)
               for n in _E2E_NAMES}
        out["state_crc_error"] = out.pop("state_error")
        return out

    def receive(self, link: Any, wait_s: float, now: Callable[[], float],
                active: bool) -> tuple[list[Any], float, int]:
        """(fresh sample per stream or None, stamp of the newest, streams heard from)."""
        link.check_bus_state()
        monotonic = time.monotonic
        deadline = monotonic() + wait_s
        samples: list[Any] = [None] * N_STREAMS
        seen = [False] * N_STREAMS
        n_seen = 0
        stamp = 0.0
        fault: HalError | None = None
        timeout = 0.0
        while True:
            msg = link.recv(timeout)
            if msg is None:
                if n_seen == N_STREAMS:
                    break
                timeout = deadline - monotonic()
                if timeout <= 0.0:
                    break
                continue
            t = now()
            self.stats.frames_received += 1
            k = _SLOT_OF_ID.get(msg.arbitration_id)
            if k is not None and not msg.is_error_frame and not msg.is_remote_frame:
                if not seen[k]:
                    seen[k] = True
                    n_seen += 1
                if self.streams[k].check(msg.data) in FRESH:
                    samples[k] = decode_state(k, bytes(msg.data))
                    stamp = t
            else:
                fault = fault or self.system_frame(link, msg, active)
            timeout = 0.0 if n_seen == N_STREAMS else max(0.0, deadline - monotonic())
        if fault is not None:
            raise fault
        return samples, stamp, n_seen

    def system_frame(self, link: Any, msg: Any, active: bool) -> HalError | None:
        """Handle a non-state frame; the fault it reports (raised after the cycle), or None."""
        link.check_error_frame(msg)
        fid, data = msg.arbitration_id, bytes(msg.data)
        if fid == AGV_FAULT_ID:
            if self._fault_rx.check(data) not in _ACCEPTED:
                self.stats.bad_system_frames += 1
                return None
            report = decode_fault(data, "AGV_DRIVE")
            self.device_fault = report.code if report.active else None
            if not (report.active and active):
                return None
            ch = report.channel
            where = _CHANNELS.get(ch, f"reading head {ch - 2}" if ch else "the unit")
            return can_error(self.description, FaultKind.DEVICE_FAULT,
                             f"the AGV reports {report.code.name} on {where}")
        if fid == AGV_HEARTBEAT_ID:
            if self._heartbeat_rx.check(data) not in _ACCEPTED:
                self.stats.bad_system_frames += 1
                return None
            self.stats.heartbeats += 1
            self.device_state = decode_heartbeat(data, "AGV_DRIVE").state
            if active and self.device_state in _BAD_STATES:
                return can_error(self.description, FaultKind.DEVICE_STATE,
                                 f"the AGV's heartbeat says {self.device_state.name}")
            return None
        if fid not in _OWN_IDS:
            self.stats.unknown_frames += 1
        return None
