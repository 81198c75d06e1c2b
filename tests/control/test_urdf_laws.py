"""The laws of the paper on URDF arms: the adaptive PD on either parameter set and the
tracking laws with Pinocchio's regressor behave as with the closed form."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtloop.control.casestudy import SCENARIOS, run_scenario
from rtloop.control.config import load_config
from rtloop.control.simulate import simulate
from rtloop.control.tomei3 import Tomei3
from rtloop.control.tracking import AdaptiveTracking, SlotineLi
from rtloop.control.trajectory import QuinticTrajectory

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def tomei_urdf():
    return load_config(EXAMPLES / "tomei3_urdf.toml")


def test_apd_params_adapts_the_link_masses_and_moments_and_recovers_the_payload(tomei_urdf):
    fig3 = next(s for s in SCENARIOS if s.name == "fig3")  # true 0 kg, nominal 5 kg
    result, err = run_scenario(tomei_urdf, fig3, "apd_params", 10.0)
    assert err[0] == pytest.approx(24.0, rel=1e-9) and err[-1] < 0.05
    estimate = result.payload_estimate_kg
    assert estimate[0] == pytest.approx(5.0) and abs(estimate[-1]) < abs(estimate[0])


@pytest.mark.parametrize("law", ["tracking", "slotine_li"])
def test_tracking_laws_run_on_the_urdf_regressor_as_on_the_closed_form(tomei_urdf, law):
    c, t = tomei_urdf.controller, tomei_urdf.tracking
    traj = QuinticTrajectory((0.0, 0.3, -1.0), c.setpoint_rad, 2.0)
    finals = []
    for arm, plant in ((tomei_urdf.robot.plant(5.0), tomei_urdf.robot.plant(0.0)),
                       (Tomei3(5.0), Tomei3(0.0))):
        theta = (arm.dynamic_parameters if hasattr(arm, "dynamic_parameters") else arm.theta)
        ctrl = (AdaptiveTracking(arm, traj, theta, c.kp, c.kd, t.gamma, t.beta)
                if law == "tracking" else
                SlotineLi(arm, traj, theta, t.slotine_li_kd, t.slotine_li_lambda,
                          t.slotine_li_beta))
        r = simulate(plant, ctrl, (0.0, 0.3, -1.0), 3.0)
        ref = np.array([traj(tk).position_rad for tk in r.t_s])
        finals.append(np.abs(r.q_rad - ref).max(axis=1))
    urdf_err, closed_err = finals
    assert urdf_err.max() < 0.01  # rad, over the whole 3 s
    # the same law on the same arm; the parameter vectors differ (33 against 10 entries),
    # so the transients do too, but both track to the same order
    assert urdf_err[-1] < 1e-3 and closed_err[-1] < 1e-3
