"""The bounds of Tomei's Theorems 2-5 for a URDF arm, found numerically.

For eq. (36) ``control.stability`` evaluates B, C and e on a grid over (q2, q3); a URDF
arm has no such structure, so each bound is a maximum found in two stages:

1. sampled configurations: ``SAMPLES`` points drawn uniformly (seeded) in the joint limits
   clipped to [-pi, pi] (``model_checks.sampling_box``), plus the set point;
2. local maximisation: a compass search (each coordinate +-step, the step halved when no
   move improves, down to ``MIN_STEP_RAD``) from the ``STARTS`` best samples, kept in the box.

Like any search this approaches each supremum from below; on Tomei's arm as a URDF it
agrees with the closed-form grid to within 0.1 % (tests/control/test_urdf_stability.py).
k_C maximises ||C(q, u)|| jointly over q and the unit direction u. lambda_m(B) and
lambda_M(B) are taken at payload 0 and at the largest payload (B is affine in m_p).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rtloop.control.config import Config
from rtloop.control.model_checks import sampling_box
from rtloop.control.urdf import UrdfArm
from rtloop.control.urdf_config import UrdfRobotConfig

SAMPLES = 400
DIRECTIONS = 64  # unit qd directions per sampled q for k_C
STARTS = 3
FIRST_STEP_RAD = 0.1
MIN_STEP_RAD = 1e-6
METHOD = (f"numerical: {SAMPLES} sampled configurations in the joint limits, then local "
          f"maximisation (compass search to {MIN_STEP_RAD:g} rad) from the best {STARTS}")


def _maximise(fn: Callable[[np.ndarray], float], starts: np.ndarray, lower: np.ndarray,
              upper: np.ndarray) -> float:
    """The best value of a compass search from each of ``starts`` (rows), kept in the box."""
    best = -np.inf
    for x0 in starts:
        x, fx, step = x0.copy(), fn(x0), FIRST_STEP_RAD
        while step >= MIN_STEP_RAD:
            moved = False
            for i in range(len(x)):
                for sign in (1.0, -1.0):
                    y = x.copy()
                    y[i] = np.clip(y[i] + sign * step, lower[i], upper[i])
                    fy = fn(y)
                    if fy > fx:
                        x, fx, moved = y, fy, True
            if not moved:
                step *= 0.5
        best = max(best, fx)
    return float(best)


def _search(fn: Callable[[np.ndarray], float], samples: np.ndarray, lower: np.ndarray,
            upper: np.ndarray) -> float:
    values = np.array([fn(x) for x in samples])
    starts = samples[np.argsort(values)[-STARTS:]]
    return max(float(values.max()), _maximise(fn, starts, lower, upper))


def compute_urdf_bounds(config: Config) -> dict[str, float]:
    """M1, M2, lambda_m(B), lambda_M(B) and k_C of a URDF arm (see the module docstring),
    by the field names of ``stability.Bounds`` (which builds on this module)."""
    robot = config.robot
    if not isinstance(robot, UrdfRobotConfig):
        raise TypeError("compute_urdf_bounds needs a configuration with [robot] model = 'urdf'")
    lower, upper = sampling_box(robot)
    rng = np.random.default_rng(0)
    samples = np.vstack([np.asarray(config.controller.setpoint_rad, dtype=float),
                         rng.uniform(lower, upper, size=(SAMPLES, len(lower)))])
    c = config.controller
    true_arm, nominal_arm = robot.plant(), robot.plant(c.nominal_payload_kg)
    ends = [robot.plant(0.0), robot.plant(max(robot.payload_kg, c.nominal_payload_kg))]

    def gravity_gain(arm: UrdfArm) -> float:
        return _search(lambda q: float(np.linalg.norm(arm.gravity_jacobian(q), 2)), samples,
                       lower, upper)

    def eigenvalue(arm: UrdfArm, index: int, sign: float) -> Callable[[np.ndarray], float]:
        return lambda q: sign * float(np.linalg.eigvalsh(arm.inertia_array(q))[index])

    lam_min = min(-_search(eigenvalue(a, 0, -1.0), samples, lower, upper) for a in ends)
    lam_max = max(_search(eigenvalue(a, -1, 1.0), samples, lower, upper) for a in ends)
    return {"m1": gravity_gain(true_arm), "m2": gravity_gain(nominal_arm),
            "lambda_min_b": lam_min, "lambda_max_b": lam_max,
            "k_c": max(_coriolis_gain(a, samples, lower, upper, rng) for a in ends)}


def _coriolis_gain(arm: UrdfArm, samples: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   rng: np.random.Generator) -> float:
    """max over q and unit u of ||C(q, u)||_2: sampled, then searched over (q, u) together."""
    n = arm.n
    dirs = rng.normal(size=(DIRECTIONS, n))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)

    def gain(x: np.ndarray) -> float:
        u = x[n:]
        norm = float(np.linalg.norm(u))
        if norm == 0.0:
            return 0.0
        return float(np.linalg.norm(arm.coriolis_array(x[:n], u / norm), 2))

    points = np.array([np.concatenate([q, u]) for q in samples for u in dirs])
    box_lo = np.concatenate([lower, -np.ones(n)])
    box_hi = np.concatenate([upper, np.ones(n)])
    return _search(gain, points, box_lo, box_hi)
