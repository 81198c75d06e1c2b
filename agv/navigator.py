"""The navigator: Petriu's vehicle behaviour as a state machine (Figs. 7-8).

States::

    IDLE -> ACQUIRE -> FOLLOW -> STOP                       (no obstacle)
    FOLLOW/ACQUIRE -> AVOID -> SEEK -> ALIGN -> TURN -> ACQUIRE -> FOLLOW -> STOP
    any -> ABORT (guide-path lost, path not found, no lock: the vehicle stops)

* ACQUIRE: follow the guide-path forward until the serial decoder LOCKs (``n + k`` cells).
* FOLLOW: guide-path tracking toward D, braking on the LOCKED position only
  (``v = min(v_cruise, sqrt(2 a_brake |D - P|))``); STOP within ``stop_tolerance``.
  While the decoder is not LOCKED the vehicle keeps moving slowly and never brakes or
  stops on a position.
* AVOID: the range sensor sees an obstacle closer than ``detect_m``: brake, then drive
  the odometric detour of agv.manoeuvre around it, dead-reckoning with the curvature
  bias the guide tracker learned on the path (unequal wheel diameters). SEEK: drive
  toward the path until a head sees the guide-path, for at most the side-step plus
  ``seek_margin_m`` plus ``seek_drift_per_m`` times the distance the detour drove
  (the lateral error its odometry may have gathered); beyond that, ABORT. ALIGN: creep
  across the tape, fit where and at which angle the bar crossed it, back up onto the
  centre-line and rotate until all four heads are on the guide-path. TURN: 90 degrees
  in place toward D; the side of the detour and the turn direction give the
  orientation along the code, which restarts the decoder.

Inputs per step: wheel encoder angles, the four HeadSamples and the forward range;
output: wheel speed set points, rad/s. Pure: no I/O; the state lives in this object.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from rtloop.agv.guidance import GuideTracker
from rtloop.agv.manoeuvre import DetourPlan, Step, fit_alignment, plan_detour
from rtloop.agv.odometry import Odometry, wrap_angle
from rtloop.agv.path import GuidePath
from rtloop.agv.position import AbsolutePosition
from rtloop.agv.track import Track
from rtloop.agv.heads import HeadSample
from rtloop.agv.vehicle import VehicleConfig


class NavState(enum.Enum):
    IDLE = "IDLE"
    ACQUIRE = "ACQUIRE"
    FOLLOW = "FOLLOW"
    AVOID = "AVOID"
    SEEK = "SEEK"
    ALIGN = "ALIGN"
    TURN = "TURN"
    STOP = "STOP"
    ABORT = "ABORT"


@dataclass(frozen=True)
class NavigatorSettings:
    cruise_m_s: float = 0.4
    acquire_m_s: float = 0.25
    detour_m_s: float = 0.3
    seek_m_s: float = 0.1
    align_m_s: float = 0.03
    creep_m_s: float = 0.02
    brake_m_s2: float = 0.4
    command_accel_m_s2: float = 0.6
    turn_rate_rad_s: float = 0.8
    detect_m: float = 0.5
    detour_offset_m: float = 0.6
    detour_beyond_m: float = 1.0
    detour_side: int = 1
    seek_margin_m: float = 0.3
    seek_drift_per_m: float = 0.1
    start_orientation: int = 1
    end_margin_m: float = 0.3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.seek_margin_m) and self.seek_margin_m >= 0):
            raise ValueError(f"seek_margin_m={self.seek_margin_m} must be >= 0 m, e.g. 0.3")
        if not (math.isfinite(self.seek_drift_per_m) and 0 <= self.seek_drift_per_m < 1):
            raise ValueError(f"seek_drift_per_m={self.seek_drift_per_m} must be in 0..1 "
                             "(lateral error per metre of detour), e.g. 0.1")


@dataclass(frozen=True, slots=True)
class AgvInput:
    """One control sample: wheel angles and speeds (left, right), heads, forward range."""

    stamp_s: float
    wheel_rad: tuple[float, float]
    wheel_rad_s: tuple[float, float]
    heads: tuple[HeadSample, ...]
    range_m: float = math.inf


@dataclass(frozen=True, slots=True)
class WheelSpeeds:
    left_rad_s: float
    right_rad_s: float


@dataclass(frozen=True, slots=True)
class NavEvent:
    stamp_s: float
    state: str
    position_m: float | None
    note: str


@dataclass
class _Align:
    enter: list[float | None] = field(default_factory=lambda: [None] * 4)
    leave: list[float | None] = field(default_factory=lambda: [None] * 4)
    start_travel_m: float = 0.0
    phase: str = "cross"
    target_travel_m: float = 0.0
    target_heading_rad: float = 0.0


class Navigator:
    """See the module docstring. ``set_destination`` raises ValueError when refused."""

    def __init__(self, track: Track, path: GuidePath, vehicle: VehicleConfig,
                 settings: NavigatorSettings | None = None, look_ahead: int | None = None) -> None:
        self.track, self.path, self.vehicle = track, path, vehicle
        self.s = settings or NavigatorSettings()
        self.odo = Odometry(vehicle.wheel_radius_m, vehicle.wheelbase_m)
        self.pos = AbsolutePosition(track, vehicle.layout, look_ahead)
        self.pos.restart(self.s.start_orientation, None)
        lay, tape = vehicle.layout, vehicle.tape
        self._gl = lay.index("guide_left")
        self._gr = lay.index("guide_right")
        g = abs(lay.heads[self._gl].y_m)
        self.guide = GuideTracker(tape.guide_width_m / 2 - g, tape.guide_width_m / 2 + g)
        self.state = NavState.IDLE
        self.destination_m: float | None = None
        self.last_destination_m: float | None = None
        self.message = ""
        self.events: list[NavEvent] = []
        self.done = False
        self._t = 0.0
        self._last_stamp: float | None = None
        self._new_orientation = 1
        self._v = 0.0
        self._s_est: float | None = None
        self._steps: list[Step] = []
        self._plan: DetourPlan | None = None
        self._detect: tuple[float, float, float | None] | None = None
        self._align = _Align()
        self._rest_s = 0.0
        self._retries = 0
        self._mark = 0.0
        self._seek_limit_m = 0.0
        self.stop_tolerance_m = track.q_m / 10
        self.recoveries: list[tuple[float, float]] = []  # (stamp, position) at each lock

    # ---- keyboard / console ------------------------------------------------------------
    def check_destination(self, d_m: float) -> float:
        L, m = self.track.length_m, self.s.end_margin_m
        if not math.isfinite(d_m):
            raise ValueError(f"destination D={d_m!r} is not a number of metres")
        if self.track.closed:
            if not 0.0 <= d_m < L:
                raise ValueError(f"destination D={d_m:g} m is off the track: this loop has "
                                 f"positions 0 <= D < {L:g} m")
        elif not 0.0 <= d_m <= L:
            raise ValueError(f"destination D={d_m:g} m is off the track: positions run "
                             f"0..{L:g} m")
        elif not m <= d_m <= L - m:
            raise ValueError(f"destination D={d_m:g} m is unreachable: the vehicle cannot stop "
                             f"within {m:g} m of a track end; use {m:g}..{L - m:g} m")
        return d_m

    def set_destination(self, d_m: float) -> None:
        self.destination_m = self.last_destination_m = self.check_destination(d_m)
        self.done = False
        self._retries = 0
        if self.state in (NavState.IDLE, NavState.STOP):
            self._enter(NavState.FOLLOW if self.pos.locked else NavState.ACQUIRE,
                        f"destination D={d_m:g} m")

    def stop(self) -> None:
        """Operator stop: brake now and forget the destination."""
        self.destination_m = None
        self._enter(NavState.STOP, "stop requested")

    def position_m(self) -> float | None:
        return self.pos.position_m(self.odo.travel_m)

    def describe_state(self) -> tuple[str, str, str]:
        return self.state.value, self.pos.status.state.name, self.message

    # ---- the control step ----------------------------------------------------------------
    def step(self, x: AgvInput) -> WheelSpeeds:
        dt = 0.0 if self._last_stamp is None else x.stamp_s - self._last_stamp
        self._t = self._last_stamp = x.stamp_s
        h0 = self.odo.heading
        self.odo.curvature_bias_1_m = self.guide.beta_1_m
        ds = self.odo.update(x.wheel_rad[0], x.wheel_rad[1], dt)
        dth = self.odo.heading - h0 - self.guide.beta_1_m * ds  # uncorrected: beta learns on it
        on_path = self.state in (NavState.ACQUIRE, NavState.FOLLOW, NavState.STOP,
                                 NavState.IDLE)
        if on_path:
            self.pos.update(x.heads, self.odo.travel_m, self.odo.speed_m_s)
            p = self.position_m()
            if p is not None:
                self._s_est = p
            elif self._s_est is not None:
                self._s_est += self.pos.orientation * ds
            kappa = self._kappa()
            self.guide.update(x.heads[self._gl].guide, x.heads[self._gr].guide, ds, dth, kappa)
        v, w = self._dispatch(x, dt)
        return self._wheels(v, w, dt)

    def _dispatch(self, x: AgvInput, dt: float) -> tuple[float, float]:
        st = self.state
        if st is NavState.ABORT or st is NavState.IDLE:
            return 0.0, 0.0
        if st is NavState.ALIGN:
            return self._align_state(x)
        return getattr(self, "_" + st.value.lower())(x, dt)  # type: ignore[no-any-return]

    def _kappa(self) -> float:
        if self._s_est is None:
            return 0.0
        return self.path.curvature_at(self._s_est) * self.pos.orientation

    def _wheels(self, v: float, w: float, dt: float) -> WheelSpeeds:
        a = self.s.command_accel_m_s2 * dt
        self._v += max(-a, min(a, v - self._v))
        if v == 0.0 and abs(self._v) < a:
            self._v = 0.0
        half = 0.5 * self.vehicle.wheelbase_m
        r = self.vehicle.wheel_radius_m
        return WheelSpeeds((self._v - w * half) / r, (self._v + w * half) / r)

    def _enter(self, state: NavState, note: str = "") -> None:
        self.state = state
        self.events.append(NavEvent(self._t, state.value, self.position_m(), note))

    def _abort(self, why: str) -> tuple[float, float]:
        self.message = why
        self._enter(NavState.ABORT, why)
        return 0.0, 0.0

    # ---- states --------------------------------------------------------------------------
    def _track(self, v: float) -> tuple[float, float]:
        if self.guide.lost_travel_m > 0.05:
            return self._abort("guide-path lost: both guide heads off the tape for 5 cm")
        return v, self.guide.rate(self._v, self._kappa())

    def _obstacle(self, x: AgvInput) -> bool:
        return self._v > 0.0 and x.range_m < self.s.detect_m

    def _acquire(self, x: AgvInput, dt: float) -> tuple[float, float]:
        if self.pos.locked:
            p = self.position_m()
            assert p is not None
            self.recoveries.append((x.stamp_s, p))
            self._enter(NavState.FOLLOW, "absolute position recovered")
            return self._follow(x, dt)
        if self._obstacle(x):
            return self._start_avoid(x)
        limit = 4 * (self.track.n + self.pos.decoder.look_ahead) * self.track.q_m + 0.5
        if self.odo.travel_m - self._mark > limit:
            return self._abort(f"no lock after {limit:.2f} m of guide-path")
        return self._track(self.s.acquire_m_s)

    def _remaining(self, p: float) -> float:
        assert self.destination_m is not None
        r = self.pos.orientation * (self.destination_m - p)
        if self.track.closed:
            L = self.track.length_m
            r %= L
            if r > L - 0.2:
                r -= L
        return r

    def _follow(self, x: AgvInput, dt: float) -> tuple[float, float]:
        if self.destination_m is None:
            self._enter(NavState.STOP, "no destination")
            return 0.0, 0.0
        p = self.position_m()
        if p is None:  # not LOCKED: keep moving slowly, never brake or stop on it
            direction = 1.0 if self._v >= 0 else -1.0
            if self._obstacle(x):
                return self._start_avoid(x)
            return self._track(direction * max(self.s.creep_m_s, min(abs(self._v),
                                                                      self.s.acquire_m_s)))
        r = self._remaining(p)
        v_now = self.odo.speed_m_s
        stop_dist = v_now * v_now / (2 * self.vehicle.max_wheel_accel_m_s2) + abs(v_now) * dt
        if abs(r) <= max(self.stop_tolerance_m, stop_dist) and r * v_now >= 0:
            self._enter(NavState.STOP, f"at D={self.destination_m:g} m")
            return 0.0, 0.0
        if r > 0 and self._obstacle(x):
            return self._start_avoid(x)
        speed = min(self.s.cruise_m_s, math.sqrt(2 * self.s.brake_m_s2 * abs(r)))
        return self._track(math.copysign(max(speed, self.s.creep_m_s), r))

    def _stop(self, x: AgvInput, dt: float) -> tuple[float, float]:
        at_rest = abs(self.odo.speed_m_s) < 1e-3 and abs(self._v) < 1e-9
        self._rest_s = self._rest_s + dt if at_rest else 0.0
        if self._rest_s >= 0.2 and not self.done:
            p = self.position_m()
            if (self.destination_m is not None and p is not None and self._retries < 3
                    and abs(self._remaining(p)) > self.track.q_m / 4):
                self._retries += 1
                self._enter(NavState.FOLLOW, "re-approach")
            else:
                self.done = True
        return 0.0, 0.0

    # ---- the detour ----------------------------------------------------------------------
    def _start_avoid(self, x: AgvInput) -> tuple[float, float]:
        ahead = self.vehicle.range_sensor_x_m + x.range_m
        p = self.position_m()
        self._detect = (self.odo.travel_m, ahead, p)
        if p is not None and self.destination_m is not None:
            r = self._remaining(p)
            span = ahead + self.s.detour_beyond_m
            if ahead - self.vehicle.body_radius_m - 0.05 <= r <= span:
                self.message = (f"destination D={self.destination_m:g} m is unreachable: an "
                                f"obstacle lies about {ahead:.2f} m ahead of P={p:.3f} m, "
                                "in front of D")
                self.destination_m = None
                self._enter(NavState.STOP, self.message)
                return 0.0, 0.0
        self._plan = None
        self._steps = [Step("brake")]
        self._enter(NavState.AVOID, f"obstacle {x.range_m:.2f} m ahead of the range sensor")
        self.pos.restart(self.pos.orientation, x.heads)  # leaving the path: no fix to keep
        return 0.0, 0.0

    def _plan_detour(self) -> DetourPlan:
        assert self._detect is not None
        t0, ahead, p0 = self._detect
        o = self.pos.orientation
        along = t0 + ahead + self.s.detour_beyond_m - self.odo.travel_m
        x0, y0, h0 = self.odo.x, self.odo.y, self.odo.heading
        if p0 is None:
            tx, ty, hp = x0 + along * math.cos(h0), y0 + along * math.sin(h0), h0
            if self._s_est is not None:
                self._s_est += o * along
        else:
            p_now = p0 + o * (self.odo.travel_m - t0)
            s_t = p_now + o * along
            if self.track.closed:
                s_t %= self.track.length_m
            vx, vy, vh = self.path.pose_at(p_now)
            wx, wy, wh = self.path.pose_at(s_t)
            flip = 0.0 if o == 1 else math.pi
            rot = h0 - (vh + flip)
            c, s = math.cos(rot), math.sin(rot)
            dx, dy = wx - vx, wy - vy
            tx, ty, hp = x0 + c * dx - s * dy, y0 + s * dx + c * dy, wh + flip + rot
            self._s_est = s_t
        return plan_detour(x0, y0, h0, self.s.detour_side, self.s.detour_offset_m, tx, ty, hp)

    def _run_steps(self) -> tuple[float, float] | None:
        """Execute the head of the step list; None when the list is done."""
        while self._steps:
            st = self._steps[0]
            out = self._do(st)
            if out is not None:
                return out
            self._steps.pop(0)
        return None

    def _do(self, st: Step) -> tuple[float, float] | None:
        if st.kind == "brake":
            if abs(self.odo.speed_m_s) < 2e-3 and abs(self.odo.rate_rad_s) < 5e-3 \
                    and self._v == 0.0:
                return None
            return 0.0, 0.0
        if st.kind == "turn_to":
            err = wrap_angle(st.heading_rad - self.odo.heading)
            if abs(err) < 2e-3:
                return None
            w = max(-self.s.turn_rate_rad_s, min(self.s.turn_rate_rad_s, 3.0 * err))
            return 0.0, math.copysign(max(abs(w), 0.03), w)
        dx, dy = st.x_m - self.odo.x, st.y_m - self.odo.y
        h = self.odo.heading
        along = dx * math.cos(h) + dy * math.sin(h)
        if along < 0.003:
            return None
        bearing = wrap_angle(math.atan2(dy, dx) - h) if along > 0.05 else 0.0
        v = min(self.s.detour_m_s, math.sqrt(2 * self.s.brake_m_s2 * along), 0.02 + along)
        return v, max(-0.5, min(0.5, 2.0 * bearing))

    def _avoid(self, x: AgvInput, dt: float) -> tuple[float, float]:
        out = self._run_steps()
        if out is not None:
            return out
        if self._plan is None:
            self._plan = self._plan_detour()
            self._steps = list(self._plan.steps)
            return 0.0, 0.0
        self._mark = self.odo.travel_m
        self._seek_limit_m = self._seek_limit()
        self._enter(NavState.SEEK, f"detour done, driving toward the path (at most "
                                   f"{self._seek_limit_m:.2f} m)")
        return self._seek(x, dt)

    def _seek_limit(self) -> float:
        """How far SEEK drives before giving up: the side-step plus a margin, plus the
        lateral error the dead reckoning may have gathered over the detour (a few
        percent of the distance driven: ``seek_drift_per_m``)."""
        assert self._detect is not None
        driven = abs(self.odo.travel_m - self._detect[0])
        return self.s.detour_offset_m + self.s.seek_margin_m + self.s.seek_drift_per_m * driven

    def _hold(self, heading: float, v: float) -> tuple[float, float]:
        return v, max(-0.3, min(0.3, 2.0 * wrap_angle(heading - self.odo.heading)))

    def _seek(self, x: AgvInput, dt: float) -> tuple[float, float]:
        assert self._plan is not None
        if any(h.guide for h in x.heads):
            self._align = _Align(start_travel_m=self.odo.travel_m,
                                 target_heading_rad=self.odo.heading)
            self._enter(NavState.ALIGN, "a head sees the guide-path")
            return self._align_state(x)
        if self.odo.travel_m - self._mark > self._seek_limit_m:
            return self._abort(f"guide-path not found after the detour: no head saw it "
                               f"within {self._seek_limit_m:.2f} m of the detour's end")
        return self._hold(self._plan.seek_heading_rad, self.s.seek_m_s)

    def _align_state(self, x: AgvInput) -> tuple[float, float]:
        a, t = self._align, self.odo.travel_m
        if a.phase == "cross":
            for i, hd in enumerate(x.heads):
                if hd.guide:
                    if a.enter[i] is None:
                        a.enter[i] = t
                    a.leave[i] = None
                elif a.enter[i] is not None and a.leave[i] is None:
                    a.leave[i] = t
            if all(v is not None for v in a.leave) or t - a.start_travel_m > 0.15:
                missing = [self.vehicle.layout.heads[i].name for i in range(4)
                           if a.enter[i] is None or a.leave[i] is None]
                if missing:
                    return self._abort(f"ALIGN: head(s) {missing} did not cross the guide-path")
                mids = [0.5 * (e + lv) for e, lv in zip(a.enter, a.leave)  # type: ignore[operator]
                        ]
                xy = [(h.x_m, h.y_m) for h in self.vehicle.layout.heads]
                x0, beta = fit_alignment(xy, mids)
                a.target_travel_m, a.phase = x0, "back"
                a.target_heading_rad = self.odo.heading - beta
            return self._hold(a.target_heading_rad, self.s.align_m_s)
        if a.phase == "back":
            err = a.target_travel_m - t
            if abs(err) < 5e-4 and abs(self.odo.speed_m_s) < 2e-3:
                a.phase = "rotate"
                self._steps = [Step("turn_to", heading_rad=a.target_heading_rad), Step("brake")]
                return 0.0, 0.0
            v = max(-self.s.align_m_s, min(self.s.align_m_s, 2.0 * err))
            return v, 0.0
        out = self._run_steps()
        if out is not None:
            return out
        if not all(h.guide for h in x.heads):
            return self._abort("ALIGN: not all four heads on the guide-path after aligning ("
                               + "".join(str(h.guide) for h in x.heads) + ")")
        self._begin_turn()
        return 0.0, 0.0

    def _begin_turn(self) -> None:
        assert self._plan is not None
        o = self.pos.orientation
        new_o = o
        if (not self.track.closed and self._s_est is not None and self.destination_m is not None
                and (self.destination_m - self._s_est) * o < 0):
            new_o = -o
        if not self.vehicle.layout.supports(new_o):
            new_o = o
        turn = self._plan.side * (1 if new_o == o else -1)
        self._new_orientation = new_o
        self._steps = [Step("turn_to", heading_rad=self.odo.heading + turn * math.pi / 2),
                       Step("brake")]
        self._enter(NavState.TURN, f"all four heads on the guide-path; turning "
                                   f"{'left' if turn > 0 else 'right'} 90 deg, facing "
                                   f"{'+' if new_o > 0 else '-'} along the code")

    def _turn(self, x: AgvInput, dt: float) -> tuple[float, float]:
        out = self._run_steps()
        if out is not None:
            return out
        self.pos.restart(self._new_orientation, x.heads)
        self.guide.reset(x.heads[self._gl].guide, x.heads[self._gr].guide)
        self._mark = self.odo.travel_m
        self._enter(NavState.ACQUIRE, "on the path; reading the code")
        return self._acquire(x, dt)
