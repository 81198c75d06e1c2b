"""M closed loops at once: the float regulators and the RK4 ZOH plant over NumPy arrays.

The scalar path (``control.simulate`` with one regulator object) runs one scenario in plain
Python. A question such as "for which gains, payloads and initial errors does the adaptive PD
converge?" needs thousands. Here every scenario is a column: its own gains, payloads, set
point and initial state, the state of all of them arrays of shape (3, M) (one row per joint),
advanced together by the same formulas as the scalar path:

- the regulators of ``control.factory``: ``pd`` (14), ``pd_exact`` (5), ``pd_setpoint`` (6),
  ``pid`` and ``pid_g`` (forward Euler integral, conditional anti-windup), ``apd`` (19)-(20)
  in the form of Section VI (forward Euler adaptation), each torque clipped to its limit;
- the arm of eq. (36) (``control.tomei3``), RK4 over each period with the torque held.

A scenario whose state leaves the physical range (``control.divergence``) is stopped there
(its state NaN from then on) and reported with the time. Trajectories are kept only on
request (``record=True``: N x M x 3 floats); the metrics of a sweep are accumulated on the
way: settling times, final error, peak torque, final estimate, and how often the Lyapunov
function of Theorem 4 rose (``lyapunov``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rtloop.control.casestudy import SETTLING_THRESHOLDS_MM
from rtloop.control.divergence import MAX_POSITION_RAD, MAX_VELOCITY_RAD_S
from rtloop.control.tomei3 import ArmParameters

BATCH_REGULATORS = ("pd", "pd_exact", "pd_setpoint", "pid", "pid_g", "apd")
#: a rise of V smaller than this, relative to V, is rounding, not a rise
LYAPUNOV_RISE_TOLERANCE = 1e-9

Array = np.ndarray


@dataclass(frozen=True)
class BatchScenarios:
    """M scenarios; every field has one entry (or row of three, per joint) per scenario.

    q_init_rad, setpoint_rad, kp, kd, ki, torque_limit_nm: (M, 3); gamma, beta,
    true_payload_kg, nominal_payload_kg: (M,). ``qd_init_rad_s`` defaults to rest.
    """

    q_init_rad: Array
    setpoint_rad: Array
    true_payload_kg: Array
    nominal_payload_kg: Array
    kp: Array
    kd: Array
    ki: Array
    gamma: Array
    beta: Array
    torque_limit_nm: Array
    qd_init_rad_s: Array | None = None
    params: ArmParameters = field(default_factory=ArmParameters)

    def __post_init__(self) -> None:
        m = len(self.gamma)
        for name in ("q_init_rad", "setpoint_rad", "kp", "kd", "ki", "torque_limit_nm"):
            shape = np.shape(getattr(self, name))
            if shape != (m, 3):
                raise ValueError(f"{name}: shape {shape}: expected ({m}, 3), one row of three "
                                 "joints per scenario")
        for name in ("beta", "true_payload_kg", "nominal_payload_kg"):
            shape = np.shape(getattr(self, name))
            if shape != (m,):
                raise ValueError(f"{name}: shape {shape}: expected ({m},), one per scenario")
        for name in ("kp", "kd", "ki", "gamma", "beta", "torque_limit_nm"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all(v > 0.0):  # also refuses NaN
                raise ValueError(f"{name}: every entry must be > 0 (a gain, a limit)")
        for name in ("true_payload_kg", "nominal_payload_kg"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.all((v >= 0.0) & np.isfinite(v)):
                raise ValueError(f"{name}: every entry must be a finite mass >= 0 kg")

    @property
    def size(self) -> int:
        return len(self.gamma)


@dataclass(frozen=True)
class BatchResult:
    """What ``simulate_batch`` measured, one entry per scenario (M,) unless said otherwise.

    settling_s: threshold name ("1mm", ...) -> first time after which the error stays below
    it to the end, NaN if never. diverged_at_s: NaN if the scenario stayed in range.
    lyapunov_rise_fraction: fraction of sample-to-sample steps where V rose (NaN when not
    computed). t_s, q_rad, qd_rad_s, torque_nm, payload_estimate_kg: the trajectories
    (N,), (N, M, 3), (N, M) with ``record=True``, else None.
    """

    settling_s: dict[str, Array]
    final_error_mm: Array
    peak_torque_nm: Array
    final_estimate_kg: Array
    diverged_at_s: Array
    lyapunov_rise_fraction: Array
    t_s: Array | None = None
    q_rad: Array | None = None
    qd_rad_s: Array | None = None
    torque_nm: Array | None = None
    payload_estimate_kg: Array | None = None


class _Arm:
    """The arm of eq. (36) for M payloads: the ten parameters as (M,) rows, and its model."""

    def __init__(self, params: ArmParameters, payload_kg: Array) -> None:
        m = np.asarray(payload_kg, dtype=float)
        a0, sa = np.array(params.a_0kg), np.array(params.a_slope_per_kg)
        self.a = a0[:, None] + sa[:, None] * m[None, :]      # (8, M)
        b0, sb = np.array(params.b_0kg), np.array(params.b_slope_per_kg)
        self.b = b0[:, None] + sb[:, None] * m[None, :]      # (2, M)
        self.friction = np.array(params.friction_nm_s_per_rad)[:, None]  # (3, 1)

    def gravity(self, c2: Array, c23: Array) -> tuple[Array, Array]:
        """e2, e3 (e1 = 0) from cos q2 and cos(q2 + q3)."""
        b2c23 = self.b[1] * c23
        return self.b[0] * c2 + b2c23, b2c23

    def acceleration(self, q: Array, v: Array, u: Array) -> Array:
        """qdd (3, M): the closed form of ``tomei3._make_acceleration3``, the same sums."""
        a1, a2, a3, a4, a5, a6, a7, a8 = self.a
        b1, b2 = self.b
        f1, f2, f3 = self.friction
        qd1, qd2, qd3 = v
        c2, s2, c3, s3 = np.cos(q[1]), np.sin(q[1]), np.cos(q[2]), np.sin(q[2])
        c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
        d3_11 = -2.0 * a3 * c23 * s23 - a4 * c2 * s23
        d2_11 = -2.0 * a2 * c2 * s2 + d3_11 - a4 * s2 * c23
        d3_22 = -a4 * s3
        d3_23 = -a7 * s3
        b2c23 = b2 * c23
        r1 = u[0] - qd1 * (d2_11 * qd2 + d3_11 * qd3) - f1 * qd1
        r2 = (u[1] - qd3 * (d3_22 * qd2 + d3_23 * qd3) + 0.5 * d2_11 * qd1 * qd1
              - b1 * c2 - b2c23 - f2 * qd2)
        r3 = u[2] + 0.5 * (d3_11 * qd1 * qd1 + d3_22 * qd2 * qd2) - b2c23 - f3 * qd3
        m22 = a5 + a4 * c3
        m23 = a6 + a7 * c3
        det = m22 * a8 - m23 * m23
        return np.stack((r1 / (a1 + a2 * c2 * c2 + a3 * c23 * c23 + a4 * c2 * c23),
                         (a8 * r2 - m23 * r3) / det, (m22 * r3 - m23 * r2) / det))

    def rk4(self, q: Array, v: Array, u: Array, h: float) -> tuple[Array, Array]:
        """One RK4 step with u held: ``dynamics.rk4_step3`` on columns."""
        k = 0.5 * h
        a = self.acceleration(q, v, u)
        w = v + k * a
        b = self.acceleration(q + k * v, w, u)
        y = v + k * b
        c = self.acceleration(q + k * w, y, u)
        z = v + h * c
        d = self.acceleration(q + h * y, z, u)
        s = h / 6.0
        return q + s * (v + 2.0 * (w + y) + z), v + s * (a + 2.0 * (b + c) + d)

    def lyapunov(self, q_err: Array, q: Array, v: Array, kp: Array, gamma: Array,
                 beta: Array, p_err: Array) -> Array:
        """V of Theorem 4 (see ``lyapunov_apd``) per scenario."""
        a1, a2, a3, a4, a5, a6, a7, a8 = self.a
        c2, c3, c23 = np.cos(q[1]), np.cos(q[2]), np.cos(q[1] + q[2])
        bv1 = (a1 + a2 * c2 * c2 + a3 * c23 * c23 + a4 * c2 * c23) * v[0]
        m23 = a6 + a7 * c3
        bv2 = (a5 + a4 * c3) * v[1] + m23 * v[2]
        bv3 = m23 * v[1] + a8 * v[2]
        kinetic = 0.5 * (v[0] * bv1 + v[1] * bv2 + v[2] * bv3)
        spring = 0.5 * np.sum(kp * q_err * q_err, axis=0)
        eps = 2.0 / (1.0 + 2.0 * np.sum(q_err * q_err, axis=0))
        cross = eps * (q_err[0] * bv1 + q_err[1] * bv2 + q_err[2] * bv3)
        out: Array = gamma * (kinetic + spring) + cross + p_err * p_err / (2.0 * beta)
        return out


def lyapunov_apd_doc() -> str:
    """The Lyapunov function that ``lyapunov_rise_fraction`` watches, as text."""
    return ("V = gamma (qd^T B(q) qd / 2 + q~^T Kp q~ / 2) + 2 q~^T B(q) qd / (1 + 2 q~^T q~) "
            "+ (m^ - m_p)^2 / (2 beta)")


def _end_effector(q1: Array, q2: Array, q3: Array, l2: float, l3: float) -> Array:
    reach = l2 * np.cos(q2) + l3 * np.cos(q2 + q3)
    return np.stack((np.cos(q1) * reach, np.sin(q1) * reach,
                     l2 * np.sin(q2) + l3 * np.sin(q2 + q3)))


def error_mm(q: Array, setpoint: Array, links: tuple[float, float]) -> Array:
    """End-effector distance to the set point, mm, per column of q (3, M)."""
    l2, l3 = links
    d = _end_effector(q[0], q[1], q[2], l2, l3) - _end_effector(*setpoint, l2, l3)
    out: Array = 1000.0 * np.sqrt(np.sum(d * d, axis=0))
    return out


def initial_offsets_rad(setpoint: Array, direction: Array, error_mm_: Array,
                        links: tuple[float, float] = (0.5, 0.5)) -> Array:
    """delta (M,) with |p(q0 - delta d) - p(q0)| = error, by bisection, for M scenarios.

    ``casestudy.initial_offset_rad`` for columns: setpoint and direction (3, M). Raises
    ValueError when an error is not reachable along its direction within pi rad.
    """
    target = np.asarray(error_mm_, dtype=float)

    def err(d: Array) -> Array:
        e: Array = error_mm(setpoint - d * direction, setpoint, links) - target
        return e

    lo, hi = np.zeros_like(target), np.full_like(target, 0.05)
    for _ in range(8):
        short = err(hi) < 0.0
        if not short.any():
            break
        lo, hi = np.where(short, hi, lo), np.where(short, 2.0 * hi, hi)
    if (err(hi) < 0.0).any():
        worst = float(target[err(hi) < 0.0].max())
        raise ValueError(f"initial error {worst:g} mm is not reachable from this set point "
                         "along its direction")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = err(mid) < 0.0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    out: Array = 0.5 * (lo + hi)
    return out


def simulate_batch(regulator: str, scenarios: BatchScenarios, duration_s: float,
                   period_s: float = 1e-3, record: bool = False,
                   lyapunov: bool = False) -> BatchResult:
    """Run ``regulator`` on every scenario for ``duration_s`` from its initial state.

    The sampling, the hold and the rows are those of ``control.simulate``: row k holds the
    sample at t_k = k h, the torque computed from it and the estimate before its update.
    ``lyapunov`` (apd only) counts the rises of V of Theorem 4 between samples.
    """
    if regulator not in BATCH_REGULATORS:
        raise ValueError(f"controller {regulator!r} has no batch form: choose one of "
                         f"{list(BATCH_REGULATORS)}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s = {duration_s!r}: must be a finite time > 0 s")
    sc = scenarios
    steps = int(round(duration_s / period_s)) + 1
    m = sc.size
    links = sc.params.link_lengths_m
    plant = _Arm(sc.params, sc.true_payload_kg)
    model = _Arm(sc.params, sc.true_payload_kg if regulator == "pd_exact"
                 else sc.nominal_payload_kg)
    col = lambda a: np.ascontiguousarray(np.asarray(a, dtype=float).T)  # noqa: E731
    q, q0 = col(sc.q_init_rad), col(sc.setpoint_rad)
    v = np.zeros_like(q) if sc.qd_init_rad_s is None else col(sc.qd_init_rad_s)
    kp, kd, ki, lim = col(sc.kp), col(sc.kd), col(sc.ki), col(sc.torque_limit_nm)
    gamma = np.asarray(sc.gamma, dtype=float)
    beta = np.asarray(sc.beta, dtype=float)
    true_kg = np.asarray(sc.true_payload_kg, dtype=float)
    p_hat = np.array(sc.nominal_payload_kg, dtype=float)
    integral = np.zeros_like(q)
    # the Section VI split e = e_A + e_B m_p: e_A and e_B are the arm at 0 kg and its slope
    par = sc.params
    (ka1, ka2), (kb1, kb2) = par.b_0kg, par.b_slope_per_kg
    e_q0 = np.zeros_like(q)
    e_q0[1], e_q0[2] = model.gravity(np.cos(q0[1]), np.cos(q0[1] + q0[2]))

    thresholds = {k: float(x) for k, x in SETTLING_THRESHOLDS_MM.items()}
    last_above = {k: np.full(m, -1) for k in thresholds}
    peak = np.zeros(m)
    diverged_at = np.full(m, np.nan)
    alive = np.ones(m, dtype=bool)
    rises = np.zeros(m)
    v_prev = np.full(m, np.nan)
    err = np.full(m, np.nan)
    est_log = q_log = qd_log = u_log = None
    if record:
        q_log, qd_log, u_log = (np.empty((steps, m, 3)) for _ in range(3))
        est_log = np.empty((steps, m))
    with np.errstate(all="ignore"):  # a diverging column turns to inf/nan: it is masked
        for k in range(steps):
            t = k * period_s
            qt = q - q0
            c2, c23 = np.cos(q[1]), np.cos(q[1] + q[2])
            if regulator == "apd":
                g2, g3 = kb1 * c2 + kb2 * c23, kb2 * c23        # e_B(q); e_B1 = e_A1 = 0
                u = np.stack((0.0 * p_hat - kp[0] * qt[0] - kd[0] * v[0] + 0.0,
                              g2 * p_hat - kp[1] * qt[1] - kd[1] * v[1] + (ka1 * c2 + ka2 * c23),
                              g3 * p_hat - kp[2] * qt[2] - kd[2] * v[2] + ka2 * c23))
            elif regulator in ("pd", "pd_exact", "pd_setpoint"):
                if regulator == "pd_setpoint":
                    e2, e3 = e_q0[1], e_q0[2]
                else:
                    e2, e3 = model.gravity(c2, c23)
                u = np.stack((0.0 - kp[0] * qt[0] - kd[0] * v[0],
                              e2 - kp[1] * qt[1] - kd[1] * v[1],
                              e3 - kp[2] * qt[2] - kd[2] * v[2]))
            else:  # pid, pid_g
                u = -kp * qt - kd * v - ki * integral
                if regulator == "pid_g":
                    e2, e3 = model.gravity(c2, c23)
                    u[0] = u[0] + 0.0
                    u[1] = u[1] + e2
                    u[2] = u[2] + e3
            upper, lower = u > lim, u < -lim
            u = np.where(upper, lim, np.where(lower, -lim, u))
            # the divergence check of control.simulate, on the sample and its torque
            bad = alive & ~((np.abs(q) <= MAX_POSITION_RAD).all(axis=0)
                            & (np.abs(v) <= MAX_VELOCITY_RAD_S).all(axis=0)
                            & np.isfinite(u).all(axis=0))
            if bad.any():
                diverged_at[bad] = t
                alive &= ~bad
            err = error_mm(q, q0, links)
            for key, thr in thresholds.items():
                above = ~(err < thr)  # NaN (diverged) counts as above
                last_above[key] = np.where(above, k, last_above[key])
            peak = np.maximum(peak, np.where(alive, np.abs(u).max(axis=0), 0.0))
            if lyapunov and regulator == "apd":
                val = plant.lyapunov(qt, q, v, kp, gamma, beta, p_hat - true_kg)
                rises += val - v_prev > LYAPUNOV_RISE_TOLERANCE * np.abs(v_prev)
                v_prev = val
            if record:
                assert q_log is not None and qd_log is not None and u_log is not None
                assert est_log is not None
                q_log[k], qd_log[k], u_log[k] = q.T, v.T, u.T
                est_log[k] = p_hat if regulator == "apd" else np.nan
            if not alive.any():
                break
            if regulator == "apd":
                scale = 2.0 / (1.0 + 2.0 * (qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2]))
                rate = (0.0 * (gamma * v[0] + scale * qt[0]) + g2 * (gamma * v[1] + scale * qt[1])
                        + g3 * (gamma * v[2] + scale * qt[2]))
                p_hat = p_hat - beta * period_s * rate
            elif regulator in ("pid", "pid_g"):
                # -Ki e pushes u down when e > 0: integrating e > 0 deepens a lower limit
                hold = (lower & (qt > 0.0)) | (upper & (qt < 0.0))
                integral = np.where(hold, integral, integral + qt * period_s)
            q, v = plant.rk4(q, v, u, period_s)
            q = np.where(alive, q, np.nan)
            v = np.where(alive, v, np.nan)
    n_rows = k + 1
    t_rows = np.arange(n_rows) * period_s
    settling = {}
    for key, last in last_above.items():
        s = np.where(last + 1 < n_rows, t_rows[np.minimum(last + 1, n_rows - 1)], np.nan)
        settling[key] = np.where(np.isnan(diverged_at), s, np.nan)
    final_est = p_hat if regulator == "apd" else np.full(m, np.nan)
    return BatchResult(
        settling_s=settling,
        final_error_mm=np.where(np.isnan(diverged_at), err, np.nan),
        peak_torque_nm=peak,
        final_estimate_kg=np.where(np.isnan(diverged_at), final_est, np.nan),
        diverged_at_s=diverged_at,
        lyapunov_rise_fraction=(rises / max(1, n_rows - 1) if lyapunov and regulator == "apd"
                                else np.full(m, np.nan)),
        t_s=t_rows if record else None,
        q_rad=q_log[:n_rows] if q_log is not None else None,
        qd_rad_s=qd_log[:n_rows] if qd_log is not None else None,
        torque_nm=u_log[:n_rows] if u_log is not None else None,
        payload_estimate_kg=est_log[:n_rows] if est_log is not None else None,
    )
