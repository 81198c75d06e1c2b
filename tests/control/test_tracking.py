"""Adaptive tracking (26)+(29) and Slotine-Li on a quintic with a wrong payload."""

from __future__ import annotations

import numpy as np
import pytest

from rtloop.control.config import load_config
from rtloop.control.simulate import simulate
from rtloop.control.tomei3 import Tomei3
from rtloop.control.tracking import AdaptiveTracking, SlotineLi
from rtloop.control.trajectory import QuinticTrajectory

CONFIG = load_config()
C, T = CONFIG.controller, CONFIG.tracking
TRAJ = QuinticTrajectory((0.0, 0.3, -1.0), C.setpoint_rad, 2.0)
MODEL = Tomei3(5.0)   # the controller believes 5 kg
PLANT = Tomei3(0.0)   # the arm carries nothing


def _tracking_error(ctrl, duration_s: float = 6.0) -> np.ndarray:
    r = simulate(PLANT, ctrl, TRAJ.start, duration_s)
    ref = np.array([TRAJ(t).position_rad for t in r.t_s])
    return np.max(np.abs(r.q_rad - ref), axis=1)


def test_quintic_is_rest_to_rest_and_consistent():
    p0, p1, mid = TRAJ(0.0), TRAJ(2.0), TRAJ(1.0)
    assert np.allclose(p0.position_rad, TRAJ.start) and np.allclose(p1.position_rad, TRAJ.end)
    for p in (p0, p1):
        assert np.allclose(p.velocity_rad_s, 0) and np.allclose(p.acceleration_rad_s2, 0)
    h = 1e-6
    fd = (np.array(TRAJ(1.3 + h).position_rad) - np.array(TRAJ(1.3 - h).position_rad)) / (2 * h)
    assert np.allclose(fd, TRAJ(1.3).velocity_rad_s, atol=1e-6)
    assert np.isclose(np.linalg.norm(mid.velocity_rad_s), TRAJ.peak_speed_rad_s())


def test_adaptive_tracking_error_goes_to_zero_with_a_wrong_payload():
    adaptive = _tracking_error(AdaptiveTracking(MODEL, TRAJ, MODEL.theta, C.kp, C.kd, T.gamma,
                                                T.beta))
    frozen = _tracking_error(AdaptiveTracking(MODEL, TRAJ, MODEL.theta, C.kp, C.kd, T.gamma, 1e-12))
    assert frozen[-1] > 1e-3          # without adaptation the wrong payload leaves an offset
    assert adaptive[-1] < 1e-6        # with (29) the error vanishes
    assert adaptive[-1000:].max() < adaptive[2000:3000].max()  # and keeps decreasing


def test_slotine_li_error_goes_to_zero_with_a_wrong_payload():
    err = _tracking_error(SlotineLi(MODEL, TRAJ, MODEL.theta, T.slotine_li_kd,
                                    T.slotine_li_lambda, T.slotine_li_beta))
    assert err[-1] < 1e-4
    assert err[-1] < err[2500] / 10


def test_trajectory_rejects_bad_arguments():
    with pytest.raises(ValueError, match="duration_s"):
        QuinticTrajectory((0, 0, 0), (1, 1, 1), 0.0)
    with pytest.raises(ValueError, match="same length"):
        QuinticTrajectory((0, 0), (1, 1, 1), 1.0)
