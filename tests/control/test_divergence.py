"""A loop that diverges says so, with the time and the signal, and keeps what came before."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rtloop.control.config import load_config
from rtloop.control.divergence import (MAX_VELOCITY_RAD_S, Divergence, DivergedError,
                                       check_arm_state)
from rtloop.control.factory import make_regulator
from rtloop.control.simulate import simulate
from rtloop.firmware_sim.plant import ArmPlant

CONFIG = load_config()
START = (0.0, 0.5, -1.2)


def test_check_names_the_first_signal_out_of_range() -> None:
    assert check_arm_state(0.0, (0.1, 2.0, -3.0), (5.0, -5.0, 0.0), (1e5, 0.0, 0.0)) is None
    d = check_arm_state(1.5, (0.0, 0.0, 0.0), (0.0, -2e3, math.nan))
    assert d == Divergence(1.5, "qd_rad_s[1]", -2e3, MAX_VELOCITY_RAD_S)
    for q, u, signal in (((math.nan, 0, 0), (), "q_rad[0]"), ((0, 0, 0), (0, math.inf, 0),
                                                               "torque_nm[1]")):
        found = check_arm_state(0.0, q, (0, 0, 0), u)
        assert found is not None and found.signal == signal


def test_simulate_stops_at_divergence_and_keeps_the_trajectory() -> None:
    """Period 20 ms with the paper's gains is unstable (1 ms is not): issue 12's example."""
    # with no torque limit (the paper's simulations are unsaturated): the shipped 4000 N m
    # clamp bounds this unstable loop to a limit cycle instead
    unlimited = dataclasses.replace(CONFIG, robot=dataclasses.replace(
        CONFIG.robot, torque_limit_nm=(math.inf,) * 3))
    res = simulate(unlimited.robot.plant(0.0), make_regulator("apd", unlimited), START, 2.0,
                   period_s=0.02)
    assert res.diverged is not None
    assert 0.0 < res.diverged.t_s < 2.0 and res.diverged.signal.startswith(("q", "torque"))
    assert "diverged at t = " in str(res.diverged)
    rows = len(res.t_s)
    assert rows == round(res.diverged.t_s / 0.02)  # every row before the divergence, kept
    assert res.q_rad.shape == (rows, 3) and math.isfinite(float(abs(res.q_rad).max()))
    stable = simulate(CONFIG.robot.plant(0.0), make_regulator("apd", CONFIG), START, 0.5)
    assert stable.diverged is None and len(stable.t_s) == 501


def test_the_plant_raises_diverged_instead_of_integrating_into_nan() -> None:
    plant = ArmPlant(CONFIG.robot.plant(0.0), START, 1e-3)
    plant.release_brake()
    plant.hold((0.0, 1e7, -1e7))
    with pytest.raises(DivergedError, match=r"the simulated arm: diverged at t = .* qd_rad_s"):
        for k in range(1, 1001):
            plant.advance_to(k * 1e-3)
    assert isinstance(DivergedError(Divergence(0, "x", 1, 1)), ArithmeticError)
