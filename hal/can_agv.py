"""The AGV base on a CAN bus (host side): ``plant=agv`` on a CAN URL.

Grammar (the CAN options of ``hal.can_settings``, plus)::

    socketcan://CH?plant=agv[&wheel_radius_m=R][&counts_per_rev=N][&OPTIONS]
    virtual://NAME?plant=agv[...]          slcan://PORT?plant=agv[...]

      wheel_radius_m   nominal wheel radius, m, 0.001..10 (default 0.05, as
                       ``agv.vehicle.VehicleConfig``): the wire carries wheel surface speeds
                       (m/s), the HAL shaft speeds (rad/s); v = r omega both ways
      counts_per_rev   wheel encoder ticks per shaft revolution (default 4096, as
                       ``VehicleConfig.encoder_counts_per_rev``)

``CanAgvBackend`` is ``hal.can_backend.CanBackend`` (lifecycle, heartbeats, polling, safe
output, faults, log) with the AGV's frames: CONTROL to AGV_DRIVE, ``write()`` sends WHEEL_CMD
from ``AgvCommand.wheel_speed_rad_s`` times ``wheel_radius_m`` (saturated to the wire's
+-32.767 m/s, counted as ``torque_saturated``), ``read()`` returns READING_HEADS,
WHEEL_ODOMETRY and RANGE_SENSOR as one ``AgvMeasurement`` (``hal.can_agv_receive``). The plant
shape is ``AgvShape`` (2 wheels, 4 heads). The safe output is both wheels at zero
speed, then DISABLE.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields
from typing import Any

from rtloop.hal.can_agv_receive import (
    AGV_FRAMES,
    STATE_NAMES,
    AgvOdometry,
    agv_measurement,
    wheel_command_m_s,
)
from rtloop.hal.can_receive import CycleReceiver
from rtloop.hal.can_backend import FIRST_SAMPLE_TIMEOUT_S, CanBackend, _NoSample
from rtloop.hal.can_faults import FaultKind, can_error
from rtloop.hal.can_settings import GRAMMAR, CanSettings, parse_can_url
from rtloop.hal.clock import Clock
from rtloop.hal.errors import HalConfigError
from rtloop.hal.records import AgvCommand, AgvMeasurement, AgvShape, AnyCommand
from rtloop.hal.url import Options, ParsedUrl
from rtloop.hal.wire import (
    AGV_HEARTBEAT_ID,
    WHEEL_CMD_ID,
    ControlTarget,
    encode_wheel_command,
    next_counter,
)

AGV_GRAMMAR = (GRAMMAR + "; with plant=agv (the AGV base): wheel_radius_m=R (0.001..10 m, "
               "default 0.05), counts_per_rev=N (wheel ticks per revolution, default 4096)")
DEFAULT_WHEEL_RADIUS_M = 0.05       # agv.vehicle.VehicleConfig().wheel_radius_m
DEFAULT_COUNTS_PER_REV = 4096       # agv.vehicle.VehicleConfig().encoder_counts_per_rev
AGV_SHAPE = AgvShape()
_AGV_KEYS = ("plant", "wheel_radius_m", "counts_per_rev")


@dataclass(frozen=True)
class AgvCanSettings(CanSettings):
    """CAN settings for the AGV base: the CAN options plus the wheel radius."""

    plant: str = "agv"
    wheel_radius_m: float = DEFAULT_WHEEL_RADIUS_M


def is_agv_url(parsed: ParsedUrl) -> bool:
    """True if the CAN URL selects the AGV base (``plant=agv``)."""
    return ("plant", "agv") in parsed.options


def parse_agv_url(parsed: ParsedUrl) -> AgvCanSettings:
    """AgvCanSettings from a split CAN URL with ``plant=agv``; HalConfigError on a bad option."""
    o = Options(parsed, AGV_GRAMMAR)
    plant = o._get("plant")  # noqa: SLF001 - a text option
    if plant != "agv":
        raise o.error(f"plant={plant!r}: expected plant=agv (omit it for the arm drive)")
    radius = o.number("wheel_radius_m", DEFAULT_WHEEL_RADIUS_M, 0.001, 10.0, "m")
    cpr = o.integer("counts_per_rev", DEFAULT_COUNTS_PER_REV, 1, 1 << 23,
                    "wheel encoder ticks per revolution")
    rest = ParsedUrl(parsed.raw, parsed.scheme, parsed.target,
                     tuple(kv for kv in parsed.options if kv[0] not in _AGV_KEYS))
    try:
        can = parse_can_url(rest)
    except HalConfigError as exc:
        raise HalConfigError(f"{exc} (plant=agv adds: wheel_radius_m, counts_per_rev)") from None
    values = {f.name: getattr(can, f.name) for f in fields(CanSettings)}
    values["counts_per_rev"] = cpr
    return AgvCanSettings(**values, wheel_radius_m=radius or DEFAULT_WHEEL_RADIUS_M)


class CanAgvBackend(CanBackend):
    """The AGV base on a CAN bus (see the module docstring)."""

    GRAMMAR = AGV_GRAMMAR
    CONTROL_TARGET = ControlTarget.AGV_DRIVE
    settings: AgvCanSettings

    @classmethod
    def parse_url(cls, parsed: ParsedUrl) -> AgvCanSettings:
        return parse_agv_url(parsed)

    def __init__(self, settings: AgvCanSettings, clock: Clock, config: Any = None) -> None:
        super().__init__(settings, clock, config)
        self.shape = AGV_SHAPE

    def _reset_session(self) -> None:
        super()._reset_session()
        self._rx = CycleReceiver(self.description, AGV_FRAMES, self.settings.max_delta_counter,
                                 self.stats)
        self._odometry = AgvOdometry(self.settings.counts_per_rev)
        self._held = (0.0, 0.0)

    # --- I/O ---------------------------------------------------------------------------
    def _write(self, command: AnyCommand) -> None:
        assert isinstance(command, AgvCommand)  # Backend.write checked it against the shape
        speeds, clipped = wheel_command_m_s(command, self.settings.wheel_radius_m)
        if clipped:
            self.stats.torque_saturated += 1
        self._guard(lambda: self._send_torque(speeds))

    def _measurement(self, samples: list[Any], stamp: float) -> AgvMeasurement:
        if None in samples:                       # stale or none yet: as the arm
            return super()._measurement(samples, stamp)
        self._sequence += 1
        self._last = agv_measurement(samples, self._odometry, stamp, self._sequence)
        return self._last

    # --- frames the arm's code sends to ARM_DRIVE ------------------------------------------
    def _send_torque(self, torques: tuple[float, ...]) -> None:
        """Send WHEEL_CMD (left, right m/s). The base class's stop passes the arm's zero
        torque tuple: for the AGV any all-zero tuple is both wheels stopped."""
        if len(torques) != 2:
            if any(torques):
                raise HalConfigError(f"wheel speeds {torques!r}: expected (left, right) m/s")
            torques = (0.0, 0.0)
        link = self._link
        assert link is not None
        link.send(WHEEL_CMD_ID, encode_wheel_command(torques[0], torques[1], self._tx_torque))
        self._tx_torque = next_counter(self._tx_torque)
        self.stats.frames_sent += 1
        self._held = torques
        self._sent_since_read = True

    # --- configure helpers (messages name the AGV's frames) ------------------------------
    def _wait_for_heartbeat(self, limit_s: float) -> None:
        end = time.monotonic() + limit_s
        link = self._link
        assert link is not None
        while self.stats.heartbeats == 0:
            left = end - time.monotonic()
            if left <= 0.0:
                raise can_error(self.description, FaultKind.NO_HEARTBEAT,
                                f"no AGV_HEARTBEAT (0x{AGV_HEARTBEAT_ID:03X}) within "
                                f"heartbeat_ms={limit_s * 1e3:g}: is the AGV on the bus?")
            msg = link.recv(min(left, 0.05))
            if msg is not None:
                self.stats.frames_received += 1
                fault = self._rx.system_frame(link, msg, active=False)
                if fault is not None:
                    raise fault

    def _first_sample(self) -> None:
        """Poll until one complete, fresh AGV state arrives (the base answers)."""
        limit = max(FIRST_SAMPLE_TIMEOUT_S, self._deadline_s)
        end = time.monotonic() + limit
        wait = max(self._deadline_s, 0.01)
        while True:
            try:
                self._send_torque((0.0, 0.0))
                self.stats.polls += 1
                self._collect(wait)
                self._sent_since_read = False
                return
            except _NoSample:
                if time.monotonic() >= end:
                    raise can_error(
                        self.description, FaultKind.RX_FAILED,
                        f"no complete AGV state ({STATE_NAMES}) within {limit:g} s of "
                        "polling: is the AGV on the bus and answering?") from None
