"""Fixed-step closed-loop simulation: a sampled controller driving the arm through a ZOH.

At t_k = k h the joint state is sampled, the controller computes u_k and u_k is
held over [t_k, t_(k+1)) while the plant is integrated with RK4 (``substeps``
steps per period). Row k of the result holds the sample at t_k, the torque
computed from it and the controller's payload estimate *before* its update.

A loop that diverges (``control.divergence``) stops at the first sample out of range: the
result keeps every row up to it and says when and which signal in ``diverged``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtloop.control.divergence import Divergence, check_arm_state
from rtloop.control.dynamics import hold_and_integrate
from rtloop.control.factory import payload_estimate_kg
from rtloop.control.robot import RobotModel, Vector
from rtloop.control.types import JointMeasurement


@dataclass(frozen=True)
class SimResult:
    t_s: np.ndarray            # (N,)
    q_rad: np.ndarray          # (N, n)
    qd_rad_s: np.ndarray       # (N, n)
    torque_nm: np.ndarray      # (N, n)
    payload_estimate_kg: np.ndarray  # (N,), NaN if the controller has none
    diverged: Divergence | None = None  # set if the run stopped early, out of range


def simulate(plant: RobotModel, controller: Any, q_init: Vector, duration_s: float,
             period_s: float = 1e-3, substeps: int = 1, qd_init: Vector | None = None,
             progress: Callable[[float], None] | None = None) -> SimResult:
    """Run ``controller`` against ``plant`` for ``duration_s`` from rest at ``q_init``."""
    if not duration_s > 0.0:
        raise ValueError(f"duration_s = {duration_s!r}: must be > 0 s")
    steps = int(round(duration_s / period_s)) + 1
    q = tuple(float(x) for x in q_init)
    qd = tuple(qd_init) if qd_init is not None else (0.0,) * len(q)
    state = controller.initial_state(JointMeasurement(0.0, q, qd))
    t_log, q_log, qd_log, u_log, p_log = [], [], [], [], []
    report_every = max(1, steps // 100)
    diverged = None
    for k in range(steps):
        t = k * period_s
        m = JointMeasurement(t, q, qd)
        p = payload_estimate_kg(controller, state)
        cmd, state = controller.step(state, m, period_s)
        diverged = check_arm_state(t, q, qd, cmd.torque_nm)
        if diverged is not None:
            break
        t_log.append(t)
        q_log.append(q)
        qd_log.append(qd)
        u_log.append(cmd.torque_nm)
        p_log.append(p)
        try:
            q, qd = hold_and_integrate(plant, q, qd, cmd.torque_nm, period_s, substeps)
        except (ValueError, OverflowError) as exc:  # cos(inf): "math domain error"
            diverged = Divergence(t + period_s, f"integration ({exc})", math.nan, math.inf)
            break
        if progress is not None and k % report_every == 0:
            progress(k / steps)
    if progress is not None:
        progress(1.0)
    n = len(q)
    return SimResult(
        np.array(t_log), np.array(q_log).reshape(-1, n), np.array(qd_log).reshape(-1, n),
        np.array(u_log).reshape(-1, n),
        np.array([np.nan if p is None else p for p in p_log], dtype=float), diverged,
    )
