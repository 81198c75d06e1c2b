"""The integer steps: PD (14)/(5)/(6), PID, and the adaptive PD (19)-(20) on the payload.

Each law is a pure discrete update on ints only, at the fixed period of its
:class:`~control.fixed.derive.Derivation` (every float was converted there):

    step(state, q, v) -> (u, limit_active, next_state)

q: joint positions, encoder counts (int32). v: velocities, counts/s Q.V (int32).
u: torques, torque units (int32), clamped to the limits; limit_active as in
:class:`control.types.TorqueCommand`. States are NamedTuples of ints whose last
field counts the saturations so far (zero in the operating envelope).

Torque, in the 64-bit accumulator (torque units Q.T), q~ = q - q0 in counts,
c2 = cos q2 and c23 = cos(q2 + q3) from the table:

    acc_i = g_i(c2, c23) [+ eB_i(c2, c23) m] - kp_i q~_i - kd_i v_i [- z_i]
    u_i   = clamp(rshift(acc_i, T), -lim_i, lim_i)

with every product rounded half up into Q.T (``rshift``). The formats and the
error of each term against the float law are derived in :mod:`control.fixed.bounds`.
"""

from __future__ import annotations

from typing import NamedTuple

from control.fixed.derive import Constant, Derivation
from control.fixed.qformat import (INT32_MAX, Saturations, add64, div_round, rshift, sat32,
                                   sat64)


class PDFixedState(NamedTuple):
    saturations: int


class PIDFixedState(NamedTuple):
    integral: tuple[int, ...]   # z_i = sum_k ki dt r/U q~_i[k], torque units Q.T (int64)
    saturations: int


class APDFixedState(NamedTuple):
    payload: int                # m^, kg in the integrator format Q.(P+X) (int64)
    saturations: int


class Gravity:
    """g(q) = (0, b1 c2 + b2 c23, b2 c23) for two coefficients, into format Q.out (ints)."""

    def __init__(self, b1: Constant, b2: Constant, cos_frac: int, out_frac: int) -> None:
        self.b1, self.b2 = b1.raw, b2.raw
        self.sh1 = b1.fmt.frac_bits + cos_frac - out_frac
        self.sh2 = b2.fmt.frac_bits + cos_frac - out_frac

    def __call__(self, c2: int, c23: int, sat: Saturations) -> tuple[int, int]:
        t2 = rshift(self.b2 * c23, self.sh2, sat)
        return add64(rshift(self.b1 * c2, self.sh1, sat), t2, sat), t2


class _Law:
    """The parts every law shares: set point, PD gains, cosines, limiter."""

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant] | None) -> None:
        self.derivation = d
        t = d.fmt("accumulator").frac_bits
        self.t = t
        self.q0 = d.setpoint_counts
        self.kp = tuple(d.c(f"kp[{i}]").raw for i in range(3))
        self.kd = tuple(d.c(f"kd[{i}]").raw for i in range(3))
        self.sh_kp = tuple(d.c(f"kp[{i}]").fmt.frac_bits - t for i in range(3))
        # kd is in torque units per velocity LSB: v enters as a plain integer
        self.sh_kd = tuple(d.c(f"kd[{i}]").fmt.frac_bits - t for i in range(3))
        self.limits = d.torque_limit_units
        self.cos_table, self.phase = d.cos_table, d.phase
        cos_frac = d.fmt("cos").frac_bits
        self.gravity = None if gravity is None else Gravity(*gravity, cos_frac, t)

    def _cosines(self, q: tuple[int, ...], sat: Saturations) -> tuple[int, int]:
        cos, phase = self.cos_table.cos, self.phase.phase
        return cos(phase(q[1], sat), sat), cos(phase(sat32(q[1] + q[2], sat), sat), sat)

    def _pd(self, q: tuple[int, ...], v: tuple[int, ...],
            sat: Saturations) -> tuple[list[int], list[int]]:
        """(q~ in counts, -kp q~ - kd v in Q.T) per joint."""
        e = [sat32(qi - q0, sat) for qi, q0 in zip(q, self.q0)]
        acc = [-add64(rshift(kp * ei, skp, sat), rshift(kd * vi, skd, sat), sat)
               for kp, kd, skp, skd, ei, vi in zip(self.kp, self.kd, self.sh_kp, self.sh_kd, e, v)]
        return e, acc

    def _limit(self, acc: list[int], sat: Saturations) -> tuple[tuple[int, ...], tuple[int, ...]]:
        u, flags = [], []
        for a, lim in zip(acc, self.limits):
            x = sat32(rshift(a, self.t, sat), sat)
            if x > lim:
                u.append(lim)
                flags.append(1)
            elif x < -lim:
                u.append(-lim)
                flags.append(-1)
            else:
                u.append(x)
                flags.append(0)
        return tuple(u), tuple(flags)

    def _with_gravity(self, acc: list[int], c2: int, c23: int, sat: Saturations) -> None:
        if self.gravity is not None:
            g2, g3 = self.gravity(c2, c23, sat)
            acc[1] = add64(acc[1], g2, sat)
            acc[2] = add64(acc[2], g3, sat)


class FixedPD(_Law):
    """u = g(q) - Kp q~ - Kd qd, eqs. (5)/(14); with ``at_setpoint`` g(q0), eq. (6)."""

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant],
                 at_setpoint: bool = False) -> None:
        super().__init__(d, gravity)
        self.at_setpoint = at_setpoint
        self._g_q0: tuple[int, int] | None = None
        if at_setpoint:
            sat = Saturations()
            c2, c23 = self._cosines(self.q0, sat)
            assert self.gravity is not None
            self._g_q0 = self.gravity(c2, c23, sat)

    def initial_state(self) -> PDFixedState:
        return PDFixedState(0)

    def step(self, state: PDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], PDFixedState]:
        sat = Saturations()
        _, acc = self._pd(q, v, sat)
        if self._g_q0 is not None:
            acc[1] = add64(acc[1], self._g_q0[0], sat)
            acc[2] = add64(acc[2], self._g_q0[1], sat)
        else:
            c2, c23 = self._cosines(q, sat)
            self._with_gravity(acc, c2, c23, sat)
        u, flags = self._limit(acc, sat)
        return u, flags, PDFixedState(_count(state.saturations, sat))


class FixedPID(_Law):
    """u = [g(q)] - Kp q~ - Kd qd - z, z[k+1] = z[k] + Ki dt q~[k] unless it deepens a limit."""

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant] | None) -> None:
        super().__init__(d, gravity)
        self.ki = tuple(d.c(f"ki_dt[{i}]").raw for i in range(3))
        self.sh_ki = tuple(d.c(f"ki_dt[{i}]").fmt.frac_bits - self.t for i in range(3))

    def initial_state(self) -> PIDFixedState:
        return PIDFixedState((0, 0, 0), 0)

    def step(self, state: PIDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], PIDFixedState]:
        sat = Saturations()
        e, acc = self._pd(q, v, sat)
        acc = [add64(a, -z, sat) for a, z in zip(acc, state.integral)]
        if self.gravity is not None:
            self._with_gravity(acc, *self._cosines(q, sat), sat)
        u, flags = self._limit(acc, sat)
        z_next = tuple(
            z if (f == -1 and ei > 0) or (f == 1 and ei < 0)
            else add64(z, rshift(ki * ei, sh, sat), sat)
            for z, ei, f, ki, sh in zip(state.integral, e, flags, self.ki, self.sh_ki))
        return u, flags, PIDFixedState(z_next, _count(state.saturations, sat))


class FixedAPD(_Law):
    """Adaptive PD on the payload (Section VI form of (19)-(20)), integer fixed step.

        u     = e_A(q) + e_B(q) m^ - Kp q~ - Kd qd                                (19)
        m^+   = m^ - beta dt e_B(q)^T [gamma qd + 2 q~ / (1 + 2 q~^T q~)]         (20)

    m^ is kept in the 64-bit integrator Q.(P+X); the torque uses it rounded to Q.P.
    """

    def __init__(self, d: Derivation) -> None:
        super().__init__(d, (d.c("gravity_known[b1]"), d.c("gravity_known[b2]")))
        cos_frac = d.fmt("cos").frac_bits
        self.eb_frac = d.fmt("regressor").frac_bits
        self.regressor = Gravity(d.c("gravity_payload[b1]"), d.c("gravity_payload[b2]"),
                                 cos_frac, self.eb_frac)
        p, acc_frac = d.fmt("payload").frac_bits, d.fmt("integrator").frac_bits
        self.sh_m = acc_frac - p
        self.sh_em = self.eb_frac + p - self.t
        self.payload0 = d.c("payload0").raw
        self.acc_max = INT32_MAX << self.sh_m
        r, gv, bdt = d.c("r_rad"), d.c("gamma_v"), d.c("beta_dt")
        qt, s_frac, y_frac = d.fmt("qt_rad").frac_bits, d.fmt("s").frac_bits, d.fmt("y").frac_bits
        self.r, self.sh_r = r.raw, r.fmt.frac_bits - qt
        self.sh_sq = 2 * qt - d.fmt("sumsq").frac_bits
        self.one_sumsq = 1 << d.fmt("sumsq").frac_bits
        # scale = 2 / d in Q.S29 = 2^(1 + 29 + 30) / (d in Q.30)
        self.scale_num = 1 << (1 + d.fmt("scale").frac_bits + d.fmt("sumsq").frac_bits)
        self.sh_w = d.fmt("scale").frac_bits + qt - s_frac
        self.gv, self.sh_gv = gv.raw, gv.fmt.frac_bits - s_frac  # rad per velocity LSB
        self.sh_y = self.eb_frac + s_frac - y_frac
        self.bdt, self.sh_dm = bdt.raw, bdt.fmt.frac_bits + y_frac - acc_frac

    def initial_state(self) -> APDFixedState:
        return APDFixedState(self.payload0, 0)

    def step(self, state: APDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], APDFixedState]:
        sat = Saturations()
        e, acc = self._pd(q, v, sat)
        c2, c23 = self._cosines(q, sat)
        self._with_gravity(acc, c2, c23, sat)
        eb2, eb3 = self.regressor(c2, c23, sat)
        eb = (0, sat32(eb2, sat), sat32(eb3, sat))
        m = sat32(rshift(state.payload, self.sh_m, sat), sat)
        acc[1] = add64(acc[1], rshift(eb[1] * m, self.sh_em, sat), sat)
        acc[2] = add64(acc[2], rshift(eb[2] * m, self.sh_em, sat), sat)
        u, flags = self._limit(acc, sat)
        dm = self.increment(e, v, eb, sat)
        p_next = sat64(state.payload - dm, sat)
        if p_next > self.acc_max or p_next < -self.acc_max:  # keep m^ within its int32 form
            sat.count += 1
            p_next = self.acc_max if p_next > 0 else -self.acc_max
        return u, flags, APDFixedState(p_next, _count(state.saturations, sat))

    def increment(self, e: list[int], v: tuple[int, ...], eb: tuple[int, int, int],
                  sat: Saturations) -> int:
        """beta dt e_B^T s in the integrator format, s = gamma qd + 2 q~ / (1 + 2 q~^T q~)."""
        qr = [sat32(rshift(self.r * ei, self.sh_r, sat), sat) for ei in e]
        sumsq = 0
        for x in qr:
            sumsq = add64(sumsq, rshift(x * x, self.sh_sq, sat), sat)
        d = add64(self.one_sumsq, add64(sumsq, sumsq, sat), sat)
        scale_q = div_round(self.scale_num, d, sat)  # Q.29, <= 2^30
        y = 0
        for x, vi, ebi in zip(qr, v, eb):
            s = sat32(add64(rshift(scale_q * x, self.sh_w, sat),
                            rshift(self.gv * vi, self.sh_gv, sat), sat), sat)
            y = add64(y, rshift(ebi * s, self.sh_y, sat), sat)
        return rshift(self.bdt * sat32(y, sat), self.sh_dm, sat)


def _count(total: int, sat: Saturations) -> int:
    return min(total + sat.count, INT32_MAX)
