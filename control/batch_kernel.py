"""The compiled inner loop of ``control.batch``: one scenario's closed loop in floats; and
the one RK4 step of eq. (36) the simulated plant takes (``rk4_step3``).

NumPy over columns (one array op per formula term, the scenarios as columns) reaches 450-560
ns per scenario-step for the RK4 plant alone on the development machine (``bench_speed``,
``numpy_rk4_ns``): 1800-2200 simulated seconds per wall second before any regulator or
metric, under the 2000 of issue 16. So the loop is compiled with numba: the same formulas as
the scalar path (``tomei3._make_acceleration3``, ``dynamics.rk4_step3``, the laws of
``control.pd`` / ``pid`` / ``adaptive_pd``), written once more for floats, in the same order
of operations, so that the batch matches the scalar path to rounding (tested to 1e-9).
``apd_params`` is ``AdaptivePD.for_gravity_parameters``: p^ = (b1^, b2^), E(q) = ((0, 0),
(c2, c23), (0, c23)), its sums (which start at 0) written out term by term.

Regulator codes: see ``CODES``. Nothing here validates: ``control.batch`` does.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

CODES = {"pd": 0, "pd_exact": 1, "pd_setpoint": 2, "pid": 3, "pid_g": 4, "apd": 5,
         "apd_params": 6}
MAX_RANGE = 1e3   # control.divergence: MAX_POSITION_RAD = MAX_VELOCITY_RAD_S
TOLERANCE = 1e-9  # a rise of V smaller than this relative to V is rounding


@njit(cache=True, inline="always")
def _acc(th: np.ndarray, f: np.ndarray, q2: float, q3: float, qd1: float, qd2: float,
         qd3: float, u1: float, u2: float, u3: float) -> tuple[float, float, float]:
    return _acc_trig(th, f, math.cos(q2), math.sin(q2), math.cos(q3), math.sin(q3),
                     qd1, qd2, qd3, u1, u2, u3)


@njit(cache=True, inline="always")
def _acc_trig(th: np.ndarray, f: np.ndarray, c2: float, s2: float, c3: float, s3: float,
              qd1: float, qd2: float, qd3: float, u1: float, u2: float,
              u3: float) -> tuple[float, float, float]:
    # the sines and cosines come in: the first RK4 stage shares them with the sample's
    # regulator and error (trigonometry is most of the time of this loop)
    a1, a2, a3, a4, a5, a6, a7, a8, b1, b2 = (th[0], th[1], th[2], th[3], th[4], th[5],
                                              th[6], th[7], th[8], th[9])
    c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
    d3_11 = -2.0 * a3 * c23 * s23 - a4 * c2 * s23
    d2_11 = -2.0 * a2 * c2 * s2 + d3_11 - a4 * s2 * c23
    d3_22 = -a4 * s3
    d3_23 = -a7 * s3
    b2c23 = b2 * c23
    # the viscous friction is taken from u first, as tomei3's with_friction does
    u1, u2, u3 = u1 - f[0] * qd1, u2 - f[1] * qd2, u3 - f[2] * qd3
    r1 = u1 - qd1 * (d2_11 * qd2 + d3_11 * qd3)
    r2 = (u2 - qd3 * (d3_22 * qd2 + d3_23 * qd3) + 0.5 * d2_11 * qd1 * qd1
          - b1 * c2 - b2c23)
    r3 = u3 + 0.5 * (d3_11 * qd1 * qd1 + d3_22 * qd2 * qd2) - b2c23
    m22 = a5 + a4 * c3
    m23 = a6 + a7 * c3
    det = m22 * a8 - m23 * m23
    return ((r1 / (a1 + a2 * c2 * c2 + a3 * c23 * c23 + a4 * c2 * c23),
             (a8 * r2 - m23 * r3) / det, (m22 * r3 - m23 * r2) / det))


@njit(cache=True, inline="always")
def _rk4_rest(th: np.ndarray, f: np.ndarray, x1: float, x2: float, x3: float, v1: float,
              v2: float, v3: float, u1: float, u2: float, u3: float, h: float, a1: float,
              a2: float, a3: float) -> tuple[tuple[float, float, float],
                                             tuple[float, float, float]]:
    """``dynamics.rk4_step3`` once the first stage's acceleration (a1, a2, a3) is known:
    the three other stages and the step, in the same order of operations. (q1 does not
    enter eq. (36): the stages' positions of joint 1 are not formed.)"""
    k = 0.5 * h
    w1, w2, w3 = v1 + k * a1, v2 + k * a2, v3 + k * a3
    b1, b2, b3 = _acc(th, f, x2 + k * v2, x3 + k * v3, w1, w2, w3, u1, u2, u3)
    y1, y2, y3 = v1 + k * b1, v2 + k * b2, v3 + k * b3
    c1, c2, c3 = _acc(th, f, x2 + k * w2, x3 + k * w3, y1, y2, y3, u1, u2, u3)
    z1, z2, z3 = v1 + h * c1, v2 + h * c2, v3 + h * c3
    d1, d2, d3 = _acc(th, f, x2 + h * y2, x3 + h * y3, z1, z2, z3, u1, u2, u3)
    s = h / 6.0
    return ((x1 + s * (v1 + 2.0 * (w1 + y1) + z1), x2 + s * (v2 + 2.0 * (w2 + y2) + z2),
             x3 + s * (v3 + 2.0 * (w3 + y3) + z3)),
            (v1 + s * (a1 + 2.0 * (b1 + c1) + d1), v2 + s * (a2 + 2.0 * (b2 + c2) + d2),
             v3 + s * (a3 + 2.0 * (b3 + c3) + d3)))


@njit(cache=True)
def rk4_step3(th: np.ndarray, f: np.ndarray, x1: float, x2: float, x3: float, v1: float,
              v2: float, v3: float, u1: float, u2: float, u3: float,
              h: float) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """One RK4 step of eq. (36) with u held, compiled: ``dynamics.rk4_step3`` with
    ``Tomei3.acceleration3`` (parameters ``th`` = a1..a8, b1, b2 and viscous friction
    ``f``), the same operations in the same order, so the same result to the bit. What the
    simulated plant steps with (``Tomei3.compiled_step``): 0.9 us a call against 5.8 us in
    Python, on the development machine."""
    a1, a2, a3 = _acc(th, f, x2, x3, v1, v2, v3, u1, u2, u3)
    return _rk4_rest(th, f, x1, x2, x3, v1, v2, v3, u1, u2, u3, h, a1, a2, a3)


@njit(cache=True, inline="always")
def _clip(u: float, lim: float) -> tuple[float, int]:
    if u > lim:
        return lim, 1
    if u < -lim:
        return -lim, -1
    return u, 0


@njit(cache=True, inline="always")
def _hand(q1: float, c2: float, s2: float, c23: float, s23: float, l2: float,
          l3: float) -> tuple[float, float, float]:
    """The end effector (tomei3.end_effector_position) from cos/sin of q2 and q2 + q3."""
    reach = l2 * c2 + l3 * c23
    return math.cos(q1) * reach, math.sin(q1) * reach, l2 * s2 + l3 * s23


@njit(cache=True)
def run_batch(code: int, steps: int, h: float, substeps: int, q_init: np.ndarray,
              qd_init: np.ndarray,
              q0: np.ndarray, kp: np.ndarray, kd: np.ndarray, ki: np.ndarray,
              gamma: np.ndarray, beta: np.ndarray, lim: np.ndarray, plant_th: np.ndarray,
              model_th: np.ndarray, friction: np.ndarray, ka: np.ndarray, kb: np.ndarray,
              links: np.ndarray, true_kg: np.ndarray, nominal_kg: np.ndarray,
              thresholds_mm: np.ndarray, lyapunov: bool, record: bool,
              settle_s: np.ndarray, final_err: np.ndarray, peak: np.ndarray,
              final_est: np.ndarray, diverged_at: np.ndarray, rise_frac: np.ndarray,
              q_log: np.ndarray, qd_log: np.ndarray, u_log: np.ndarray,
              est_log: np.ndarray) -> None:
    """Every scenario j over ``steps`` samples of period ``h``, the plant integrated in
    ``substeps`` RK4 steps per period; results into the output arrays (NaN = none)."""
    l2, l3 = links[0], links[1]
    hs = h / substeps  # dynamics.hold_and_integrate's step
    nthr = thresholds_mm.shape[0]
    last_above = np.empty(nthr, dtype=np.int64)
    for j in range(q_init.shape[0]):
        x1, x2, x3 = q_init[j, 0], q_init[j, 1], q_init[j, 2]
        v1, v2, v3 = qd_init[j, 0], qd_init[j, 1], qd_init[j, 2]
        r1, r2, r3 = q0[j, 0], q0[j, 1], q0[j, 2]
        p1, p2, p3 = _hand(r1, math.cos(r2), math.sin(r2), math.cos(r2 + r3),
                           math.sin(r2 + r3), l2, l3)
        th, mth = plant_th[j], model_th[j]
        kp1, kp2, kp3 = kp[j, 0], kp[j, 1], kp[j, 2]
        kd1, kd2, kd3 = kd[j, 0], kd[j, 1], kd[j, 2]
        ki1, ki2, ki3 = ki[j, 0], ki[j, 1], ki[j, 2]
        lim1, lim2, lim3 = lim[j, 0], lim[j, 1], lim[j, 2]
        g, bt = gamma[j], beta[j]
        m_hat = nominal_kg[j]
        p1_hat, p2_hat = mth[8], mth[9]  # apd_params: (b1, b2) at the nominal payload
        i1 = i2 = i3 = 0.0  # PID integrals
        # e^(q0) of pd_setpoint, with the model's parameters
        cq2, cq23 = math.cos(r2), math.cos(r2 + r3)
        e0_2 = mth[8] * cq2 + mth[9] * cq23
        e0_3 = mth[9] * cq23
        for i in range(nthr):
            last_above[i] = -1
        pk, err, v_prev, rises = 0.0, math.nan, math.nan, 0
        diverged = math.nan
        n_rows = 0
        last_est = m_hat
        for k in range(steps):
            t = k * h
            e1, e2, e3 = x1 - r1, x2 - r2, x3 - r3
            c2, c23 = math.cos(x2), math.cos(x2 + x3)
            s2, c3, s3 = math.sin(x2), math.cos(x3), math.sin(x3)
            g2 = g3 = 0.0
            if code == 5:  # apd: (b m^ - kp e - kd v) + e_A, b = e_B(q)
                g2, g3 = kb[0] * c2 + kb[1] * c23, kb[1] * c23
                u1 = 0.0 * m_hat - kp1 * e1 - kd1 * v1 + 0.0
                u2 = g2 * m_hat - kp2 * e2 - kd2 * v2 + (ka[0] * c2 + ka[1] * c23)
                u3 = g3 * m_hat - kp3 * e3 - kd3 * v3 + ka[1] * c23
            elif code == 6:  # apd_params: E(q) p^ - kp e - kd v
                u1 = (0.0 + 0.0 * p1_hat + 0.0 * p2_hat) - kp1 * e1 - kd1 * v1
                u2 = (0.0 + c2 * p1_hat + c23 * p2_hat) - kp2 * e2 - kd2 * v2
                u3 = (0.0 + 0.0 * p1_hat + c23 * p2_hat) - kp3 * e3 - kd3 * v3
            elif code <= 2:  # pd, pd_exact, pd_setpoint: e^ - kp e - kd v
                if code == 2:
                    h2, h3 = e0_2, e0_3
                else:
                    b2c23 = mth[9] * c23
                    h2, h3 = mth[8] * c2 + b2c23, b2c23
                u1 = 0.0 - kp1 * e1 - kd1 * v1
                u2 = h2 - kp2 * e2 - kd2 * v2
                u3 = h3 - kp3 * e3 - kd3 * v3
            else:  # pid, pid_g: -kp e - kd v - ki s (+ e^)
                u1 = -kp1 * e1 - kd1 * v1 - ki1 * i1
                u2 = -kp2 * e2 - kd2 * v2 - ki2 * i2
                u3 = -kp3 * e3 - kd3 * v3 - ki3 * i3
                if code == 4:
                    b2c23 = mth[9] * c23
                    u1 = u1 + 0.0
                    u2 = u2 + (mth[8] * c2 + b2c23)
                    u3 = u3 + b2c23
            u1, f1 = _clip(u1, lim1)
            u2, f2 = _clip(u2, lim2)
            u3, f3 = _clip(u3, lim3)
            # control.divergence.check_arm_state on the sample and its torque
            if not (abs(x1) <= MAX_RANGE and abs(x2) <= MAX_RANGE and abs(x3) <= MAX_RANGE
                    and abs(v1) <= MAX_RANGE and abs(v2) <= MAX_RANGE
                    and abs(v3) <= MAX_RANGE and math.isfinite(u1) and math.isfinite(u2)
                    and math.isfinite(u3)):
                diverged = t
                break
            n_rows = k + 1
            if code == 6:  # AdaptivePD.for_gravity_parameters.payload_estimate_kg
                m_hat = (p1_hat - ka[0]) / kb[0]
            last_est = m_hat  # row k's estimate, before its update (control.simulate)
            y1, y2, y3 = _hand(x1, c2, s2, c23, math.sin(x2 + x3), l2, l3)
            err = 1000.0 * math.sqrt((y1 - p1) ** 2 + (y2 - p2) ** 2 + (y3 - p3) ** 2)
            for i in range(nthr):
                if not err < thresholds_mm[i]:
                    last_above[i] = k
            pk = max(pk, abs(u1), abs(u2), abs(u3))
            if record:
                q_log[k, j, 0], q_log[k, j, 1], q_log[k, j, 2] = x1, x2, x3
                qd_log[k, j, 0], qd_log[k, j, 1], qd_log[k, j, 2] = v1, v2, v3
                u_log[k, j, 0], u_log[k, j, 1], u_log[k, j, 2] = u1, u2, u3
                est_log[k, j] = m_hat if code >= 5 else math.nan
            if code >= 5:
                scale = 2.0 / (1.0 + 2.0 * (e1 * e1 + e2 * e2 + e3 * e3))
                if lyapunov:
                    bv1 = (th[0] + th[1] * c2 * c2 + th[2] * c23 * c23
                           + th[3] * c2 * c23) * v1
                    m23 = th[5] + th[6] * c3
                    bv2 = (th[4] + th[3] * c3) * v2 + m23 * v3
                    bv3 = m23 * v2 + th[7] * v3
                    if code == 5:
                        pe = m_hat - true_kg[j]
                        pe2 = pe * pe
                    else:  # (p^ - p)^T (p^ - p), p = the plant's (b1, b2)
                        pe, pf = p1_hat - th[8], p2_hat - th[9]
                        pe2 = pe * pe + pf * pf
                    val = (g * (0.5 * (v1 * bv1 + v2 * bv2 + v3 * bv3)
                                + 0.5 * (kp1 * e1 * e1 + kp2 * e2 * e2 + kp3 * e3 * e3))
                           + scale * (e1 * bv1 + e2 * bv2 + e3 * bv3) + pe2 / (2.0 * bt))
                    if val - v_prev > TOLERANCE * abs(v_prev):
                        rises += 1
                    v_prev = val
                s1, s2_, s3_ = g * v1 + scale * e1, g * v2 + scale * e2, g * v3 + scale * e3
                if code == 5:
                    rate = 0.0 * s1 + g2 * s2_ + g3 * s3_
                    m_hat = m_hat - bt * h * rate
                else:  # p^_j -= beta h (E^T s)_j, the sum from 0
                    kh = bt * h
                    p1_hat, p2_hat = (p1_hat - kh * (0.0 + 0.0 * s1 + c2 * s2_ + 0.0 * s3_),
                                      p2_hat - kh * (0.0 + 0.0 * s1 + c23 * s2_ + c23 * s3_))
            elif code >= 3:
                # -Ki e pushes u down when e > 0: integrating e > 0 deepens a lower limit
                if not ((f1 == -1 and e1 > 0.0) or (f1 == 1 and e1 < 0.0)):
                    i1 = i1 + e1 * h
                if not ((f2 == -1 and e2 > 0.0) or (f2 == 1 and e2 < 0.0)):
                    i2 = i2 + e2 * h
                if not ((f3 == -1 and e3 > 0.0) or (f3 == 1 and e3 < 0.0)):
                    i3 = i3 + e3 * h
            # RK4 over the period in substeps, u held (dynamics.hold_and_integrate); the
            # first stage of the first step shares the sample's sines and cosines
            a1, a2, a3 = _acc_trig(th, friction, c2, s2, c3, s3, v1, v2, v3, u1, u2, u3)
            (x1, x2, x3), (v1, v2, v3) = _rk4_rest(th, friction, x1, x2, x3, v1, v2, v3,
                                                  u1, u2, u3, hs, a1, a2, a3)
            for _ in range(substeps - 1):
                (x1, x2, x3), (v1, v2, v3) = rk4_step3(th, friction, x1, x2, x3, v1, v2, v3,
                                                       u1, u2, u3, hs)
        diverged_at[j] = diverged
        ok = math.isnan(diverged)
        for i in range(nthr):
            settle_s[j, i] = ((last_above[i] + 1) * h if ok and last_above[i] + 1 < n_rows
                              else math.nan)
        final_err[j] = err if ok else math.nan
        peak[j] = pk
        final_est[j] = last_est if ok and code >= 5 else math.nan
        rise_frac[j] = rises / max(1, n_rows - 1) if lyapunov and code >= 5 else math.nan
