"""Error bounds of the integer steps against the float laws, derived from the formats.

Reference: the float law evaluated on the same wire values, i.e. q = r q_counts,
q0 = r q0_counts, qd = r v / 2^V, m^ = payload_raw 2^-(P+X), exact cos (r = 2 pi / N).
Notation: h_F = 2^-(F+1) is the largest error of one rounding into Q.F (round half up
errs by (-1/2, +1/2] LSB); D(c) = |c_raw 2^-f - c| is the quantization error of a
constant c (``Constant.error``); ec = cos-table bound + phase bound (``trig``).

Torque of joint i, torque units (U), in the accumulator Q.T:

    |u_fix - u_float| <= 1/2                                   final rounding to units
                       + D(kp_i) |q~_i| + h_T                  -Kp q~
                       + D(kd_i) |v_i|  + h_T                  -Kd qd
                       + sum_j [|b_j| ec + D(b_j)(|cos_j| + ec) + h_T]      gravity e_A or e^
                       + eB_err |m| + (|eB_i| + eB_err) h_P + h_T           e_B m^ (APD)

    eB_err = sum_j [|s_j| ec + D(s_j)(|cos_j| + ec)] + k h_EB  (k products into Q.EB)

and a torque limit L differs from its integer form by at most 1/2 U (the clamp is
1-Lipschitz). Payload increment, kg, stage by stage (x~ = r q~ in Q27, d = 1 + 2 x~^T x~):

    e_x   = D(r) |q~_i| + h_27                       e_d  = 2 sum_i [(2|x~_i| + e_x) e_x + h_30]
    e_sc  = 2 e_d / max(1, d - e_d)^2 + h_29        (scale = 2/d, the division rounds half up)
    e_w   = (2/d + e_sc) e_x + |x~_i| e_sc + h_S    e_gv = D(gamma_v) |v_i| + h_S
    e_y   = sum_i [(|eB_i| + eB_err) (e_w + e_gv) + |s_i| eB_err + h_Z]
    |dm_fix - dm_float| <= (beta_dt + D(beta_dt)) e_y + D(beta_dt) |y| + h_(P+X)

A relative slack of 1e-12 covers the float64 evaluation of the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.control.fixed.derive import Constant, Derivation

SLACK = 1e-12


def _h(frac_bits: int) -> float:
    return math.ldexp(1.0, -frac_bits - 1)


@dataclass(frozen=True)
class StepBounds:
    torque_units: tuple[float, ...]     # per joint, torque units
    increment_kg: float | None          # payload increment, kg (APD only)


def cos_error(d: Derivation) -> float:
    """Bound on |cos_fix - cos| for the angles the laws use (q2 and q2 + q3)."""
    return d.cos_table.error_bound() + d.phase.error_bound_rad


def _angles(d: Derivation, q: tuple[int, ...]) -> tuple[float, float]:
    r = d.rad_per_count
    return math.cos(r * q[1]), math.cos(r * (q[1] + q[2]))


def _gravity_terms(d: Derivation, b: tuple[Constant, Constant], cos: tuple[float, float],
                   out_frac: int) -> tuple[float, float, float, float]:
    """(value_2, value_3, bound_2, bound_3) of (b1 c2 + b2 c23, b2 c23) rounded into Q.out."""
    ec = cos_error(d)
    t = [abs(bj.value) * ec + abs(bj.error) * (abs(cj) + ec) + _h(out_frac)
         for bj, cj in zip(b, cos)]
    v2 = b[0].value * cos[0] + b[1].value * cos[1]
    return v2, b[1].value * cos[1], t[0] + t[1], t[1]


def torque_bounds(d: Derivation, q: tuple[int, ...], v: tuple[int, ...],
                  gravity: tuple[Constant, Constant] | None,
                  payload_raw: int | None = None,
                  cos: tuple[float, float] | None = None) -> tuple[float, ...]:
    """Per-joint bound on |u_fix - u_float| (torque units) at the wire values q, v.

    ``cos`` overrides (cos q2, cos(q2 + q3)), for envelope scans."""
    t = d.fmt("accumulator").frac_bits
    e = [qi - q0 for qi, q0 in zip(q, d.setpoint_counts)]
    out = []
    cos = cos or _angles(d, q)
    g = (0.0, 0.0, 0.0, 0.0) if gravity is None else _gravity_terms(d, gravity, cos, t)
    eb = _regressor(d, cos) if payload_raw is not None else (0.0, 0.0, 0.0, 0.0)
    m = 0.0 if payload_raw is None else abs(d.fmt("integrator").to_float(payload_raw))
    h_p = _h(d.fmt("payload").frac_bits)
    for i in range(3):
        kp, kd = d.c(f"kp[{i}]"), d.c(f"kd[{i}]")
        b = 0.5 + abs(kp.error) * abs(e[i]) + abs(kd.error) * abs(v[i]) + 2 * _h(t)
        size = abs(kp.value * e[i]) + abs(kd.value * v[i])
        if i > 0:
            b += g[1 + i]
            size += abs(g[i - 1])
            if payload_raw is not None:
                eb_v, eb_err = eb[i - 1], eb[1 + i]
                b += eb_err * m + (abs(eb_v) + eb_err) * h_p + _h(t)
                size += abs(eb_v) * m
        out.append(b + SLACK * size)
    return tuple(out)


def _regressor(d: Derivation, cos: tuple[float, float]) -> tuple[float, float, float, float]:
    consts = (d.c("gravity_payload[b1]"), d.c("gravity_payload[b2]"))
    return _gravity_terms(d, consts, cos, d.fmt("regressor").frac_bits)


def increment_bound(d: Derivation, q: tuple[int, ...], v: tuple[int, ...],
                    cos: tuple[float, float] | None = None) -> float:
    """Bound on |dm_fix - dm_float| (kg) of one adaptation step at the wire values q, v."""
    r = d.c("r_rad")
    cos = cos or _angles(d, q)
    eb2, eb3, err2, err3 = _regressor(d, cos)
    eb, eb_err = (0.0, eb2, eb3), (0.0, err2, err3)
    x = [d.rad_per_count * (qi - q0) for qi, q0 in zip(q, d.setpoint_counts)]
    e_x = [abs(r.error) * abs(qi - q0) + _h(27) for qi, q0 in zip(q, d.setpoint_counts)]
    e_d = 2.0 * sum((2.0 * abs(xi) + ei) * ei + _h(30) for xi, ei in zip(x, e_x))
    dd = 1.0 + 2.0 * sum(xi * xi for xi in x)
    e_sc = 2.0 * e_d / max(1.0, dd - e_d) ** 2 + _h(29)
    h_s, h_z = _h(d.fmt("s").frac_bits), _h(d.fmt("y").frac_bits)
    gv = d.c("gamma_v")
    e_y, y = 0.0, 0.0
    for i in range(3):
        e_w = (2.0 / dd + e_sc) * e_x[i] + abs(x[i]) * e_sc + h_s
        e_gv = abs(gv.error) * abs(v[i]) + h_s
        s = gv.value * v[i] + 2.0 * x[i] / dd
        y += eb[i] * s
        e_y += (abs(eb[i]) + eb_err[i]) * (e_w + e_gv) + abs(s) * eb_err[i] + h_z
    bdt = d.c("beta_dt")
    dm = abs(bdt.value * y)
    return ((abs(bdt.value) + abs(bdt.error)) * e_y + abs(bdt.error) * abs(y)
            + _h(d.fmt("integrator").frac_bits) + SLACK * dm)


def pid_increment_bound(d: Derivation, q: tuple[int, ...]) -> tuple[float, ...]:
    """Per-joint bound on the PID integral increment error, torque units."""
    t = d.fmt("accumulator").frac_bits
    return tuple(abs(d.c(f"ki_dt[{i}]").error) * abs(qi - q0) + _h(t)
                 for i, (qi, q0) in enumerate(zip(q, d.setpoint_counts)))


def worst_case(d: Derivation, max_error_rad: float = math.pi) -> StepBounds:
    """The largest point bounds over a scan of |q~| in [0, max_error_rad] (equal on every
    joint) at |qd| = max_speed_rad_s, |m^| = max_payload_kg and |cos| = 1: the bounds grow
    with |qd|, |m^| and |cos|, so this is the envelope's worst case up to the scan."""
    v = round(d.fixed.max_speed_rad_s / d.rad_per_count * 2 ** d.fmt("velocity").frac_bits)
    m = d.fmt("integrator").from_float(d.fixed.max_payload_kg)
    gravity = (d.c("gravity_known[b1]"), d.c("gravity_known[b2]"))
    top = round(max_error_rad / d.rad_per_count)
    errors = sorted({0, top} | {round(top * 2.0 ** (-k / 4)) for k in range(120)})
    torque = [0.0, 0.0, 0.0]
    increment = 0.0
    for e in errors:
        q = tuple(q0 + e for q0 in d.setpoint_counts)
        tb = torque_bounds(d, q, (v, v, v), gravity, m, cos=(1.0, 1.0))
        torque = [max(a, b) for a, b in zip(torque, tb)]
        increment = max(increment, increment_bound(d, q, (v, v, v), cos=(1.0, 1.0)))
    return StepBounds(tuple(torque), increment)
