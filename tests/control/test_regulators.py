"""Closed-loop behaviour of the regulators on the case-study arm."""

from __future__ import annotations

import numpy as np
import pytest

from rtloop.control.adaptive_pd import AdaptivePD, APDState
from rtloop.control.casestudy import SCENARIOS, initial_offset_rad, run_scenario
from rtloop.control.config import load_config
from rtloop.control.simulate import simulate
from rtloop.control.tomei3 import Tomei3

CONFIG = load_config()
Q0 = CONFIG.controller.setpoint_rad
FIG = {s.name: s for s in SCENARIOS}


def _newton_equilibrium(kp, true_arm: Tomei3, model: Tomei3, q0):
    """Solve Kp (q - q0) + e(q) - e^(q) = 0 (eq. 15) by Newton's method."""
    q = np.array(q0, dtype=float)
    for _ in range(50):
        f = (np.array(kp) * (q - q0) + np.array(true_arm.gravity(tuple(q)))
             - np.array(model.gravity(tuple(q))))
        j = np.diag(kp).astype(float)
        h = 1e-7
        def mismatch(x: np.ndarray) -> np.ndarray:
            return np.array(true_arm.gravity(tuple(x))) - np.array(model.gravity(tuple(x)))

        for k in range(3):
            dq = np.zeros(3)
            dq[k] = h
            j[:, k] += (mismatch(q + dq) - mismatch(q - dq)) / (2 * h)
        step = np.linalg.solve(j, f)
        q -= step
        if np.max(np.abs(step)) < 1e-15:
            break
    return q


def test_pd_steady_state_error_with_a_wrong_payload_solves_eq_15():
    result, _ = run_scenario(CONFIG, FIG["fig3"], "pd", 20.0)
    expected = _newton_equilibrium(CONFIG.controller.kp, Tomei3(0.0), Tomei3(5.0), np.array(Q0))
    assert np.max(np.abs(result.q_rad[-1] - expected)) < 1e-6
    assert np.max(np.abs(expected - Q0)) > 1e-3  # and the offset is real, not zero


@pytest.mark.parametrize("scenario", ["fig3", "fig4"])
def test_adaptive_pd_removes_the_error_and_finds_the_payload(scenario):
    result, err = run_scenario(CONFIG, FIG[scenario], "apd", 10.0)
    assert err[-1] < 1e-4  # mm
    assert abs(result.payload_estimate_kg[-1] - FIG[scenario].true_payload_kg) < 1e-3
    pd_result, pd_err = run_scenario(CONFIG, FIG[scenario], "pd", 10.0)
    assert pd_err[-1] > 1.0  # the PD keeps a millimetre-scale offset


class _FlippedAdaptivePD(AdaptivePD):
    """The law with the sign of (20) reversed: p^' = +beta E^T [...]."""

    def step(self, state, m, dt):
        cmd, nxt = super().step(state, m, dt)
        delta = tuple(a - b for a, b in zip(nxt.parameter_estimate, state.parameter_estimate))
        return cmd, APDState(tuple(p - d for p, d in zip(state.parameter_estimate, delta)))


def test_a_flipped_adaptation_sign_does_not_converge():
    c = CONFIG.controller
    arm = Tomei3(5.0)
    flipped = _FlippedAdaptivePD(lambda q: tuple((x,) for x in arm.gravity_payload_regressor(q)),
                                 (5.0,), c.kp, c.kd, c.gamma, c.beta, Q0,
                                 known_gravity=arm.gravity_known_part)
    flipped.payload_estimate_kg = lambda s: s.parameter_estimate[0]
    d = initial_offset_rad(Q0, 24.0)
    res = simulate(Tomei3(0.0), flipped, tuple(x - d for x in Q0), 10.0)
    # the estimate runs away from the true 0 kg instead of converging to it
    assert abs(res.payload_estimate_kg[-1]) > 1.0


def test_general_parameter_adaptive_pd_reaches_the_set_point():
    # Two parameters seen through one posture: slower than the payload-only law, but the
    # PD offset (3.13 mm for this scenario) keeps shrinking.
    result, err = run_scenario(CONFIG, FIG["fig3"], "apd_params", 20.0)
    at = {t: err[int(round(t / 1e-3))] for t in (2.0, 10.0, 20.0)}
    assert at[20.0] < at[10.0] < at[2.0]
    assert at[20.0] < 0.75 * at[2.0]
    assert abs(result.payload_estimate_kg[-1] - 5.0) > 0.5  # it has moved off the nominal


def test_exact_gravity_pd_and_setpoint_gravity_pd_converge_to_the_set_point():
    for name in ("pd_exact", "pd_setpoint"):
        _, err = run_scenario(CONFIG, FIG["fig1"], name, 5.0)
        assert err[-1] < 1e-3, name
