"""The case study of Tomei 1991, Section VI: four scenarios, four regulators, metrics.

Scenarios (set point q0 = (0, pi/4, -pi/2), start at rest at q0 - delta (1, 1, 1),
delta solved for the initial end-effector distance; nominal payload 5 kg):

    fig1: 24 mm,  true payload 5 kg      fig2: 412 mm, true payload 5 kg
    fig3: 24 mm,  true payload 0 kg      fig4: 412 mm, true payload 0 kg
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtloop.control.config import Config
from rtloop.control.factory import make_regulator
from rtloop.control.simulate import SimResult, simulate
from rtloop.control.tomei3 import end_effector_distance_m, end_effector_error_m
from rtloop.control.robot import Vector

ERROR_TIMES_S = (1, 2, 5, 10, 20)
SETTLING_THRESHOLDS_MM = {"1mm": 1.0, "0.1mm": 0.1, "0.01mm": 0.01}
DEFAULT_CONTROLLERS = ("pd", "pid", "pid_g", "apd")


@dataclass(frozen=True)
class Scenario:
    name: str
    initial_error_mm: float
    true_payload_kg: float


SCENARIOS = (
    Scenario("fig1", 24.0, 5.0),
    Scenario("fig2", 412.0, 5.0),
    Scenario("fig3", 24.0, 0.0),
    Scenario("fig4", 412.0, 0.0),
)


def initial_offset_rad(setpoint_rad: Vector, error_mm: float,
                       link_lengths_m: tuple[float, float] = (0.5, 0.5),
                       distance: Callable[[Any, Any], Any] | None = None) -> float:
    """delta > 0 with |p(q0 - delta (1,1,1)) - p(q0)| = error_mm, by bisection (to 1e-15 rad).

    distance: the robot's end-effector distance (``config.robot.end_effector_distance_m``);
    None: the paper's arm with ``link_lengths_m``.
    """
    target = error_mm / 1000.0

    def err(d: float) -> float:
        q = tuple(x - d for x in setpoint_rad)
        if distance is not None:
            return float(distance(np.asarray(q), np.asarray(setpoint_rad))) - target
        return end_effector_error_m(q, setpoint_rad, link_lengths_m) - target

    lo, hi = 0.0, 0.05
    while err(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > math.pi:
            raise ValueError(f"initial error {error_mm} mm is not reachable from this set point")
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if err(mid) < 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-15:
            break
    return 0.5 * (lo + hi)


def error_mm(result: SimResult, setpoint_rad: Vector,
             link_lengths_m: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
    """End-effector distance to the set point, mm, at every sample (vectorised kinematics)."""
    mm: np.ndarray = 1000.0 * end_effector_distance_m(result.q_rad, setpoint_rad, link_lengths_m)
    return mm


def settling_time_s(t: np.ndarray, err: np.ndarray, threshold: float) -> float | None:
    """First time after which err stays below threshold to the end of the run; None if never."""
    above = np.nonzero(err >= threshold)[0]
    if len(above) == 0:
        return float(t[0])
    if above[-1] == len(err) - 1:
        return None
    return float(t[above[-1] + 1])


def metrics(result: SimResult, err: np.ndarray) -> dict[str, Any]:
    """Errors at ERROR_TIMES_S (the nearest sample), settling times, peak torque, estimate.

    A time is reported if the run reached it to within half a period: at a period that does
    not divide the duration (2.05 ms over 20 s) the last sample falls just short of 20 s.
    """
    t = result.t_s
    half_period = 0.5 * float(t[1] - t[0]) if len(t) > 1 else 0.0
    at = {}
    for ts in ERROR_TIMES_S:
        if ts <= t[-1] + half_period + 1e-9:
            at[str(ts)] = float(err[int(np.argmin(np.abs(t - ts)))])
    estimate = result.payload_estimate_kg[-1]
    return {
        "error_mm": at,
        "settling_s": {k: settling_time_s(t, err, v) for k, v in SETTLING_THRESHOLDS_MM.items()},
        "peak_torque_nm": float(np.max(np.abs(result.torque_nm))),
        "payload_estimate_kg": None if np.isnan(estimate) else float(estimate),
    }


RegulatorFactory = Callable[[str, Config, float], Any]


def _float_factory(name: str, config: Config, true_payload_kg: float) -> Any:
    return make_regulator(name, config, true_payload_kg=true_payload_kg)


def run_scenario(config: Config, scenario: Scenario, controller: str, duration_s: float,
                 factory: RegulatorFactory = _float_factory,
                 progress: Callable[[float], None] | None = None) -> tuple[SimResult, np.ndarray]:
    q0 = config.controller.setpoint_rad
    distance = config.robot.end_effector_distance_m
    delta = initial_offset_rad(q0, scenario.initial_error_mm, distance=distance)
    plant = config.robot.plant(scenario.true_payload_kg)
    ctrl = factory(controller, config, scenario.true_payload_kg)
    result = simulate(plant, ctrl, tuple(x - delta for x in q0), duration_s,
                      config.simulation.period_s, config.simulation.substeps, progress=progress)
    err: np.ndarray = 1000.0 * distance(result.q_rad, np.asarray(q0))
    return result, err


def config_summary(config: Config, duration_s: float, arithmetic: str) -> dict[str, Any]:
    c = config.controller
    return {
        "source": config.source, "duration_s": duration_s, "arithmetic": arithmetic,
        "period_s": config.simulation.period_s, "substeps": config.simulation.substeps,
        "integrator": "RK4, torque held over each period (ZOH)",
        "setpoint_rad": list(c.setpoint_rad), "nominal_payload_kg": c.nominal_payload_kg,
        "kp": list(c.kp), "kd": list(c.kd), "ki": list(c.ki), "gamma": c.gamma, "beta": c.beta,
        "torque_limit_nm": [None if math.isinf(x) else x for x in config.robot.torque_limit_nm],
    }
