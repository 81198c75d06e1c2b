"""Per-step agreement of the integer laws with the float laws, within the derived bounds.

The float reference is the float controller of ``control.factory`` fed the same wire
values (q = r counts, qd = r v / 2^V, the set point as the firmware stores it) and the
dequantized state; see control/fixed/bounds.py for the derivation of each bound.
"""

from __future__ import annotations

import math

from hypothesis import given, settings

from rtloop.control.adaptive_pd import APDState
from rtloop.control.factory import make_regulator
from rtloop.control.fixed import make_fixed_regulator
from rtloop.control.fixed.bounds import (
    increment_bound,
    pid_increment_bound,
    torque_bounds,
    worst_case,
)
from rtloop.control.pid import PIDState
from rtloop.control.types import JointMeasurement
from tests.control.fixed.fixed_strategies import (CONFIG, DERIVATION, PAYLOAD_FMT, payloads,
                                                  positions, velocities)

D = DERIVATION
R = D.rad_per_count
V_SCALE = R / 2 ** D.fmt("velocity").frac_bits
UNIT = D.fixed.torque_unit_nm
T_LSB = D.fmt("accumulator").lsb
Q0_RAD = tuple(R * q for q in D.setpoint_counts)
NOMINAL = (D.c("gravity_nominal[b1]"), D.c("gravity_nominal[b2]"))
KNOWN = (D.c("gravity_known[b1]"), D.c("gravity_known[b2]"))


def _measurement(q: tuple[int, ...], v: tuple[int, ...]) -> JointMeasurement:
    return JointMeasurement(0.0, tuple(R * x for x in q), tuple(V_SCALE * x for x in v))


def _float(name: str):
    return make_regulator(name, CONFIG, setpoint_rad=Q0_RAD)


APD_FLOAT, APD_FIXED = _float("apd"), make_fixed_regulator("apd", CONFIG)
PD_FLOAT, PD_FIXED = _float("pd"), make_fixed_regulator("pd", CONFIG)
PIDG_FLOAT, PIDG_FIXED = _float("pid_g"), make_fixed_regulator("pid_g", CONFIG)


@settings(max_examples=400, deadline=None)
@given(positions, velocities, payloads)
def test_apd_torque_and_increment_are_within_the_derived_bounds(q, v, m_raw):
    u_fix, _, nxt = APD_FIXED.law.step(APD_FIXED.law.initial_state()._replace(payload=m_raw), q, v)
    m_kg = PAYLOAD_FMT.to_float(m_raw)
    cmd, p_next = APD_FLOAT.step(APDState((m_kg,)), _measurement(q, v), D.period_s)
    bounds = torque_bounds(D, q, v, KNOWN, m_raw)
    for uf, ux, b in zip(cmd.torque_nm, u_fix, bounds):
        assert abs(ux - uf / UNIT) <= b
    dm_fix = (m_raw - nxt.payload) * PAYLOAD_FMT.lsb
    dm_float = m_kg - p_next.parameter_estimate[0]
    assert abs(dm_fix - dm_float) <= increment_bound(D, q, v)
    assert nxt.saturations == 0


@settings(max_examples=300, deadline=None)
@given(positions, velocities)
def test_pd_torque_is_within_the_derived_bound(q, v):
    u_fix, _, nxt = PD_FIXED.law.step(PD_FIXED.law.initial_state(), q, v)
    m = _measurement(q, v)
    cmd, _ = PD_FLOAT.step(PD_FLOAT.initial_state(m), m, D.period_s)
    for uf, ux, b in zip(cmd.torque_nm, u_fix, torque_bounds(D, q, v, NOMINAL)):
        assert abs(ux - uf / UNIT) <= b
    assert nxt.saturations == 0


@settings(max_examples=300, deadline=None)
@given(positions, velocities, positions)
def test_pid_g_torque_and_integral_step_are_within_the_derived_bounds(q, v, z_seed):
    # an integral state of up to ~ +-2 pi rad s worth of Ki, as the torque it adds
    z = tuple(round(D.c(f"ki_dt[{i}]").value / D.period_s * zi / T_LSB)
              for i, zi in enumerate(z_seed))
    u_fix, _, nxt = PIDG_FIXED.law.step(PIDG_FIXED.law.initial_state()._replace(integral=z), q, v)
    ki = CONFIG.controller.ki
    integral = tuple(zi * T_LSB * UNIT / k for zi, k in zip(z, ki))
    cmd, f_next = PIDG_FLOAT.step(PIDState(integral), _measurement(q, v), D.period_s)
    for uf, ux, b in zip(cmd.torque_nm, u_fix, torque_bounds(D, q, v, NOMINAL)):
        assert abs(ux - uf / UNIT) <= b
    for i, b in enumerate(pid_increment_bound(D, q)):
        dz_fix = (nxt.integral[i] - z[i]) * T_LSB
        dz_float = ki[i] * (f_next.integral_rad_s[i] - integral[i]) / UNIT
        assert abs(dz_fix - dz_float) <= b + 1e-9 * abs(z[i] * T_LSB)
    assert nxt.saturations == 0


def test_the_worst_case_torque_bound_is_below_one_torque_unit():
    # 1/2 unit of output rounding plus under 1/2 unit of everything else (formats of the
    # shipped configuration): the integer torque is the float torque rounded, near enough.
    bounds = worst_case(D)
    assert all(0.5 <= b < 1.0 for b in bounds.torque_units)
    assert bounds.increment_kg is not None and bounds.increment_kg < 1e-5


def test_the_bounds_are_not_vacuous_near_the_set_point():
    # One count off, at rest: the increment bound (dominated by rounding q~ into Q27)
    # must be far below the increment itself.
    q = tuple(q0 + 1 for q0 in D.setpoint_counts)
    law = APD_FIXED.law
    state = law.initial_state()
    _, _, nxt = law.step(state, q, (0, 0, 0))
    dm = (state.payload - nxt.payload) * PAYLOAD_FMT.lsb
    assert abs(dm) > 100 * increment_bound(D, q, (0, 0, 0))


PDS_FLOAT, PDS_FIXED = _float("pd_setpoint"), make_fixed_regulator("pd_setpoint", CONFIG)
PDX_FLOAT = make_regulator("pd_exact", CONFIG, true_payload_kg=0.0, setpoint_rad=Q0_RAD)
PDX_FIXED = make_fixed_regulator("pd_exact", CONFIG, 0.0)
TRUE_0KG = KNOWN  # the arm without payload: b = b_0kg, the known part of the APD


@settings(max_examples=200, deadline=None)
@given(positions, velocities)
def test_pd_setpoint_and_pd_exact_are_within_the_derived_bounds(q, v):
    m = _measurement(q, v)
    at_q0 = (math.cos(Q0_RAD[1]), math.cos(Q0_RAD[1] + Q0_RAD[2]))
    for flt, fix, gravity, cos in ((PDS_FLOAT, PDS_FIXED, NOMINAL, at_q0),
                                   (PDX_FLOAT, PDX_FIXED, TRUE_0KG, None)):
        u_fix, _, _ = fix.law.step(fix.law.initial_state(), q, v)
        cmd, _ = flt.step(flt.initial_state(m), m, D.period_s)
        for uf, ux, b in zip(cmd.torque_nm, u_fix, torque_bounds(D, q, v, gravity, cos=cos)):
            assert abs(ux - uf / UNIT) <= b
