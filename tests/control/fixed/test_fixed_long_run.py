"""A million fixed-point steps: no drift and no limit cycle beyond the quantization bound.

Plant: the arm linearised about the set point, B(q0) dq'' = u + d - e(q0) - G (q - q0)
with G = de/dq (q0), true payload 0 kg (the controller starts at the nominal 5 kg),
discretised exactly under the zero-order hold. Why linearised: the full RK4 arm costs
~4x the controller per step in Python, and here the arm stays within a few counts of
q0 for 1000 s: over 1e-5 rad the neglected terms (Coriolis, quadratic in qd ~ 0; the
change of B and G) are ~1e-5 of the kept ones, far below one count. Runs: at rest
(d = 0), and under a persistent disturbance d (a constant torque offset).

Quantization bound on the estimate: one count of position is Kp r of torque, which a
payload error of Kp r / max|e_B(q0)| also makes (0.0086 kg here). The estimate may
dither by less than that; it must neither trend (drift) nor cycle wider. Measured: the
position sits on a cell boundary and flips by one count for single ticks, now and then;
the estimate then moves by ~4e-6 kg, and stays within 1.3e-4 kg over 900 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rtloop.control.config import load_config
from rtloop.control.fixed import make_fixed_regulator
from rtloop.control.tomei3 import Tomei3

CONFIG = load_config()
STEPS = 1_000_000
SETTLE = 100_000


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a * h, b * h
    squarings = max(0, int(math.ceil(math.log2(max(np.abs(big).sum(axis=1).max(), 1e-300)))) + 4)
    x = big / 2**squarings
    e, term = np.eye(n + m), np.eye(n + m)
    for k in range(1, 20):
        term = term @ x / k
        e = e + term
    for _ in range(squarings):
        e = e @ e
    return e[:n, :n], e[:n, n:]


def _run(disturbance_nm: tuple[float, float, float]) -> dict[str, np.ndarray]:
    arm = Tomei3(0.0, CONFIG.robot.params)
    q0 = np.array(CONFIG.controller.setpoint_rad)
    b0 = np.array(arm.inertia(tuple(q0)))
    g = np.zeros((3, 3))
    for k in range(3):
        dq = np.zeros(3)
        dq[k] = 1e-6
        up, down = arm.gravity(tuple(q0 + dq)), arm.gravity(tuple(q0 - dq))
        g[:, k] = (np.array(up) - np.array(down)) / 2e-6
    binv = np.linalg.inv(b0)
    a = np.block([[np.zeros((3, 3)), np.eye(3)], [-binv @ g, np.zeros((3, 3))]])
    ctrl = make_fixed_regulator("apd", CONFIG)
    ad, bd = _zoh(a, np.vstack([np.zeros((3, 3)), binv]), ctrl.period_s)
    # Joint 1 is decoupled from joints 2-3 (B and G are block diagonal): two small systems.
    assert np.allclose(ad[np.ix_([0, 3], [1, 2, 4, 5])], 0.0)
    a1 = [float(ad[i, j]) for i in (0, 3) for j in (0, 3)]
    b1 = [float(bd[i, 0]) for i in (0, 3)]
    idx = (1, 2, 4, 5)
    a2 = [[float(ad[i, j]) for j in idx] for i in idx]
    b2 = [[float(bd[i, j]) for j in (1, 2)] for i in idx]
    bias = [float(x) for x in np.array(disturbance_nm) - np.array(arm.gravity(tuple(q0)))]
    law, unit = ctrl.law, ctrl.derivation.fixed.torque_unit_nm
    per_count = 1.0 / ctrl.derivation.rad_per_count
    per_speed = 2.0 ** ctrl.derivation.fmt("velocity").frac_bits * per_count
    c0, c1, c2 = ctrl.derivation.setpoint_counts
    x0 = v0 = x1 = x2 = v1 = v2 = 0.0
    state = law.initial_state()
    payload, counts = [], []
    fl = math.floor
    step = law.step
    for _ in range(STEPS):
        qc = (c0 + fl(x0 * per_count + 0.5), c1 + fl(x1 * per_count + 0.5),
              c2 + fl(x2 * per_count + 0.5))
        u, _, state = step(state, qc, (fl(v0 * per_speed + 0.5), fl(v1 * per_speed + 0.5),
                                       fl(v2 * per_speed + 0.5)))
        w0 = u[0] * unit + bias[0]
        w1 = u[1] * unit + bias[1]
        w2 = u[2] * unit + bias[2]
        x0, v0 = (a1[0] * x0 + a1[1] * v0 + b1[0] * w0, a1[2] * x0 + a1[3] * v0 + b1[1] * w0)
        r0, r1, r2, r3 = a2
        s0, s1, s2, s3 = b2
        x1, x2, v1, v2 = (
            r0[0] * x1 + r0[1] * x2 + r0[2] * v1 + r0[3] * v2 + s0[0] * w1 + s0[1] * w2,
            r1[0] * x1 + r1[1] * x2 + r1[2] * v1 + r1[3] * v2 + s1[0] * w1 + s1[1] * w2,
            r2[0] * x1 + r2[1] * x2 + r2[2] * v1 + r2[3] * v2 + s2[0] * w1 + s2[1] * w2,
            r3[0] * x1 + r3[1] * x2 + r3[2] * v1 + r3[3] * v2 + s3[0] * w1 + s3[1] * w2)
        payload.append(state.payload)
        counts.append(qc)
    return {"payload_kg": np.array(payload) * ctrl.derivation.fmt("integrator").lsb,
            "counts": np.array(counts), "saturations": np.array(state.saturations)}


def _quantization_bound_kg() -> float:
    q0 = CONFIG.controller.setpoint_rad
    eb = Tomei3(0.0, CONFIG.robot.params).gravity_payload_regressor(q0)
    r = 2 * math.pi / make_fixed_regulator("apd", CONFIG).derivation.fixed.counts_per_rev
    return min(CONFIG.controller.kp) * r / max(abs(x) for x in eb)


def _check(run: dict[str, np.ndarray], expected_kg: float | None) -> None:
    m = run["payload_kg"][SETTLE:]
    bound = _quantization_bound_kg()
    assert int(run["saturations"]) == 0
    assert m.max() - m.min() <= bound                  # no limit cycle wider than one count
    tenth = len(m) // 10
    assert abs(m[-tenth:].mean() - m[:tenth].mean()) <= bound / 10  # no drift
    counts = run["counts"][SETTLE:]
    assert np.abs(counts - np.median(counts, axis=0)).max() <= 1  # dither: one count at most
    if expected_kg is not None:
        assert abs(m[-1] - expected_kg) <= 0.05


@pytest.mark.slow
def test_a_million_steps_at_rest_do_not_drift():
    _check(_run((0.0, 0.0, 0.0)), expected_kg=0.0)


@pytest.mark.slow
def test_a_million_steps_under_a_persistent_disturbance_do_not_drift_or_cycle():
    _check(_run((3.0, 20.0, -7.0)), expected_kg=None)
