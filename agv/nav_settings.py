"""The navigator's settings: every speed, distance, tolerance and count its states use.

One frozen record, ``NavigatorSettings``, beside the vehicle's ``VehicleConfig`` (body and
drives): a mission passes both to ``Navigator(track, path, vehicle, settings)``
(``MissionSpec.settings`` in firmware_sim). Each field carries its unit in its name and, in
the comment above it, why it has its default; docs/agv-vehicle.md lists them all. The
defaults are those the property tests (tests/agv) were soaked with: changing one changes
where missions stop.

Values refer to the default vehicle (wheel radius 5 cm, wheelbase 40 cm, wheel speed and
acceleration limits 0.6 m/s and 0.8 m/s^2), tape (20 mm guide-path, 6 mm light spot) and
head bar (guide heads at +-7 mm, code and sync heads at +-30 mm); ``q`` is the cell length
of the track, ``n + k`` the cells a serial read needs.

Validation has two stages: ``__post_init__`` refuses a value no vehicle can use (zero,
negative, not finite, out of its range) and ``check_fits(vehicle, ...)``, called by the
navigator, refuses one the given vehicle and tape cannot use. Both raise ValueError naming
the field, the value and the valid range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rtloop.agv.vehicle import VehicleConfig

# A commanded speed this small is the ramp's exact zero (SpeedRamp snaps to 0.0), not a
# tuning value: it only guards the float comparison.
ZERO_COMMAND_M_S = 1e-9

# (low, high, low inclusive, high inclusive) of the float fields that are not simply
# positive; every float must be finite.
_POSITIVE = (0.0, math.inf, False, False)
_RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "seek_margin_m": (0.0, math.inf, True, False),
    "seek_drift_per_m": (0.0, 1.0, True, False),
    "stop_tolerance_cells": (0.0, 0.5, False, False),
    "reapproach_cells": (0.0, 0.5, False, False),
    "obstacle_clearance_m": (0.0, math.inf, True, False),
}


@dataclass(frozen=True)
class NavigatorSettings:
    """Speeds, manoeuvre geometry and thresholds of ``agv.navigator.Navigator``."""

    # ---- speeds and accelerations ---------------------------------------------------
    # FOLLOW's top speed: two thirds of the wheel speed limit, leaving 0.2 m/s at each
    # wheel for the guide tracker's turn rate (1 rad/s at the 0.4 m wheelbase).
    cruise_m_s: float = 0.4
    # ACQUIRE (no position yet, so no braking profile protects it): slower than cruise;
    # a lock arrives within n + k cells anyway.
    acquire_m_s: float = 0.25
    # AVOID's drive legs: odometry only, so slower than cruise.
    detour_m_s: float = 0.3
    # SEEK toward the path: 1 mm per 10 ms control period; slowing to align_m_s then
    # takes under 8 mm, inside the 26 mm (tape + spot) of the crossing ALIGN measures.
    seek_m_s: float = 0.1
    # ALIGN's creep across the tape and back: 0.3 mm per period, a twentieth of the spot,
    # so the entry and exit travel of each head are fitted to a fraction of a millimetre.
    align_m_s: float = 0.03
    # The slowest FOLLOW speed (final approach, or not LOCKED): still 0.2 mm per period,
    # 2.6 encoder counts (77 um each), so odometry and the code edges keep coming.
    creep_m_s: float = 0.02
    # FOLLOW's braking profile v = sqrt(2 a |D - P|): half the wheels' 0.8 m/s^2, so the
    # profile stays inside what the drives can follow.
    brake_m_s2: float = 0.4
    # Ramp of the speed command: below the wheels' limit, so wheel slip stays small.
    command_accel_m_s2: float = 0.6
    # Largest in-place turn rate (AVOID, TURN): 0.8 rad/s is 0.16 m/s at each wheel.
    turn_rate_rad_s: float = 0.8

    # ---- the detour (AVOID, SEEK) ---------------------------------------------------
    # Range (from the sensor at the body's front) at which an obstacle starts AVOID:
    # braking from cruise at ``command_accel_m_s2`` takes 0.13 m, which leaves 0.37 m of
    # room for the side-step's turn in place.
    detect_m: float = 0.5
    # Side-step of the detour: the body radius plus the default obstacle radius (0.15 m)
    # plus 0.2 m of clearance.
    detour_offset_m: float = 0.6
    # How far past the obstacle's near surface the detour rejoins the path: the default
    # obstacle's diameter (0.3 m) plus the body radius plus room to ALIGN and TURN.
    detour_beyond_m: float = 1.0
    # Side of the detour: +1 left, -1 right.
    detour_side: int = 1
    # SEEK's search beyond the side-step before it gives up (ABORT).
    seek_margin_m: float = 0.3
    # ... plus this fraction of the distance the detour drove: the lateral error its dead
    # reckoning may gather (a few percent of the distance, wheel errors up to 2.5 %).
    seek_drift_per_m: float = 0.1
    # A destination less than this in front of the obstacle's near surface (less the
    # body radius) is unreachable: stopping there would touch it. 5 cm of margin for the
    # spread of the braking distance and of the range reading.
    obstacle_clearance_m: float = 0.05

    # ---- the start and the track ends -----------------------------------------------
    # Orientation along the code at the start (+1: facing increasing cells).
    start_orientation: int = 1
    # Closest a destination may be to an open track's end: the body radius (0.25 m), so
    # the body stays over the track, plus 5 cm for the stop's odometric error.
    end_margin_m: float = 0.3
    # Closed loop: a remaining distance within this of a full lap is an overshoot (D just
    # behind), not a lap to drive. Twice the 0.1 m braking distance from cruise.
    overshoot_window_m: float = 0.2

    # ---- following and acquiring ----------------------------------------------------
    # Both guide heads off the tape for this travel: the path is lost (ABORT). At the
    # tracker's largest heading estimate (0.35 rad) 5 cm of travel moves the bar another
    # 17 mm sideways, as far again as the band in which a guide head still sees the tape
    # (tape half-width + guide-head offset = 17 mm): the heads are then over the code or
    # sync track.
    guide_lost_m: float = 0.05
    # ACQUIRE gives up after ``acquire_reads * (n + k)`` cells of guide-path plus
    # ``acquire_margin_m``: a lock needs n + k clean cells, four windows let three noisy
    # reads restart the decoder.
    acquire_reads: int = 4
    # ... plus the ramp up to ``acquire_m_s`` and the cells before the first clean edge.
    acquire_margin_m: float = 0.5

    # ---- stopping (STOP) --------------------------------------------------------------
    # FOLLOW stops within this fraction of a cell q of D (or its braking distance):
    # a fifth of the q/2 a mission is judged by, the rest is left to odometry.
    stop_tolerance_cells: float = 0.1
    # The vehicle is at rest when its odometric speed is below this: below one encoder
    # count per control period (77 um / 10 ms = 7.7 mm/s), i.e. no count changed.
    rest_speed_m_s: float = 1e-3
    # ... for this long: 20 control periods, so a vehicle still rolling at more than
    # 0.4 mm/s (slip after braking) moves an encoder count and restarts the wait.
    rest_time_s: float = 0.2
    # Stopped farther than ``reapproach_cells`` q from D (slip during braking): drive
    # back, at most this many times; then the mission ends where it stands.
    reapproach_retries: int = 3
    # A quarter of a cell: half the q/2 acceptance bound, above ``stop_tolerance_cells``.
    reapproach_cells: float = 0.25

    # ---- the odometric manoeuvre steps (agv.pilot) -------------------------------------
    # 'brake' is done when the odometric speed and turn rate are below these and the
    # command is zero; both are below one encoder count per period (7.7 mm/s, and
    # 0.019 rad/s for one count on one wheel), so the next step starts from rest.
    still_speed_m_s: float = 2e-3
    still_rate_rad_s: float = 5e-3
    # 'turn_to' is done within 2 mrad: 0.4 mm at the wheels, 0.06 mm at a head 30 mm
    # off the bar centre.
    heading_tolerance_rad: float = 2e-3
    # Turn rate per rad of heading error (proportional turn, capped at turn_rate_rad_s).
    turn_gain_1_s: float = 3.0
    # Smallest turn rate (6 mm/s at the wheels): the proportional turn would otherwise
    # creep ever slower toward the target heading.
    min_turn_rate_rad_s: float = 0.03
    # 'drive_to' is done when the target is less than 3 mm ahead (along the heading).
    arrive_m: float = 0.003
    # ... and steers on the bearing to the target only while it is more than 5 cm
    # ahead: closer, the bearing of a small offset swings wildly.
    steer_from_m: float = 0.05
    # 'drive_to' speed: min(detour_m_s, sqrt(2 brake along), approach_floor + along):
    # the floor keeps it moving the last millimetres.
    approach_floor_m_s: float = 0.02
    # Turn rate per rad of bearing error in 'drive_to', and its cap.
    drive_steer_gain_1_s: float = 2.0
    drive_max_rate_rad_s: float = 0.5
    # Heading hold of SEEK and ALIGN's creep: turn rate per rad of error, and its cap
    # (lower than drive_to's: these run at seek/align speed).
    hold_gain_1_s: float = 2.0
    hold_max_rate_rad_s: float = 0.3

    # ---- ALIGN --------------------------------------------------------------------------
    # Travel after the first head sees the tape within which all four must have crossed
    # it: tape width + spot (26 mm) plus the 60 mm head spread times tan(bar angle) for
    # bar angles up to about 64 degrees.
    align_window_m: float = 0.15
    # Backing up onto the centre-line: done within 0.5 mm (the guide heads are 3 mm
    # inside the tape edges) and at rest (``still_speed_m_s``).
    align_back_tolerance_m: float = 5e-4
    # Backing speed per metre of remaining error (capped at align_m_s).
    align_back_gain_1_s: float = 2.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("detour_side", "start_orientation"):
                if value not in (1, -1):
                    raise ValueError(f"NavigatorSettings.{f.name}={value!r} must be +1 or -1")
            elif f.name in ("acquire_reads", "reapproach_retries"):
                low = 1 if f.name == "acquire_reads" else 0
                if isinstance(value, bool) or not isinstance(value, int) or value < low:
                    raise ValueError(f"NavigatorSettings.{f.name}={value!r} must be an "
                                     f"integer >= {low}")
            else:
                _check_range(f.name, value, *_RANGES.get(f.name, _POSITIVE))
        if self.reapproach_cells <= self.stop_tolerance_cells:
            raise ValueError(f"NavigatorSettings.reapproach_cells={self.reapproach_cells!r} "
                             f"must exceed stop_tolerance_cells={self.stop_tolerance_cells!r}:"
                             " a vehicle stopped within tolerance would re-approach")

    def check_fits(self, vehicle: VehicleConfig, loop_length_m: float | None) -> None:
        """Refuse settings this vehicle, tape and track cannot use (ValueError).

        ``loop_length_m``: the length of a closed track, None for an open one.
        """
        lay, tape = vehicle.layout, vehicle.tape
        square = tape.guide_width_m + lay.spot_diameter_m
        if self.align_window_m <= square:
            raise ValueError(f"NavigatorSettings.align_window_m={self.align_window_m!r} m "
                             f"must exceed the tape width plus the spot ({square:g} m): even "
                             "a square crossing needs that much travel")
        for name in ("cruise_m_s", "acquire_m_s", "detour_m_s"):
            v = getattr(self, name)
            if v > vehicle.max_wheel_speed_m_s:
                raise ValueError(f"NavigatorSettings.{name}={v!r} m/s must be at most the "
                                 f"wheel speed limit {vehicle.max_wheel_speed_m_s:g} m/s")
        if loop_length_m is not None and not self.overshoot_window_m < loop_length_m / 2:
            raise ValueError(f"NavigatorSettings.overshoot_window_m={self.overshoot_window_m!r}"
                             f" m must be below half the loop ({loop_length_m / 2:g} m)")


def _check_range(name: str, value: object, low: float, high: float, low_in: bool,
                 high_in: bool) -> None:
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
          and math.isfinite(value) and (
        (low <= value if low_in else low < value) and (value <= high if high_in else value < high)))
    if not ok:
        lo = ("[" if low_in else "(") + f"{low:g}"
        hi = (f"{high:g}" if math.isfinite(high) else "inf") + ("]" if high_in else ")")
        raise ValueError(f"NavigatorSettings.{name}={value!r} must be a finite number in "
                         f"{lo}, {hi}; the default is {_DEFAULTS[name]!r}")


_DEFAULTS: dict[str, object] = {f.name: f.default for f in fields(NavigatorSettings)}
