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

Every product is int32 x int32 -> int64, rounded half up into its target format:
``(a * b + h) >> s`` with h = 2^(s-1) (h = 0 for s = 0), the rule of
:mod:`control.fixed.qformat`. Overflow policy, as the firmware would have it:
each 64-bit expression is bounded at construction from its operands' words
(:class:`Term`, :func:`prove_sum`), so its overflow is impossible and is not
re-checked per step; a configuration for which a bound fails is rejected. Every
narrowing to an int32 (q~, q2 + q3, x~, s, y, e_B, m^, u) and every state
accumulator (z, m^) can saturate, and is checked, saturated and counted.
"""

from __future__ import annotations

from typing import NamedTuple

from rtloop.control.fixed.derive import Constant, Derivation
from rtloop.control.fixed.qformat import INT32_MAX, INT32_MIN, INT64_MAX, Saturations, sat32
from rtloop.control.fixed.settings import FixedConfigError

_INT32_ABS = 1 << 31
_MIN32, _MAX32 = INT32_MIN, INT32_MAX  # the common in-range test is inlined; sat32 counts
_PRODUCT = 1 << 62  # the largest |a b| of two int32 words


class PDFixedState(NamedTuple):
    saturations: int


class PIDFixedState(NamedTuple):
    integral: tuple[int, ...]   # z_i = sum_k ki dt r/U q~_i[k], torque units Q.T (int64)
    saturations: int


class APDFixedState(NamedTuple):
    payload: int                # m^, kg in the integrator format Q.(P+X) (int64)
    saturations: int


class Term(NamedTuple):
    """``(raw * x + half) >> shift``: a constant times an int32, rounded into a format."""

    raw: int
    shift: int
    half: int
    bound: int  # largest |result| for any int32 x

    @classmethod
    def of(cls, name: str, raw: int, shift: int, other_abs: int = _INT32_ABS) -> Term:
        if shift < 0:
            raise FixedConfigError(
                f"{name}: its product would need a left shift of {-shift} bit(s) into the "
                "accumulator and could overflow 64 bits; lower [fixed] accumulator_frac_bits")
        half = (1 << (shift - 1)) if shift else 0
        return cls(raw, shift, half, (abs(raw) * other_abs + half) >> shift)


def const_term(c: Constant, x_frac: int, out_frac: int) -> Term:
    return Term.of(c.name, c.raw, c.fmt.frac_bits + x_frac - out_frac)


def prove_sum(name: str, bounds: list[int]) -> None:
    """Reject a configuration in which a sum of int64 terms could leave int64."""
    if sum(bounds) > INT64_MAX:
        raise FixedConfigError(f"{name}: the sum of its terms is only bounded by "
                               f"{sum(bounds):.3e} > 2^63 - 1; lower [fixed] accumulator_frac_bits")


class _Law:
    """The parts every law shares: set point, PD terms, cosines, gravity, limiter."""

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant] | None) -> None:
        self.derivation = d
        self.t = t = d.fmt("accumulator").frac_bits
        self.half_t = 1 << (t - 1) if t else 0
        self.q0 = d.setpoint_counts
        # kd is in torque units per velocity LSB: v enters as a plain integer
        self.kp = tuple(const_term(d.c(f"kp[{i}]"), 0, t) for i in range(3))
        self.kd = tuple(const_term(d.c(f"kd[{i}]"), 0, t) for i in range(3))
        self.limits = d.torque_limit_units
        self.cos_table, self.phase = d.cos_table, d.phase
        lo = d.cos_table.low_bits
        self._trig = (d.cos_table.values, lo, (1 << lo) - 1, 1 << (lo - 1),
                      d.phase.counts_per_rev, d.phase.mult)
        cos_frac = d.fmt("cos").frac_bits
        self.g = None if gravity is None else tuple(const_term(b, cos_frac, t) for b in gravity)
        self.bounds = [[k.bound, kd.bound] + ([] if self.g is None else [self.g[0].bound,
                                                                        self.g[1].bound])
                       for k, kd in zip(self.kp, self.kd)]

    def _prove(self, extra: list[int]) -> None:
        for i, b in enumerate(self.bounds):  # + half_t: the final rounding add
            prove_sum(f"torque accumulator of joint {i + 1}", b + extra + [self.half_t])

    def _cosines(self, q: tuple[int, ...], sat: Saturations) -> tuple[int, int]:
        """(cos q2, cos(q2 + q3)) in Q.C: CosTable.cos of PhaseConverter.phase, inlined."""
        q2, q23 = q[1], q[1] + q[2]
        if not _MIN32 <= q23 <= _MAX32:
            q23 = sat32(q23, sat)
        if not self.phase.exact:
            cos, phase = self.cos_table.cos, self.phase.phase
            return cos(phase(q2, sat), sat), cos(phase(q23, sat), sat)
        # (b - a) l < 2^31 2^(32-b) <= 2^58: no overflow; the phase is exact for N = 2^n
        vals, lo, mask, half, n, mult = self._trig
        p2 = (q2 % n) * mult & 0xFFFFFFFF
        p23 = (q23 % n) * mult & 0xFFFFFFFF
        i, j = p2 >> lo, p23 >> lo
        a, b = vals[i], vals[j]
        return (a + (((vals[i + 1] - a) * (p2 & mask) + half) >> lo),
                b + (((vals[j + 1] - b) * (p23 & mask) + half) >> lo))

    def _pd(self, q: tuple[int, ...], v: tuple[int, ...],
            sat: Saturations) -> tuple[list[int], list[int]]:
        """(q~ in counts, -kp q~ - kd v in Q.T) per joint."""
        e = [x if _MIN32 <= (x := qi - q0) <= _MAX32 else sat32(x, sat)
             for qi, q0 in zip(q, self.q0)]
        acc = [-((kr * ei + kh) >> ks) - ((dr * vi + dh) >> ds)
               for (kr, ks, kh, _), (dr, ds, dh, _), ei, vi in zip(self.kp, self.kd, e, v)]
        return e, acc

    def _add_gravity(self, acc: list[int], c2: int, c23: int) -> None:
        if self.g is not None:
            g1, g2 = self.g
            t2 = (g2.raw * c23 + g2.half) >> g2.shift
            acc[1] += ((g1.raw * c2 + g1.half) >> g1.shift) + t2
            acc[2] += t2

    def _limit(self, acc: list[int], sat: Saturations) -> tuple[tuple[int, ...], tuple[int, ...]]:
        u, flags = [], []
        t, half = self.t, self.half_t
        for a, lim in zip(acc, self.limits):
            x = (a + half) >> t
            if not _MIN32 <= x <= _MAX32:
                x = sat32(x, sat)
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


class FixedPD(_Law):
    """u = g(q) - Kp q~ - Kd qd, eqs. (5)/(14); with ``at_setpoint`` g(q0), eq. (6)."""

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant],
                 at_setpoint: bool = False) -> None:
        super().__init__(d, gravity)
        self._prove([])
        self._g_q0: list[int] | None = None
        if at_setpoint:
            sat = Saturations()
            self._g_q0 = [0, 0, 0]
            self._add_gravity(self._g_q0, *self._cosines(self.q0, sat))

    def initial_state(self) -> PDFixedState:
        return PDFixedState(0)

    def step(self, state: PDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], PDFixedState]:
        sat = Saturations()
        _, acc = self._pd(q, v, sat)
        if self._g_q0 is not None:
            acc = [a + g for a, g in zip(acc, self._g_q0)]
        else:
            self._add_gravity(acc, *self._cosines(q, sat))
        u, flags = self._limit(acc, sat)
        return u, flags, PDFixedState(_count(state.saturations, sat))


class FixedPID(_Law):
    """u = [g(q)] - Kp q~ - Kd qd - z, z[k+1] = z[k] + Ki dt q~[k] unless it deepens a limit.

    z is clamped to +-(2^31 - 1) torque units (more than the int32 output can use).
    """

    def __init__(self, d: Derivation, gravity: tuple[Constant, Constant] | None) -> None:
        super().__init__(d, gravity)
        self.ki = tuple(const_term(d.c(f"ki_dt[{i}]"), 0, self.t) for i in range(3))
        self.z_max = INT32_MAX << self.t
        self._prove([self.z_max])
        for i, ki in enumerate(self.ki):
            prove_sum(f"integral of joint {i + 1}", [self.z_max, ki.bound])

    def initial_state(self) -> PIDFixedState:
        return PIDFixedState((0, 0, 0), 0)

    def step(self, state: PIDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], PIDFixedState]:
        sat = Saturations()
        e, acc = self._pd(q, v, sat)
        acc = [a - z for a, z in zip(acc, state.integral)]
        if self.g is not None:
            self._add_gravity(acc, *self._cosines(q, sat))
        u, flags = self._limit(acc, sat)
        z_next = []
        for z, ei, f, ki in zip(state.integral, e, flags, self.ki):
            if not ((f == -1 and ei > 0) or (f == 1 and ei < 0)):
                z += (ki.raw * ei + ki.half) >> ki.shift
                if z > self.z_max or z < -self.z_max:
                    sat.count += 1
                    z = self.z_max if z > 0 else -self.z_max
            z_next.append(z)
        return u, flags, PIDFixedState(tuple(z_next), _count(state.saturations, sat))


class FixedAPD(_Law):
    """Adaptive PD on the payload (Section VI form of (19)-(20)), integer fixed step.

        u     = e_A(q) + e_B(q) m^ - Kp q~ - Kd qd                                (19)
        m^+   = m^ - beta dt e_B(q)^T [gamma qd + 2 q~ / (1 + 2 q~^T q~)]         (20)

    m^ is kept in the 64-bit integrator Q.(P+X), clamped to what fits Q.P in an int32;
    the torque uses it rounded to Q.P.
    """

    def __init__(self, d: Derivation) -> None:
        super().__init__(d, (d.c("gravity_known[b1]"), d.c("gravity_known[b2]")))
        f = {name: d.fmt(name).frac_bits for name in
             ("cos", "regressor", "payload", "integrator", "qt_rad", "sumsq", "scale", "s", "y")}
        self.eb = tuple(const_term(d.c(f"gravity_payload[b{j}]"), f["cos"], f["regressor"])
                        for j in (1, 2))
        self.m = Term.of("payload", 1, f["integrator"] - f["payload"])
        self.em = Term.of("e_B m^", 1, f["regressor"] + f["payload"] - self.t, _PRODUCT)
        self.payload0 = d.c("payload0").raw
        self.acc_max = INT32_MAX << self.m.shift
        self.r = const_term(d.c("r_rad"), 0, f["qt_rad"])
        self.sq = Term.of("x~^2", 1, 2 * f["qt_rad"] - f["sumsq"], _PRODUCT)
        self.one = 1 << f["sumsq"]
        self.scale_num = 1 << (1 + f["scale"] + f["sumsq"])  # 2 / d in Q.29 = 2^60 / d_q30
        self.w = Term.of("scale x~", 1, f["scale"] + f["qt_rad"] - f["s"], _PRODUCT)
        self.gv = const_term(d.c("gamma_v"), 0, f["s"])
        self.y = Term.of("e_B s", 1, f["regressor"] + f["s"] - f["y"], _PRODUCT)
        self.dm = const_term(d.c("beta_dt"), f["y"], f["integrator"])
        self._prove([self.em.bound])
        prove_sum("e_B of joint 2", [self.eb[0].bound, self.eb[1].bound])
        d_max = self.one + 6 * self.sq.bound
        prove_sum("1 + 2 x~^T x~", [d_max])
        prove_sum("2^60 + d/2", [self.scale_num, d_max >> 1])
        prove_sum("scale x~ + gamma qd", [self.w.bound, self.gv.bound])
        prove_sum("e_B^T s", [self.y.bound] * 3)
        prove_sum("m^ - dm", [self.acc_max, self.dm.bound])

    def initial_state(self) -> APDFixedState:
        return APDFixedState(self.payload0, 0)

    def step(self, state: APDFixedState, q: tuple[int, ...], v: tuple[int, ...]
             ) -> tuple[tuple[int, ...], tuple[int, ...], APDFixedState]:
        sat = Saturations()
        e, acc = self._pd(q, v, sat)
        c2, c23 = self._cosines(q, sat)
        self._add_gravity(acc, c2, c23)
        b1, b2 = self.eb
        t2 = (b2.raw * c23 + b2.half) >> b2.shift
        eb = (0, sat32(((b1.raw * c2 + b1.half) >> b1.shift) + t2, sat), sat32(t2, sat))
        m = sat32((state.payload + self.m.half) >> self.m.shift, sat)
        em = self.em
        acc[1] += (eb[1] * m + em.half) >> em.shift
        acc[2] += (eb[2] * m + em.half) >> em.shift
        u, flags = self._limit(acc, sat)
        p_next = state.payload - self.increment(e, v, eb, sat)
        if p_next > self.acc_max or p_next < -self.acc_max:
            sat.count += 1
            p_next = self.acc_max if p_next > 0 else -self.acc_max
        return u, flags, APDFixedState(p_next, _count(state.saturations, sat))

    def increment(self, e: list[int], v: tuple[int, ...], eb: tuple[int, int, int],
                  sat: Saturations) -> int:
        """beta dt e_B^T s in the integrator format, s = gamma qd + 2 q~ / (1 + 2 q~^T q~).

        x~ = r q~ (Q27 rad), d = 1 + 2 x~^T x~ (Q30), scale = 2/d = (2^60 + d/2) // d (Q29).
        """
        rr, rs, rh, _ = self.r
        _, qs, qh, _ = self.sq
        _, ws, wh, _ = self.w
        gr, gs, gh, _ = self.gv
        _, ys, yh, _ = self.y
        dr, ds, dh, _ = self.dm
        x = [xi if _MIN32 <= (xi := (rr * ei + rh) >> rs) <= _MAX32 else sat32(xi, sat)
             for ei in e]
        d = self.one + 2 * (((x[0] * x[0] + qh) >> qs) + ((x[1] * x[1] + qh) >> qs)
                            + ((x[2] * x[2] + qh) >> qs))
        scale = (self.scale_num + (d >> 1)) // d  # both > 0: C's truncating / is floor here
        y = 0
        for xi, vi, ebi in zip(x, v, eb):
            s = ((scale * xi + wh) >> ws) + ((gr * vi + gh) >> gs)
            if not _MIN32 <= s <= _MAX32:
                s = sat32(s, sat)
            y += (ebi * s + yh) >> ys
        return (dr * sat32(y, sat) + dh) >> ds


def _count(total: int, sat: Saturations) -> int:
    return min(total + sat.count, INT32_MAX)
