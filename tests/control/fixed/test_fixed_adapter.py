"""The adapter: the float controller interface around an integer law, and the factory."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rtloop.control.config import load_config
from rtloop.control.factory import make_regulator
from rtloop.control.fixed import FIXED_REGULATORS, FixedConfig, make_fixed_regulator
from rtloop.control.simulate import simulate
from rtloop.control.types import JointMeasurement, TorqueCommand

CONFIG = load_config()
Q0 = CONFIG.controller.setpoint_rad
R = 2 * math.pi / (1 << 20)
AT_REST = JointMeasurement(0.0, Q0, (0.0, 0.0, 0.0))


@pytest.mark.parametrize("name", sorted(FIXED_REGULATORS))
def test_every_fixed_regulator_has_the_float_interface(name):
    ctrl = make_fixed_regulator(name, CONFIG, 5.0)
    state = ctrl.initial_state(AT_REST)
    cmd, state = ctrl.step(state, AT_REST, 1e-3)
    assert isinstance(cmd, TorqueCommand) and len(cmd.torque_nm) == 3
    assert all(isinstance(x, float) for x in cmd.torque_nm)
    est = ctrl.payload_estimate_kg(state)
    assert (est == 5.0) if name == "apd" else (est is None)
    assert ctrl.saturations(state) == 0


def test_the_suffix_is_accepted_and_unknown_names_are_rejected():
    assert make_fixed_regulator("apd_fixed", CONFIG).name == "apd_fixed"
    with pytest.raises(ValueError, match=r"'apd_params' is unknown: choose one of \['apd', "):
        make_fixed_regulator("apd_params", CONFIG)
    with pytest.raises(ValueError, match="pd_exact needs true_payload_kg"):
        make_fixed_regulator("pd_exact", CONFIG)


def test_a_period_other_than_the_configured_one_is_refused():
    ctrl = make_fixed_regulator("pd", CONFIG)
    state = ctrl.initial_state(AT_REST)
    ctrl.step(state, AT_REST, 1e-3 + 1e-10)  # within the tolerance
    with pytest.raises(ValueError, match=r"dt = 0.002 s: the fixed-point pd_fixed runs at its "
                                         r"configured period 0.001 s"):
        ctrl.step(state, AT_REST, 2e-3)
    slow = make_fixed_regulator("pd", CONFIG, fixed=FixedConfig(period_s=2e-3))
    slow.step(slow.initial_state(AT_REST), AT_REST, 2e-3)


def test_the_wire_rounds_to_the_nearest_count_and_velocity_lsb():
    ctrl = make_fixed_regulator("pd", CONFIG)
    m = JointMeasurement(0.0, (0.49 * R, -0.51 * R, 1e9), (R / 256 * 0.5, -3.0 * R / 256, -1e9))
    q, v = ctrl.quantize(m)
    assert q == (0, -1, 2**31 - 1) and v == (1, -3, -(2**31))


def test_the_torque_is_the_float_torque_to_a_milli_newton_metre():
    m = JointMeasurement(0.0, (Q0[0] + 1e-3, Q0[1] - 2e-3, Q0[2] + 5e-4), (0.01, -0.02, 0.03))
    fx, fl = make_fixed_regulator("apd", CONFIG), make_regulator("apd", CONFIG)
    a, _ = fx.step(fx.initial_state(m), m, 1e-3)
    b, _ = fl.step(fl.initial_state(m), m, 1e-3)
    # the measurement is quantized to counts first: Kp r / 2 = 0.03 N m of difference at most
    assert max(abs(x - y) for x, y in zip(a.torque_nm, b.torque_nm)) < 0.032


def test_torque_limits_are_applied_in_integers_and_flagged():
    robot = dataclasses.replace(CONFIG.robot, torque_limit_nm=(50.0, 100.0, 100.0))
    ctrl = make_fixed_regulator("pd", dataclasses.replace(CONFIG, robot=robot))
    m = JointMeasurement(0.0, (Q0[0] + 0.1, Q0[1], Q0[2] - 0.1), (0.0, 0.0, 0.0))
    cmd, _ = ctrl.step(ctrl.initial_state(m), m, 1e-3)
    flt = make_regulator("pd", dataclasses.replace(CONFIG, robot=robot))
    ref, _ = flt.step(flt.initial_state(m), m, 1e-3)
    assert cmd.torque_nm == (-50.0, 100.0, 100.0) and cmd.limit_active == (-1, 1, 1)
    assert ref == cmd


def test_it_runs_in_the_simulator():
    start = tuple(q - 0.01 for q in Q0)
    plant = CONFIG.robot.plant(0.0)
    fixed = simulate(plant, make_fixed_regulator("apd", CONFIG), start, 0.2)
    flt = simulate(plant, make_regulator("apd", CONFIG), start, 0.2)
    assert fixed.payload_estimate_kg[0] == 5.0 and fixed.payload_estimate_kg[-1] > 5.5
    assert abs(fixed.payload_estimate_kg - flt.payload_estimate_kg).max() < 1e-4
