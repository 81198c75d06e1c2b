"""The simulated arm (ZOH + RK4 + brake) and its joint sensors."""

from __future__ import annotations

import math

import pytest

from rtloop.control.dynamics import hold_and_integrate
from rtloop.control.tomei3 import Tomei3
from rtloop.firmware_sim.encoder import JointSensor
from rtloop.firmware_sim.plant import ArmPlant

Q = (0.1, 0.6, -1.3)


def test_advance_uses_equal_rk4_steps_no_longer_than_step_s() -> None:
    arm = Tomei3(2.0)
    p = ArmPlant(arm, Q, step_s=2.5e-4)
    p.release_brake()
    u = (5.0, 150.0, 30.0)
    p.hold(u)
    p.advance_to(1e-3)
    assert (p.q, p.qd) == hold_and_integrate(arm, Q, (0.0,) * 3, u, 1e-3, 4)
    p.advance_to(1e-3)  # no time, no change
    assert p.t_s == 1e-3
    q1, qd1 = p.q, p.qd
    p.advance_to(1e-3 + 7e-4)  # 7e-4 / 2.5e-4 -> 3 steps
    assert (p.q, p.qd) == hold_and_integrate(arm, q1, qd1, u, 7e-4 + 1e-3 - 1e-3, 3)


def test_brake_holds_and_clears_the_torque() -> None:
    p = ArmPlant(Tomei3(0.0), Q, step_s=1e-3)
    p.hold((0.0, 500.0, 0.0))
    p.advance_to(0.1)
    assert p.q == Q and p.t_s == 0.1
    p.release_brake()
    p.advance_to(0.2)
    assert p.q != Q and any(p.qd)
    p.engage_brake()
    assert p.qd == (0.0, 0.0, 0.0) and p.torque_nm == (0.0, 0.0, 0.0)


def test_plant_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="step_s"):
        ArmPlant(Tomei3(), Q, step_s=0.0)
    with pytest.raises(ValueError, match="3 joints"):
        ArmPlant(Tomei3(), (0.0, 0.0), step_s=1e-3)


def test_sensor_quantizes_to_count_centres_and_seeds_its_noise() -> None:
    s = JointSensor(3, counts_per_rev=360)
    q, qd = s.measure(Q, (0.1, 0.2, 0.3))
    step = 2 * math.pi / 360
    assert all(abs(a - b) <= step / 2 for a, b in zip(q, Q))
    assert all(abs(x / step - round(x / step)) < 1e-9 for x in q)
    assert qd == (0.1, 0.2, 0.3)
    assert JointSensor(3).measure(Q, Q) == (Q, Q)  # ideal: exact
    a = JointSensor(3, noise_rad=1e-3, noise_rad_s=1e-2, seed=5)
    b = JointSensor(3, noise_rad=1e-3, noise_rad_s=1e-2, seed=5)
    assert [a.measure(Q, Q) for _ in range(3)] == [b.measure(Q, Q) for _ in range(3)]
    assert a.measure(Q, Q) != JointSensor(3, noise_rad=1e-3, seed=6).measure(Q, Q)
    with pytest.raises(ValueError, match="noise_rad"):
        JointSensor(3, noise_rad=-1.0)
    with pytest.raises(ValueError, match="counts_per_rev"):
        JointSensor(3, counts_per_rev=-1)
