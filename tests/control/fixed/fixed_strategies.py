"""Shared hypothesis strategies for the fixed-point tests: wire values, by construction.

Positions are drawn over two full turns either side of zero (every q in [-2 pi, 2 pi])
and near the set point (where the loop spends its time, single counts matter);
velocities over the envelope's +-max_speed_rad_s and near zero; payload estimates over
+-max_payload_kg and near the case study's 0..5 kg.
"""

from __future__ import annotations

from hypothesis import strategies as st

from rtloop.control.config import load_config
from rtloop.control.fixed import derive

CONFIG = load_config()
DERIVATION = derive(CONFIG)
CPR = DERIVATION.fixed.counts_per_rev
V_MAX = round(DERIVATION.fixed.max_speed_rad_s / DERIVATION.rad_per_count
              * 2 ** DERIVATION.fmt("velocity").frac_bits)
PAYLOAD_FMT = DERIVATION.fmt("integrator")
M_MAX = PAYLOAD_FMT.from_float(DERIVATION.fixed.max_payload_kg)


def _position(q0: int) -> st.SearchStrategy[int]:
    return st.one_of(st.integers(-CPR, CPR), st.integers(q0 - 200, q0 + 200))


positions = st.tuples(*(_position(q0) for q0 in DERIVATION.setpoint_counts))
_speed = st.one_of(st.integers(-V_MAX, V_MAX), st.integers(-5000, 5000))
velocities = st.tuples(_speed, _speed, _speed)
payloads = st.one_of(st.integers(-M_MAX, M_MAX),
                     st.integers(PAYLOAD_FMT.from_float(-0.5), PAYLOAD_FMT.from_float(10.0)))
phases = st.integers(0, (1 << 32) - 1)
